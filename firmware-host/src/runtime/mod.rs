//! The task runtime: the graph file is the graph. `graph` checks the wiring at load; `supervise`
//! restarts any task the same way; `task` is the shape of a deterministic task (typed input, typed
//! output, a context with the clock) and how `replay` stands in for the graph around one.

pub mod clock;
pub mod graph;
pub mod malloc;
pub mod meter;
pub mod notify;
pub mod progress;
pub mod signal;
pub mod supervise;
pub mod task;
pub mod watchdog;

pub use clock::Clock;
pub use graph::{Edge, Graph, GraphError, MessageType, Node, TaskKind, TaskSpec};
pub use meter::InputMeter;
pub use progress::Progress;
pub use supervise::{supervise, Health, RestartPolicy};
pub use task::{Context, Divergence, Recorded, Task};
