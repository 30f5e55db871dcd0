//! The task graph as the graph file declares it: which tasks run, of which kind, where their output
//! goes, with which input capacity, deadline and rate. Loading checks the wiring once, so a graph
//! that could not run is refused before anything starts, with the task named.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use serde::Deserialize;

/// What a task does. Each kind takes some message types in and sends one type out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// The head camera (or the simulated table's frames) in.
    CameraIn,
    /// The robot's joint states in.
    JointsIn,
    /// Detect, track, relate, ground, caption: frames in, observations out.
    Perceive,
    /// The belief and the planner: observations and robot events in, decisions out.
    Plan,
    /// Say, point, grasp: decisions (and joint states) in, controller commands out.
    Act,
    /// The robot's controllers and the person, over Zenoh: commands in, results and answers out.
    Robot,
}

/// The message type on an edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MessageType {
    CameraFrame,
    JointState,
    Observation,
    Decision,
    ControllerCommand,
    /// Controller results, the person's answers, motions finished.
    RobotEvent,
}

impl fmt::Display for MessageType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            MessageType::CameraFrame => "camera_frame",
            MessageType::JointState => "joint_state",
            MessageType::Observation => "observation",
            MessageType::Decision => "decision",
            MessageType::ControllerCommand => "controller_command",
            MessageType::RobotEvent => "robot_event",
        };
        f.write_str(s)
    }
}

impl TaskKind {
    pub const ALL: [TaskKind; 6] = [
        TaskKind::CameraIn,
        TaskKind::JointsIn,
        TaskKind::Perceive,
        TaskKind::Plan,
        TaskKind::Act,
        TaskKind::Robot,
    ];

    pub fn output(self) -> MessageType {
        match self {
            TaskKind::CameraIn => MessageType::CameraFrame,
            TaskKind::JointsIn => MessageType::JointState,
            TaskKind::Perceive => MessageType::Observation,
            TaskKind::Plan => MessageType::Decision,
            TaskKind::Act => MessageType::ControllerCommand,
            TaskKind::Robot => MessageType::RobotEvent,
        }
    }

    pub fn inputs(self) -> &'static [MessageType] {
        match self {
            TaskKind::JointsIn => &[],
            // The head's joint states place a cloud that comes in the camera's optical frame.
            TaskKind::CameraIn => &[MessageType::JointState],
            TaskKind::Perceive => &[MessageType::CameraFrame],
            TaskKind::Plan => &[MessageType::Observation, MessageType::RobotEvent],
            TaskKind::Act => &[MessageType::Decision, MessageType::JointState],
            TaskKind::Robot => &[MessageType::ControllerCommand],
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            TaskKind::CameraIn => "camera_in",
            TaskKind::JointsIn => "joints_in",
            TaskKind::Perceive => "perceive",
            TaskKind::Plan => "plan",
            TaskKind::Act => "act",
            TaskKind::Robot => "robot",
        }
    }
}

/// One task as the graph file writes it (`[[tasks]]` in config/appliance.toml).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    pub id: String,
    /// A kind name; checked at load (an unknown one is refused with the task named).
    pub kind: String,
    /// Expected rate (Hz) of a streaming task (0: none declared): the episode reports the measured
    /// rate against it, and a stream below half of it, at its end.
    #[serde(default)]
    pub rate_hz: f64,
    /// A result later than this is a missed deadline (for controllers, an error; for camera-in,
    /// the longest silence before it is named as the reason a percept did not come).
    pub deadline_ms: u64,
    /// Messages the task's input holds before a sender waits. Every cycle needs one task that
    /// declares it: that is where the loop's messages wait.
    #[serde(default)]
    pub capacity: Option<usize>,
    /// The ids of the tasks it sends to.
    #[serde(default)]
    pub to: Vec<String>,
    /// The host the task runs on; absent: this process.
    #[serde(default)]
    pub host: Option<String>,
}

