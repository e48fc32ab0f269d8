//! Boston Dynamics Spot, over its gRPC API.
//!
//! - [`config`]: where the robot is and who we are (always built: the CLI parses it either way).
//! - `api` (feature `spot`): the messages, clients and servers generated at build time from the
//!   `bosdyn-api` wheel's descriptors (see `build.rs`; nothing generated is committed).
//! - `client` (feature `spot`): one RPC per call, with auth, robot time and typed errors.
//! - `driver` (feature `spot`): the session a robot backend needs — auth (re-minted), time sync,
//!   lease (acquired only when commanded, never taken), E-stop keep-alive, power, stand,
//!   velocity and slow-speed trajectory commands, state and images — as a background task.
//! - `fake` (feature `spot`): a fake Spot, stricter than the real one, for the tests.
//!
//! The session follows the Spot SDK's order: auth → directory → time sync → lease → E-stop →
//! power on → stand → `SE2VelocityCommand` with an `end_time` in robot time.

pub mod config;

#[cfg(feature = "spot")]
pub mod api;
#[cfg(feature = "spot")]
pub mod client;
#[cfg(feature = "spot")]
pub mod driver;
#[cfg(feature = "spot")]
pub mod fake;
#[cfg(feature = "spot")]
pub mod time;

pub use config::{ConfigError, Credentials, SpotConfig};

/// True when this build can drive a Spot (the `spot` feature).
pub const SUPPORTED: bool = cfg!(feature = "spot");
