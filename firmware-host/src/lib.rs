//! The invigorate appliance as a library: the task runtime, the appliance's tasks, the stand-ins
//! that answer in place of a Fetch, and the built-in configuration. The command line lives in the
//! binary (src/cli/, one file per command) and calls into this.

pub mod appliance;
pub mod boot;
pub mod defaults;
pub mod ground_eval;
pub mod monitor_feed;
pub mod photo_bench;
pub mod plan_step;
pub mod runtime;
pub mod service;
pub mod speaker;
pub mod standin;
