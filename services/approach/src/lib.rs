//! The approach phase: walk up to the confirmed person in a way people find comfortable.
//!
//! Paper section IV. A reward over the robot's pose in the person's frame is learned from
//! demonstrations ([`kdmrl`], solved exactly through the grid kernel's Kronecker structure)
//! and distilled from an LLM's advice ([`kd`]); [`reward`] combines them; [`fmt`] plans on the
//! reward-weighted cost in SE(2); [`exec`] turns the plan into velocity commands.

pub mod bench;
pub mod eval;
pub mod exec;
pub mod expert;
pub mod fmt;
pub mod kd;
pub mod kdmrl;
pub mod reward;
pub mod service;
pub mod svg;

// The state grid, the demonstration format and the recorder (shared with the console).
pub use socrates_demos::{demo, grid, record};

pub use demo::{DemoError, DemoSet, Demonstration};
pub use grid::{State, StateGrid};
pub use kdmrl::{KdmrlParams, LearnedReward, RewardFileError};
pub use reward::{ApproachReward, Method};
