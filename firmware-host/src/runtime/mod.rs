//! The task runtime: the graph file is the graph. `graph` checks the wiring at load; `supervise`
//! restarts any task the same way.

pub mod graph;
pub mod supervise;

pub use graph::{Edge, Graph, GraphError, MessageType, Node, TaskKind, TaskSpec};
pub use supervise::{supervise, Health, RestartPolicy};
