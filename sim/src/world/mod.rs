//! The simulator backend: a holonomic base on an annotated map, people who stand or walk their
//! scenario route (`walk`), a pinhole RGB-D camera rendered by ray casting, and a planar laser.
//!
//! Physics: body-frame velocity integrated in sub-steps of at most 2 cm (less than half the
//! robot radius and under one 5 cm cell), each checked as a 0.3 m disc against the grid and the
//! people; a blocked step slides along whichever axis is free, or stops. So the robot can never
//! cross a wall, whatever the command or time step.

use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock, RwLockReadGuard};

use socrates_map::{AnnotatedMap, Posture, ROBOT_RADIUS_M};
use socrates_proto::{CameraFrame, LaserScan, PersonAttributes, Pose2D, Twist2D};

use socrates_robot::{BackendError, RobotBackend, Sensors, StepResult};

mod camera;
mod sprites;
pub mod walk;

pub use camera::CameraConfig;
pub use sprites::{Sprite, SpriteLibrary};

pub use socrates_map::PERSON_RADIUS_M;

/// A person in the simulated world.
#[derive(Debug, Clone)]
pub struct SimPerson {
    pub id: String,
    pub pose: Pose2D,
    pub posture: Posture,
    pub attributes: PersonAttributes,
    /// Drawn as this photo cut-out when set; as a painted figure otherwise.
    pub sprite: Option<Arc<Sprite>>,
    /// Where a walking person is on their route; `None`: they stand still.
    pub walk: Option<walk::Walk>,
}

impl SimPerson {
    /// Top of the head above the floor, metres.
    pub fn height(&self) -> f64 {
        match self.posture {
            Posture::Standing => 1.7,
            Posture::Sitting => 1.3,
        }
    }
}

/// Simulator settings.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Map folder (`map.yaml`, `areas.yaml`, `scenarios.yaml`).
    pub map_dir: PathBuf,
    /// Where the robot starts; the map's default start when `None`.
    pub start: Option<Pose2D>,
    /// A folder of RGBA person cut-outs with a `sprites.csv` (see `docs/robot.md`); people are
    /// painted figures when `None`.
    pub sprites: Option<PathBuf>,
    pub camera: CameraConfig,
    /// Laser: number of beams over 360° and range.
    pub scan_beams: usize,
    pub scan_range_m: f64,
    /// Everyone without a route of their own wanders about the area they stand in (`socrates
    /// eval --moving`); those whose area is too small for a wander stand still.
    pub wander_all: bool,
}

impl SimConfig {
    pub fn new(map_dir: impl Into<PathBuf>) -> Self {
        Self {
            map_dir: map_dir.into(),
            start: None,
            sprites: None,
            camera: CameraConfig::default(),
            scan_beams: 360,
            scan_range_m: 10.0,
            wander_all: false,
        }
    }
}

/// The simulated world, shared by physics and sensors: static but for the people who walk.
#[derive(Debug)]
pub struct SimWorld {
    pub map: AnnotatedMap,
    /// Everyone, where they are now (read with [`SimWorld::people`]; the robot's steps move the
    /// walkers).
    pub people: RwLock<Vec<SimPerson>>,
    pub camera: CameraConfig,
    pub scan_beams: usize,
    pub scan_range_m: f64,
}

impl SimWorld {
    /// Builds the world from a map's scenario (targets and distractors).
    pub fn new(map: AnnotatedMap, config: &SimConfig) -> Result<Self, BackendError> {
        let library = match &config.sprites {
            Some(dir) => Some(SpriteLibrary::load(dir)?),
            None => None,
        };
        let people = map
            .scenario
            .everyone()
            .map(|p| {
                let sprite = library.as_ref().and_then(|lib| lib.for_person(p.sprite.as_deref(), &p.id, &p.attributes));
                SimPerson {
                    id: p.id.clone(),
                    pose: p.pose(),
                    posture: p.posture,
                    attributes: p.attributes.clone(),
                    sprite,
                    walk: map
                        .route_of(p)
                        .or_else(|| {
                            let pose = p.pose();
                            let area = map.area_at(pose.x, pose.y).filter(|_| config.wander_all)?;
                            map.wander_route(&p.id, pose, &area.label).ok()
                        })
                        .map(|r| walk::Walk::new(p.pose(), &r)),
                }
            })
            .collect();
        Ok(Self {
            map,
            people: RwLock::new(people),
            camera: config.camera.clone(),
            scan_beams: config.scan_beams,
            scan_range_m: config.scan_range_m,
        })
    }