/// A task of a checked graph.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub id: String,
    pub kind: TaskKind,
    pub rate_hz: f64,
    pub deadline_ms: u64,
    /// The input channel's capacity (1 where the file declares none).
    pub capacity: usize,
    pub host: Option<String>,
}

/// An edge of a checked graph: `from` sends `message` to `to`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Edge {
    pub from: String,
    pub to: String,
    pub message: MessageType,
}

/// A graph that passed every load check.
#[derive(Clone, Debug, PartialEq)]
pub struct Graph {
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
}

/// Why a graph file was refused; every variant names the task at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    #[error("task '{task}': unknown kind '{kind}' (known: camera_in, joints_in, perceive, plan, act, robot)")]
    UnknownKind { task: String, kind: String },
    #[error("task '{task}' is declared twice")]
    DuplicateId { task: String },
    #[error("task '{task}' sends to '{to}', which the graph does not declare")]
    DanglingEdge { task: String, to: String },
    #[error("task '{task}' sends {sent} to '{to}', which takes {takes}")]
    TypeMismatch {
        task: String,
        to: String,
        sent: MessageType,
        takes: String,
    },
    #[error("tasks {cycle} form a cycle and none of them declares a capacity: give one of them `capacity = N`")]
    CycleWithoutCapacity { cycle: String },
    #[error("task '{task}': capacity 0 would block every send; use 1 or more")]
    ZeroCapacity { task: String },
    #[error("task '{task}': rate_hz {rate} is not a rate")]
    BadRate { task: String, rate: f64 },
    #[error("the graph needs a task of kind {kind}: {why}")]
    Missing {
        kind: &'static str,
        why: &'static str,
    },
    #[error("task '{task}': a second task of kind {kind}; the appliance drives one")]
    SecondOfKind { task: String, kind: &'static str },
    #[error("task '{task}' runs on host '{host}': {why}")]
    Remote {
        task: String,
        host: String,
        why: &'static str,
    },
}

impl Graph {
    /// Checks the declared tasks: kinds, ids, edges and their message types, cycles and capacities,
    /// and that the kinds an episode needs are there exactly once.
    pub fn load(specs: &[TaskSpec]) -> Result<Graph, GraphError> {
        let mut nodes = Vec::with_capacity(specs.len());
        let mut seen = BTreeSet::new();
        for s in specs {
            let kind = TaskKind::ALL
                .into_iter()
                .find(|k| k.name() == s.kind)
                .ok_or_else(|| GraphError::UnknownKind {
                    task: s.id.clone(),
                    kind: s.kind.clone(),
                })?;
            if !seen.insert(s.id.as_str()) {
                return Err(GraphError::DuplicateId { task: s.id.clone() });
            }
            if s.capacity == Some(0) {
                return Err(GraphError::ZeroCapacity { task: s.id.clone() });
            }
            if !(s.rate_hz.is_finite() && s.rate_hz >= 0.0) {
                return Err(GraphError::BadRate {
                    task: s.id.clone(),
                    rate: s.rate_hz,
                });
            }
            nodes.push(Node {
                id: s.id.clone(),
                kind,
                rate_hz: s.rate_hz,
                deadline_ms: s.deadline_ms,
                capacity: s.capacity.unwrap_or(1),
                host: s.host.clone(),
            });
        }
        let kind_of: BTreeMap<&str, TaskKind> =
            nodes.iter().map(|n| (n.id.as_str(), n.kind)).collect();
        let mut edges = vec![];
        for s in specs {
            let from = kind_of[s.id.as_str()];
            for to in &s.to {
                let Some(&target) = kind_of.get(to.as_str()) else {
                    return Err(GraphError::DanglingEdge {
                        task: s.id.clone(),
                        to: to.clone(),
                    });
                };
                if !target.inputs().contains(&from.output()) {
                    let takes = target
                        .inputs()
                        .iter()
                        .map(|m| m.to_string())
                        .collect::<Vec<_>>();
                    return Err(GraphError::TypeMismatch {
                        task: s.id.clone(),
                        to: to.clone(),
                        sent: from.output(),
                        takes: if takes.is_empty() {
                            "nothing".into()
                        } else {
                            takes.join(", ")
                        },
                    });
                }
                edges.push(Edge {
                    from: s.id.clone(),
                    to: to.clone(),
                    message: from.output(),
                });
            }
        }
        let graph = Graph { nodes, edges };
        graph.check_cycles(specs)?;
        graph.check_kinds()?;
        graph.check_hosts()?;
        Ok(graph)
    }

