//! Simulation, apart from the services it stands in for:
//! - [`world`]: the simulated robot (a holonomic base on an annotated map, people, a ray-cast
//!   RGB-D camera, a planar laser), a [`socrates_robot::RobotBackend`] the robot service drives;
//! - [`oracle`]: the simulator-oracle perception backend (ground truth through a noise model);
//! - [`fast`]: the fast-forward mission platform (planned motion that takes no time);
//! - [`eval`]: the paper's search benchmark (SR, SPL, SPF, #FD) over it;
//! - [`launch`]: services in one process, started and stopped together (`socrates run`, tests);
//! - `spot` (feature `spot`): a fake Spot whose body and camera are the simulator's.
//!
//! The services do not depend on this crate; the `socrates` binary and the tests put the two
//! together.

pub mod eval;
pub mod fast;
pub mod launch;
pub mod oracle;
#[cfg(feature = "spot")]
pub mod spot;
pub mod world;

pub use fast::{people_planner, FastSim};
pub use launch::{Launch, LaunchError};
pub use oracle::{OracleNoise, SimOracle, SIM_HALF_FOV_RAD};
pub use world::{SimConfig, SimPerson, SimRobot, SimWorld, PERSON_RADIUS_M};