    /// The camera's ground truth from `pose` without rendering pixels (fast-forward benchmarks;
    /// see [`camera::observe`]).
    pub fn observe(&self, pose: Pose2D, stamp_ns: u64) -> CameraFrame {
        camera::observe(self, pose, stamp_ns)
    }

    /// A world of its own with the same map, sensors and people where they are now (one per
    /// benchmark episode when people walk: episodes run in parallel).
    pub fn fresh(&self) -> SimWorld {
        SimWorld {
            map: self.map.clone(),
            people: RwLock::new(self.people().clone()),
            camera: self.camera.clone(),
            scan_beams: self.scan_beams,
            scan_range_m: self.scan_range_m,
        }
    }

    /// Everyone, where they are now.
    pub fn people(&self) -> RwLockReadGuard<'_, Vec<SimPerson>> {
        // A panic while the walkers moved leaves poses that are still poses.
        self.people.read().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Everyone's position now, as the simulated operator asks for it at each question.
    pub fn where_everyone_is(self: &Arc<Self>) -> socrates_search::operator::WhereEveryoneIs {
        let world = Arc::clone(self);
        Arc::new(move || world.people().iter().map(|p| (p.id.clone(), (p.pose.x, p.pose.y))).collect())
    }

    /// Sends person `id` off on `route` from where they stand now (a scenario event: someone
    /// sets off when the robot comes for them). The route is checked as a map's are.
    pub fn send_on_route(&self, id: &str, route: &socrates_map::Route) -> Result<(), socrates_map::MapError> {
        let mut people = self.people.write().unwrap_or_else(std::sync::PoisonError::into_inner);
        let Some(p) = people.iter_mut().find(|p| p.id == id) else {
            return Err(socrates_map::MapError::BadPerson { id: id.to_owned(), reason: "nobody of that id".into() });
        };
        self.map.validate_route(id, p.pose, route)?;
        p.walk = Some(walk::Walk::new(p.pose, route));
        Ok(())
    }

    /// Moves the walkers on by `dt` seconds, giving way to the robot at `robot`.
    pub fn advance_people(&self, dt: f64, robot: (f64, f64)) {
        let mut people = self.people.write().unwrap_or_else(std::sync::PoisonError::into_inner);
        for p in people.iter_mut() {
            if let Some(w) = p.walk.as_mut() {
                w.advance(&mut p.pose, dt, &self.map.grid, robot);
            }
        }
    }

    /// True when a robot disc at `(x, y)` touches no wall and no person.
    pub fn robot_fits(&self, x: f64, y: f64) -> bool {
        self.map.grid.disc_is_free(x, y, ROBOT_RADIUS_M)
            && self.people().iter().all(|p| (p.pose.x - x).hypot(p.pose.y - y) >= ROBOT_RADIUS_M + PERSON_RADIUS_M)
    }

    /// Distance along a ray to the nearest wall or person, at most `max`.
    pub fn ray(&self, x: f64, y: f64, angle: f64, max: f64) -> f64 {
        let mut d = self.map.grid.ray_cast(x, y, angle, max);
        let (dx, dy) = (angle.cos(), angle.sin());
        for p in self.people().iter() {
            let (ox, oy) = (p.pose.x - x, p.pose.y - y);
            let along = ox * dx + oy * dy;
            if along <= 0.0 {
                continue;
            }
            let perp2 = ox * ox + oy * oy - along * along;
            let r2 = PERSON_RADIUS_M * PERSON_RADIUS_M;
            if perp2 <= r2 {
                let hit = along - (r2 - perp2).sqrt();
                if hit > 0.0 {
                    d = d.min(hit);
                }
            }
        }
        d
    }
}

impl Sensors for SimWorld {
    fn camera(&self, pose: Pose2D, stamp_ns: u64) -> Option<CameraFrame> {
        Some(camera::render(self, pose, stamp_ns))
    }