    /// Another host runs perception (a GPU box), with the camera-in that feeds it; planning,
    /// acting and the robot link stay with the robot.
    fn check_hosts(&self) -> Result<(), GraphError> {
        let perceive_host = self.node(TaskKind::Perceive).and_then(|n| n.host.clone());
        for n in &self.nodes {
            let Some(host) = &n.host else { continue };
            let why = match n.kind {
                TaskKind::Perceive => continue,
                TaskKind::CameraIn if perceive_host.as_ref() == Some(host) => continue,
                TaskKind::CameraIn => "camera-in runs where the perceive task it feeds runs",
                _ => "only perceive (and its camera-in) can run on another host",
            };
            return Err(GraphError::Remote {
                task: n.id.clone(),
                host: host.clone(),
                why,
            });
        }
        if let (Some(h), Some(c)) = (&perceive_host, self.node(TaskKind::CameraIn)) {
            if c.host.as_ref() != Some(h) {
                return Err(GraphError::Remote {
                    task: c.id.clone(),
                    host: c.host.clone().unwrap_or_else(|| "this process".into()),
                    why: "camera-in runs where the perceive task it feeds runs",
                });
            }
        }
        Ok(())
    }

    /// The host of a task that runs in another process, if it does.
    pub fn remote_host(&self, kind: TaskKind) -> Option<&str> {
        self.node(kind).and_then(|n| n.host.as_deref())
    }

    /// Every cycle must pass through a task whose input capacity is declared.
    fn check_cycles(&self, specs: &[TaskSpec]) -> Result<(), GraphError> {
        let buffered: BTreeSet<&str> = specs
            .iter()
            .filter(|s| s.capacity.is_some())
            .map(|s| s.id.as_str())
            .collect();
        // Without the buffered tasks, what is left must be acyclic (depth-first search).
        let ids: Vec<&str> = self
            .nodes
            .iter()
            .map(|n| n.id.as_str())
            .filter(|id| !buffered.contains(id))
            .collect();
        let next = |id: &str| -> Vec<&str> {
            self.edges
                .iter()
                .filter(|e| e.from == id && !buffered.contains(e.to.as_str()))
                .map(|e| e.to.as_str())
                .collect()
        };
        #[derive(Clone, Copy, PartialEq)]
        enum Mark {
            New,
            Open,
            Done,
        }
        let mut mark: BTreeMap<&str, Mark> = ids.iter().map(|&i| (i, Mark::New)).collect();
        for &start in &ids {
            if mark[start] != Mark::New {
                continue;
            }
            let mut stack: Vec<(&str, Vec<&str>)> = vec![(start, next(start))];
            mark.insert(start, Mark::Open);
            while let Some((node, rest)) = stack.last_mut() {
                let node = *node;
                match rest.pop() {
                    None => {
                        mark.insert(node, Mark::Done);
                        stack.pop();
                    }
                    Some(n) if mark[n] == Mark::Open => {
                        let from = stack.iter().position(|(m, _)| *m == n).unwrap_or(0);
                        let cycle: Vec<String> = stack[from..]
                            .iter()
                            .map(|(m, _)| format!("'{m}'"))
                            .collect();
                        return Err(GraphError::CycleWithoutCapacity {
                            cycle: cycle.join(" -> "),
                        });
                    }
                    Some(n) if mark[n] == Mark::New => {
                        mark.insert(n, Mark::Open);
                        let more = next(n);
                        stack.push((n, more));
                    }
                    Some(_) => {}
                }
            }
        }
        Ok(())
    }

