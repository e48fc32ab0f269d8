//! The `spot` backend: a Boston Dynamics Spot through [`socrates_spot::driver::SpotDriver`].
//!
//! - Motion: each gated, collision-filtered twist becomes the driver's body-frame command; the
//!   driver streams it with robot-time `end_time`s (and as trajectories when slow). The service's
//!   300 ms deadman stays in front: when commands stop, the twist is zero and so is the robot.
//! - Pose: Spot's `odom → body`, anchored so the first reading is the configured start pose in
//!   the map (`map → odom` fixed from then on: odometry drift is not corrected; GraphNav
//!   localisation would replace the anchor).
//! - Camera: the driver's latest capture (colour JPEG, depth aligned with it, intrinsics from the
//!   image source), at the body's pose when it was taken, stamped in local time.
//! - Scan: a Spot has no planar laser, so the scan is made from the depth image (the nearest
//!   obstacle per column, the camera's field of view only) for navigation and the collision
//!   monitor.
//! - Status: the driver's health (connecting, time-syncing, observing, leased, powered,
//!   E-stopped, lease lost, link lost, faulted).

use std::sync::{Arc, Mutex};

use socrates_proto::{CameraFrame, CameraIntrinsics, DepthImage, Image, ImageEncoding, LaserScan, Pose2D, Twist2D};
use socrates_spot::driver::{Closed, SpotDriver, SpotHealth};

use crate::backend::{BackendStatus, RobotBackend, Sensors, StepResult};
use crate::collision::DepthConfig;

/// Captures older than this (robot time) are not published.
const MAX_FRAME_AGE_NS: i128 = 1_000_000_000;

/// `map → odom`, fixed at the first state.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    map_odom: Pose2D,
}

impl Anchor {
    fn new(start: Pose2D, odom_body: (f64, f64, f64)) -> Self {
        // map_odom = start ∘ odom_body⁻¹
        let theta = start.theta - odom_body.2;
        let (s, c) = theta.sin_cos();
        let x = start.x - (c * odom_body.0 - s * odom_body.1);
        let y = start.y - (s * odom_body.0 + c * odom_body.1);
        Self { map_odom: Pose2D::new(x, y, theta) }
    }

    fn to_map(self, odom_body: (f64, f64, f64)) -> Pose2D {
        let m = self.map_odom;
        let (s, c) = m.theta.sin_cos();
        let theta =
            (m.theta + odom_body.2 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        Pose2D::new(m.x + c * odom_body.0 - s * odom_body.1, m.y + s * odom_body.0 + c * odom_body.1, theta)
    }
}

/// A Spot the robot service can drive.
pub struct SpotBackend {
    driver: Arc<SpotDriver>,
    start: Pose2D,
    anchor: Arc<Mutex<Option<Anchor>>>,
    pose: Pose2D,
    /// How the depth image becomes a scan (the camera's height, the obstacle band).
    depth: DepthConfig,
    range_m: f64,
}

impl std::fmt::Debug for SpotBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpotBackend").field("pose", &self.pose).field("health", &self.driver.health()).finish()
    }
}

impl SpotBackend {
    /// Drives the robot of `driver`, whose first reported pose is `start` in the map.
    pub fn new(driver: SpotDriver, start: Pose2D) -> Self {
        let collision = crate::CollisionConfig::default();
        Self {
            driver: Arc::new(driver),
            start,
            anchor: Arc::new(Mutex::new(None)),
            pose: start,
            depth: collision.depth,
            range_m: collision.range_m,
        }
    }

    /// The camera's height and the obstacle band for the scan made from its depth (the
    /// collision monitor's defaults otherwise).
    pub fn with_depth(mut self, depth: DepthConfig) -> Self {
        self.depth = depth;
        self
    }

    /// Resolves when the Spot session has closed (lease returned, E-stop endpoint removed)
    /// after the backend is dropped.
    pub fn closed(&self) -> Closed {
        self.driver.closed()
    }

    pub fn health(&self) -> SpotHealth {
        self.driver.health()
    }

    fn map_pose(&self, odom_body: (f64, f64, f64)) -> Pose2D {
        let mut anchor = self.anchor.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        anchor.get_or_insert_with(|| Anchor::new(self.start, odom_body)).to_map(odom_body)
    }
}

