//! What a robot backend provides. The service owns the safety gate and the network; a backend
//! only turns gated velocity into motion and produces sensor data.
//!
//! `sim` is in socrates-sim; `spot` (feature `spot`, [`crate::spot`]) hands each step's command to
//! a Spot session and returns the last reported state.

use std::sync::Arc;

use socrates_proto::{CameraFrame, LaserScan, Pose2D, Twist2D};

/// Why a backend could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error(transparent)]
    Map(#[from] socrates_map::MapError),
    #[error("start pose {0:?} is not free for the robot")]
    BadStart(Pose2D),
    #[error("sprites: {0}")]
    Sprites(String),
}

/// The outcome of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    pub pose: Pose2D,
    /// Body-frame velocity actually achieved.
    pub velocity: Twist2D,
    /// An obstacle blocked part of the motion.
    pub bumped: bool,
    /// Distance moved in this step, metres.
    pub travelled: f64,
}

/// A robot the service can drive.
pub trait RobotBackend: Send + 'static {
    /// Short name published in [`socrates_proto::RobotState::backend`].
    fn name(&self) -> &'static str;
    /// The current pose in the map frame.
    fn pose(&self) -> Pose2D;
    /// Applies `cmd` (already through the safety gate) for `dt` seconds.
    fn step(&mut self, cmd: Twist2D, dt: f64) -> StepResult;
    /// The sensors, shareable with the camera and laser tasks.
    fn sensors(&self) -> Arc<dyn Sensors>;
    /// How a backend that can be less than ready is (a real robot's link, lease, E-stop);
    /// `None` for one that always is. The service publishes changes as its health.
    fn status(&self) -> Option<BackendStatus> {
        None
    }
    /// The operator reset the service's E-stop: a backend with an E-stop of its own that
    /// latched (a real robot's motor lockout) may power on again.
    fn reset(&mut self) {}
}

/// A backend's own state, as [`RobotBackend::status`] reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BackendStatus {
    /// Commands can move the robot (or it is idle and could).
    pub ok: bool,
    /// What it is doing, in words (`powered`, `lease lost to tablet`...).
    pub detail: String,
}

/// Sensor data at a given pose. Called from blocking threads, so it may take milliseconds.
pub trait Sensors: Send + Sync + std::fmt::Debug {
    fn camera(&self, pose: Pose2D, stamp_ns: u64) -> Option<CameraFrame>;
    fn scan(&self, pose: Pose2D, stamp_ns: u64) -> Option<LaserScan>;
}