    /// The episode drives one task of each kind but joints_in, which may be left out (the arm is
    /// then planned from where it was sent).
    fn check_kinds(&self) -> Result<(), GraphError> {
        for kind in TaskKind::ALL {
            let of_kind: Vec<&Node> = self.nodes.iter().filter(|n| n.kind == kind).collect();
            if let Some(second) = of_kind.get(1) {
                return Err(GraphError::SecondOfKind {
                    task: second.id.clone(),
                    kind: kind.name(),
                });
            }
            if of_kind.is_empty() && kind != TaskKind::JointsIn {
                return Err(GraphError::Missing {
                    kind: kind.name(),
                    why: match kind {
                        TaskKind::CameraIn => "nothing would bring frames in",
                        TaskKind::Perceive => "nothing would turn frames into observations",
                        TaskKind::Plan => "nothing would decide",
                        TaskKind::Act => "nothing would turn decisions into motions",
                        _ => "nothing would reach the robot",
                    },
                });
            }
        }
        Ok(())
    }

    /// The one task of `kind` (load checked there is one, but for joints_in).
    pub fn node(&self, kind: TaskKind) -> Option<&Node> {
        self.nodes.iter().find(|n| n.kind == kind)
    }

    /// The task of `kind`; for kinds load guarantees.
    pub fn task(&self, kind: TaskKind) -> &Node {
        self.node(kind)
            .unwrap_or_else(|| panic!("a checked graph has a {} task", kind.name()))
    }

    /// The capacity of the channel from `from` into the task of kind `to`: the receiver's.
    pub fn capacity_into(&self, to: TaskKind) -> usize {
        self.node(to).map_or(1, |n| n.capacity)
    }

