//! The invigorate appliance as a library: the CLI's commands and the task graph, so integration tests
//! under tests/ can drive them.

pub mod appliance;
pub mod bench_cmd;
pub mod boot;
pub mod defaults;
pub mod demo_cmd;
pub mod detect_cmd;
pub mod ground_cmd;
pub mod latency_cmd;
pub mod motion_cmd;
pub mod obs_model_cmd;
pub mod plan_cmd;
pub mod run_cmd;
pub mod runtime;
pub mod serve_cmd;
pub mod standin;
pub mod weights_cmd;
