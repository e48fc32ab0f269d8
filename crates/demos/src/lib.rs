//! Approach demonstrations, apart from the approach service that learns from them:
//! - [`grid`]: the robot's state in the person's frame and the paper's state grid;
//! - [`demo`]: the demonstration file format (load, validate, save);
//! - [`record`]: turning robot poses driven by someone into a demonstration.
//!
//! The console records demonstrations with these, without linking the approach service.

pub mod demo;
pub mod grid;
pub mod record;

pub use demo::{DemoError, DemoSet, Demonstration};
pub use grid::{person_frame, State, StateGrid};
pub use record::Recorder;
