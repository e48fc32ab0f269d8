//! The simulator behind a fake Spot (feature `spot`): the simulated robot's kinematics (walls,
//! people, walkers giving way) move the fake's body, and the simulated camera is its hand
//! camera, so a whole mission can run through the `spot` backend against a robot that speaks
//! the Spot API.

use std::net::SocketAddr;
use std::sync::Arc;

use socrates_proto::{ImageEncoding, Pose2D, Twist2D};
use socrates_robot::{BackendError, RobotBackend, Sensors};
use socrates_spot::fake::{Body, Camera, FakeError, FakeImage, FakeSpot, FakeSpotConfig};

use crate::world::{SimConfig, SimRobot, SimWorld};

/// The simulated robot as the fake's body: odom is the map frame.
#[derive(Debug)]
pub struct SimBody(pub SimRobot);

impl Body for SimBody {
    fn step(&mut self, vx: f64, vy: f64, wz: f64, dt: f64) {
        self.0.step(Twist2D { vx, vy, omega: wz }, dt);
    }

    fn pose(&self) -> (f64, f64, f64) {
        let p = self.0.pose();
        (p.x, p.y, p.theta)
    }
}

/// The simulated camera as the fake's hand camera (JPEG colour, depth aligned with it).
#[derive(Debug)]
pub struct SimCamera(pub Arc<SimWorld>);

impl Camera for SimCamera {
    fn capture(&self, pose: (f64, f64, f64)) -> FakeImage {
        let stamp = socrates_proto::now_ns();
        let frame = self.0.camera(Pose2D::new(pose.0, pose.1, pose.2), stamp);
        let frame = frame.unwrap_or_else(|| self.0.observe(Pose2D::new(pose.0, pose.1, pose.2), stamp));
        let img = frame.image;
        let jpeg = if img.encoding == ImageEncoding::Jpeg {
            img.data
        } else {
            let mut out = Vec::new();
            let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85);
            // A frame that cannot be encoded goes out empty; the client reports it.
            let _ =
                image::ImageEncoder::write_image(enc, &img.data, img.width, img.height, image::ExtendedColorType::Rgb8);
            out
        };
        let k = frame.intrinsics;
        FakeImage {
            jpeg,
            width: img.width,
            height: img.height,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            depth_mm: frame.depth.map(|d| d.millimetres),
        }
    }
}

/// Why the simulated Spot could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimSpotError {
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error(transparent)]
    Fake(#[from] FakeError),
}

/// A fake Spot on `bind` whose body is the simulated robot of `sim` (its map, people and start)
/// and whose hand camera is the simulated camera (JPEG, with depth).
pub async fn start_sim_spot(
    sim: &SimConfig,
    bind: SocketAddr,
    config: FakeSpotConfig,
) -> Result<(FakeSpot, Arc<SimWorld>), SimSpotError> {
    let mut sim = sim.clone();
    sim.camera.encoding = ImageEncoding::Jpeg;
    sim.camera.depth = true;
    let robot = SimRobot::new(&sim)?;
    let world = robot.world().clone();
    let fake =
        FakeSpot::start(bind, config, Box::new(SimBody(robot)), Some(Arc::new(SimCamera(world.clone())))).await?;
    Ok((fake, world))
}

/// A backend whose camera frames get the simulator's ground truth at the frame's pose: lets the
/// simulated perception (the oracle) answer about frames that came through a fake Spot's image
/// service, which carries no truth. For simulation only: a real Spot's frames go to the offline
/// models.
#[derive(Debug)]
pub struct WithTruth<B> {
    pub inner: B,
    pub world: Arc<SimWorld>,
}

impl<B: RobotBackend> RobotBackend for WithTruth<B> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn pose(&self) -> Pose2D {
        self.inner.pose()
    }
    fn step(&mut self, cmd: Twist2D, dt: f64) -> socrates_robot::StepResult {
        self.inner.step(cmd, dt)
    }
    fn sensors(&self) -> Arc<dyn Sensors> {
        Arc::new(TruthSensors { inner: self.inner.sensors(), world: self.world.clone() })
    }
    fn status(&self) -> Option<socrates_robot::BackendStatus> {
        self.inner.status()
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}

#[derive(Debug)]
struct TruthSensors {
    inner: Arc<dyn Sensors>,
    world: Arc<SimWorld>,
}

impl Sensors for TruthSensors {
    fn camera(&self, pose: Pose2D, stamp_ns: u64) -> Option<socrates_proto::CameraFrame> {
        let mut frame = self.inner.camera(pose, stamp_ns)?;
        frame.sim_truth = self.world.observe(frame.pose, frame.stamp_ns).sim_truth;
        Some(frame)
    }
    fn scan(&self, pose: Pose2D, stamp_ns: u64) -> Option<socrates_proto::LaserScan> {
        self.inner.scan(pose, stamp_ns)
    }
}