    /// Whether the graph wires `from` to a task of kind `to`.
    pub fn sends(&self, from: TaskKind, to: TaskKind) -> bool {
        let (Some(a), Some(b)) = (self.node(from), self.node(to)) else {
            return false;
        };
        self.edges.iter().any(|e| e.from == a.id && e.to == b.id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(id: &str, kind: &str, to: &[&str], capacity: Option<usize>) -> TaskSpec {
        TaskSpec {
            id: id.into(),
            kind: kind.into(),
            rate_hz: 0.0,
            deadline_ms: 100,
            capacity,
            to: to.iter().map(|s| s.to_string()).collect(),
            host: None,
        }
    }

    fn shipped() -> Vec<TaskSpec> {
        vec![
            spec("camera", "camera_in", &["perceive"], None),
            spec("joints", "joints_in", &["camera", "act"], None),
            spec("perceive", "perceive", &["plan"], Some(2)),
            spec("plan", "plan", &["act"], Some(4)),
            spec("act", "act", &["robot"], None),
            spec("robot", "robot", &["plan"], None),
        ]
    }

    #[test]
    fn the_shipped_wiring_loads_with_its_capacities_and_types() {
        let g = Graph::load(&shipped()).unwrap();
        assert_eq!(g.nodes.len(), 6);
        assert_eq!(g.capacity_into(TaskKind::Plan), 4);
        assert_eq!(g.capacity_into(TaskKind::Act), 1);
        assert!(g.sends(TaskKind::Robot, TaskKind::Plan));
        assert!(!g.sends(TaskKind::Plan, TaskKind::Robot));
        let e = g.edges.iter().find(|e| e.from == "robot").unwrap();
        assert_eq!(e.message, MessageType::RobotEvent);
    }

    #[test]
    fn an_unknown_kind_is_refused_with_the_task_named() {
        let mut s = shipped();
        s[2].kind = "percieve".into();
        let e = Graph::load(&s).unwrap_err();
        assert_eq!(
            e,
            GraphError::UnknownKind {
                task: "perceive".into(),
                kind: "percieve".into()
            }
        );
        assert!(e
            .to_string()
            .contains("task 'perceive': unknown kind 'percieve'"));
    }

    #[test]
    fn a_dangling_edge_is_refused_with_the_task_named() {
        let mut s = shipped();
        s[3].to = vec!["actt".into()];
        assert_eq!(
            Graph::load(&s).unwrap_err(),
            GraphError::DanglingEdge {
                task: "plan".into(),
                to: "actt".into()
            }
        );
    }

    #[test]
    fn an_edge_whose_message_type_the_receiver_does_not_take_is_refused() {
        let mut s = shipped();
        s[2].to = vec!["act".into()]; // observations straight to act
        let e = Graph::load(&s).unwrap_err();
        assert_eq!(
            e.to_string(),
            "task 'perceive' sends observation to 'act', which takes decision, joint_state"
        );
        let mut s = shipped();
        s[4].to = vec!["joints".into()];
        assert!(matches!(
            Graph::load(&s).unwrap_err(),
            GraphError::TypeMismatch { ref takes, .. } if takes == "nothing"
        ));
    }

    #[test]
    fn a_cycle_without_a_capacity_is_refused_naming_its_tasks() {
        let mut s = shipped();
        s[3].capacity = None; // plan -> act -> robot -> plan, nobody buffers
        let e = Graph::load(&s).unwrap_err();
        assert_eq!(
            e,
            GraphError::CycleWithoutCapacity {
                cycle: "'act' -> 'robot' -> 'plan'".into()
            }
        );
        // A capacity anywhere on the loop is enough.
        s[4].capacity = Some(2);
        Graph::load(&s).unwrap();
    }

    #[test]
    fn only_perception_moves_to_another_host_and_its_camera_in_with_it() {
        let mut s = shipped();
        s[0].host = Some("gpu".into());
        s[2].host = Some("gpu".into());
        let g = Graph::load(&s).unwrap();
        assert_eq!(g.remote_host(TaskKind::Perceive), Some("gpu"));
        assert_eq!(g.remote_host(TaskKind::Plan), None);
        s[0].host = None;
        assert_eq!(
            Graph::load(&s).unwrap_err().to_string(),
            "task 'camera' runs on host 'this process': camera-in runs where the perceive task it feeds runs"
        );
        let mut s = shipped();
        s[3].host = Some("gpu".into());
        assert_eq!(
            Graph::load(&s).unwrap_err().to_string(),
            "task 'plan' runs on host 'gpu': only perceive (and its camera-in) can run on another host"
        );
    }

    #[test]
    fn duplicates_zero_capacities_bad_rates_and_missing_kinds_are_refused() {
        let mut s = shipped();
        s[1].id = "camera".into();
        assert_eq!(
            Graph::load(&s).unwrap_err(),
            GraphError::DuplicateId {
                task: "camera".into()
            }
        );
        let mut s = shipped();
        s[4].capacity = Some(0);
        assert_eq!(
            Graph::load(&s).unwrap_err(),
            GraphError::ZeroCapacity { task: "act".into() }
        );
        let mut s = shipped();
        s[0].rate_hz = f64::NAN;
        assert!(matches!(
            Graph::load(&s).unwrap_err(),
            GraphError::BadRate { ref task, .. } if task == "camera"
        ));
        let mut s = shipped();
        s.retain(|t| t.kind != "camera_in");
        s[0].to = vec!["act".into()];
        assert_eq!(
            Graph::load(&s).unwrap_err().to_string(),
            "the graph needs a task of kind camera_in: nothing would bring frames in"
        );
        let mut s = shipped();
        s.retain(|t| t.kind != "joints_in");
        Graph::load(&s).expect("joints_in may be left out");
        let mut s = shipped();
        s.push(spec("perceive2", "perceive", &["plan"], None));
        assert_eq!(
            Graph::load(&s).unwrap_err(),
            GraphError::SecondOfKind {
                task: "perceive2".into(),
                kind: "perceive"
            }
        );
    }
}