    fn scan(&self, pose: Pose2D, stamp_ns: u64) -> Option<LaserScan> {
        let n = self.scan_beams.max(1);
        let inc = std::f64::consts::TAU / n as f64;
        let angle_min = -std::f64::consts::PI;
        let ranges = (0..n)
            .map(|i| self.ray(pose.x, pose.y, pose.theta + angle_min + i as f64 * inc, self.scan_range_m) as f32)
            .collect();
        Some(LaserScan { pose, angle_min, angle_increment: inc, range_max: self.scan_range_m, ranges, stamp_ns })
    }
}

/// The simulated robot.
#[derive(Debug)]
pub struct SimRobot {
    world: Arc<SimWorld>,
    pose: Pose2D,
}

/// Longest single integration move, metres.
const MAX_SUBSTEP_M: f64 = 0.02;

impl SimRobot {
    /// Loads the map and places the robot at the configured (or default) start.
    pub fn new(config: &SimConfig) -> Result<Self, BackendError> {
        let map = AnnotatedMap::load(&config.map_dir)?;
        let start = config.start.unwrap_or_else(|| map.default_start());
        let world = Arc::new(SimWorld::new(map, config)?);
        Self::with_world(world, start)
    }

    /// A robot at `start` in an existing world.
    pub fn with_world(world: Arc<SimWorld>, start: Pose2D) -> Result<Self, BackendError> {
        if !start.is_finite() || !world.robot_fits(start.x, start.y) {
            return Err(BackendError::BadStart(start));
        }
        Ok(Self { world, pose: start })
    }

    pub fn world(&self) -> &Arc<SimWorld> {
        &self.world
    }

    /// Map folder the world was loaded from.
    pub fn map_dir(&self) -> &Path {
        &self.world.map.dir
    }
}

fn wrap_angle(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    t - std::f64::consts::PI
}

impl RobotBackend for SimRobot {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn pose(&self) -> Pose2D {
        self.pose
    }

    fn step(&mut self, cmd: Twist2D, dt: f64) -> StepResult {
        let dt = if dt.is_finite() { dt.clamp(0.0, 0.5) } else { 0.0 };
        let speed = cmd.vx.hypot(cmd.vy);
        let n = ((speed * dt / MAX_SUBSTEP_M).ceil() as usize).max(1);
        let h = dt / n as f64;
        let start = self.pose;
        // The people walk first, giving way to the robot where it stands.
        self.world.advance_people(dt, (start.x, start.y));
        let mut bumped = false;
        for _ in 0..n {
            let theta = self.pose.theta + cmd.omega * h / 2.0;
            let (c, s) = (theta.cos(), theta.sin());
            let dx = (cmd.vx * c - cmd.vy * s) * h;
            let dy = (cmd.vx * s + cmd.vy * c) * h;
            let (x, y) = (self.pose.x, self.pose.y);
            let (nx, ny) = if self.world.robot_fits(x + dx, y + dy) {
                (x + dx, y + dy)
            } else {
                bumped = true;
                // Slide along the obstacle when one axis is still free.
                if dx.abs() >= dy.abs() && self.world.robot_fits(x + dx, y) {
                    (x + dx, y)
                } else if self.world.robot_fits(x, y + dy) {
                    (x, y + dy)
                } else if self.world.robot_fits(x + dx, y) {
                    (x + dx, y)
                } else {
                    (x, y)
                }
            };
            self.pose = Pose2D::new(nx, ny, wrap_angle(self.pose.theta + cmd.omega * h));
        }
        let travelled = start.distance(&self.pose);
        // Report the velocity actually achieved (body frame), so a blocked robot reads zero.
        let velocity = if dt > 0.0 {
            let (c, s) = (start.theta.cos(), start.theta.sin());
            let (wx, wy) = ((self.pose.x - start.x) / dt, (self.pose.y - start.y) / dt);
            Twist2D { vx: wx * c + wy * s, vy: -wx * s + wy * c, omega: cmd.omega }
        } else {
            Twist2D::ZERO
        };
        StepResult { pose: self.pose, velocity, bumped, travelled }
    }

    fn sensors(&self) -> Arc<dyn Sensors> {
        self.world.clone()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests;