impl RobotBackend for SpotBackend {
    fn name(&self) -> &'static str {
        "spot"
    }

    fn pose(&self) -> Pose2D {
        self.pose
    }

    fn step(&mut self, cmd: Twist2D, _dt: f64) -> StepResult {
        self.driver.command((cmd.vx, cmd.vy, cmd.omega));
        let before = self.pose;
        let (pose, velocity) = match self.driver.state() {
            Some((s, _)) => {
                (self.map_pose(s.odom_body), Twist2D { vx: s.velocity.0, vy: s.velocity.1, omega: s.velocity.2 })
            }
            None => (self.pose, Twist2D::ZERO),
        };
        self.pose = pose;
        StepResult { pose, velocity, bumped: false, travelled: before.distance(&pose) }
    }

    fn sensors(&self) -> Arc<dyn Sensors> {
        Arc::new(SpotSensors {
            driver: self.driver.clone(),
            anchor: self.anchor.clone(),
            last_frame: Mutex::new(0),
            last_scan: Mutex::new(0),
            depth: self.depth,
            range_m: self.range_m,
        })
    }

    fn reset(&mut self) {
        self.driver.reset();
    }

    fn status(&self) -> Option<BackendStatus> {
        let health = self.driver.health();
        Some(BackendStatus {
            ok: !matches!(
                health,
                SpotHealth::Faulted(_)
                    | SpotHealth::LinkLost(_)
                    | SpotHealth::Estopped
                    | SpotHealth::LeaseLost { .. }
                    | SpotHealth::Connecting
                    | SpotHealth::TimeSyncing
            ),
            detail: health.to_string(),
        })
    }
}

struct SpotSensors {
    driver: Arc<SpotDriver>,
    anchor: Arc<Mutex<Option<Anchor>>>,
    /// Robot time of the last capture handed out as a frame and as a scan: each is published
    /// once.
    last_frame: Mutex<i128>,
    last_scan: Mutex<i128>,
    depth: DepthConfig,
    range_m: f64,
}

impl std::fmt::Debug for SpotSensors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SpotSensors")
    }
}

impl SpotSensors {
    /// The latest capture as a frame, if it is newer than the last one `seen` handed out.
    fn fresh_frame(&self, seen: &Mutex<i128>, pose: Pose2D, stamp_ns: u64) -> Option<CameraFrame> {
        let image = self.driver.image()?;
        {
            let mut last = seen.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            if image.robot_time_ns <= *last {
                return None;
            }
            *last = image.robot_time_ns;
        }
        // A capture that waited (a slow link, a stalled image service) shows the world as it
        // was: dropped rather than published as now.
        if let Some(clock) = self.driver.clock() {
            let age_ns = socrates_spot::time::ns_of(&clock.robot_now()) - image.robot_time_ns;
            if age_ns > MAX_FRAME_AGE_NS {
                tracing::debug!(age_ms = age_ns as f64 / 1e6, "spot: stale camera frame dropped");
                return None;
            }
        }
        let anchor = *self.anchor.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let at = match (anchor, image.odom_body) {
            (Some(a), Some(ob)) => a.to_map(ob),
            _ => pose,
        };
        let stamp = self
            .driver
            .clock()
            .map_or(stamp_ns, |c| c.to_local_ns(&socrates_spot::time::timestamp(image.robot_time_ns)));
        let (fx, fy, cx, cy) = image.intrinsics;
        Some(CameraFrame {
            depth: image.depth_mm.map(|mm| DepthImage { width: image.width, height: image.height, millimetres: mm }),
            image: Image { encoding: ImageEncoding::Jpeg, width: image.width, height: image.height, data: image.jpeg },
            intrinsics: CameraIntrinsics { fx, fy, cx, cy },
            pose: at,
            stamp_ns: stamp,
            sim_truth: None,
        })
    }
}

impl Sensors for SpotSensors {
    fn camera(&self, pose: Pose2D, stamp_ns: u64) -> Option<CameraFrame> {
        self.fresh_frame(&self.last_frame, pose, stamp_ns)
    }

    /// A Spot has no planar laser: the scan is the depth image's nearest obstacle per column
    /// (the camera's field of view only; no return elsewhere), so navigation re-plans around
    /// what the camera sees.
    fn scan(&self, pose: Pose2D, stamp_ns: u64) -> Option<LaserScan> {
        let frame = self.fresh_frame(&self.last_scan, pose, stamp_ns)?;
        crate::collision::scan_from_depth(&frame, &self.depth, self.range_m, 360)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_anchor_maps_the_first_odom_pose_to_the_start() {
        let start = Pose2D::new(3.0, -2.0, 1.2);
        let first = (10.0, 4.0, -0.4);
        let a = Anchor::new(start, first);
        let p = a.to_map(first);
        assert!((p.x - 3.0).abs() < 1e-9 && (p.y + 2.0).abs() < 1e-9 && (p.theta - 1.2).abs() < 1e-9, "{p:?}");
        // One metre forward in the body frame is one metre along the start heading in the map.
        let fwd = (first.0 + (-0.4f64).cos(), first.1 + (-0.4f64).sin(), first.2);
        let q = a.to_map(fwd);
        assert!((q.x - (3.0 + 1.2f64.cos())).abs() < 1e-9 && (q.y - (-2.0 + 1.2f64.sin())).abs() < 1e-9, "{q:?}");
    }
}
