//! The INVIGORATE POMDP planner: pure, synchronous and deterministic (no clock, no threads, all
//! randomness from the request's seed).
//!
//! Flow of one step ([`PlanningState`], the one every caller drives): [`Belief::observe`] a percept
//! (Bayes with the KDE observation models), [`Belief::answer`] a reply (the textual observation
//! model), then [`plan`] the next action.

// Index loops read closer to the maths they implement.
#![allow(clippy::needless_range_loop)]

pub mod belief;
pub mod config;
pub mod error;
pub mod grasp_macros;
pub mod kde;
pub mod obs_model;
pub mod policy;
pub mod search;
pub mod step;
pub mod targets;

pub use belief::{Belief, Memory, ObjectBelief, PairBelief, MAX_OBJECTS};
pub use config::PlannerConfig;
pub use error::PlanError;
pub use obs_model::{ObservationModel, ObservationSamples, OpenQuestionSamples, RelationSamples};
pub use policy::{plan, ActionValue, Choice, Decision, PlanRequest, Policy};
pub use step::{decision_seed, PlanningState};
pub use targets::target_distribution;
