//! Fast-forward platform for the benchmark: the simulator's world and camera geometry (ground
//! truth only, no pixels), path-planned motion that takes no time, the sim-oracle perception
//! backend called in-process, and the simulated operator. The mission code is the search
//! service's own ([`socrates_search::mission`]), written against [`Platform`].

use std::time::Duration;

use socrates_map::{GridPlanner, PERSON_RADIUS_M};
use socrates_nav::PLAN_RADIUS_M;
use socrates_perception::PerceptionBackend;
use socrates_proto::EventKind;
use socrates_proto::{
    AppearanceAnswer, BoundingBox, CameraFrame, MissionEvent, MissionStatus, OperatorAnswer, OperatorQuestion,
    PerceptionInput, PersonDetection, Pose2D, RobotState, Severity, Twist2D,
};
use socrates_search::operator::SimOperator;
use socrates_search::platform::{Platform, PlatformError};

use crate::oracle::SimOracle;
use crate::world::SimWorld;

/// The planner of a simulated world: its map, with its people as people — passed at reduced
/// clearance, asked to make way where nothing else fits — rather than walls.
pub fn people_planner(world: &SimWorld) -> GridPlanner<'_> {
    let people: Vec<(f64, f64)> = world.people().iter().map(|p| (p.pose.x, p.pose.y)).collect();
    GridPlanner::new(&world.map.grid, PLAN_RADIUS_M).with_people(&people, PERSON_RADIUS_M)
}

/// Fast-forward platform for benchmarks (see the module docs). Motion follows planned paths
/// instantly; the odometer adds their length.
#[derive(Debug)]
pub struct FastSim<'w> {
    world: &'w SimWorld,
    planner: &'w GridPlanner<'w>,
    oracle: SimOracle,
    operator: SimOperator,
    pose: Pose2D,
    odometer: f64,
    stamp_ns: u64,
    pub trajectory: Vec<(f64, f64)>,
    pub events: Vec<MissionEvent>,
}

impl<'w> FastSim<'w> {
    /// `planner` is [`people_planner`] of `world`.
    pub fn new(
        world: &'w SimWorld,
        planner: &'w GridPlanner<'w>,
        start: Pose2D,
        oracle: SimOracle,
        operator: SimOperator,
    ) -> Self {
        Self {
            world,
            planner,
            oracle,
            operator,
            pose: start,
            odometer: 0.0,
            stamp_ns: 1,
            trajectory: vec![(start.x, start.y)],
            events: Vec::new(),
        }
    }

    fn input(frame: &CameraFrame) -> PerceptionInput {
        PerceptionInput { image: frame.image.clone(), sim_truth: frame.sim_truth.clone() }
    }
}

impl Platform for FastSim<'_> {
    async fn state(&mut self) -> Result<RobotState, PlatformError> {
        Ok(RobotState {
            pose: self.pose,
            velocity: Twist2D::ZERO,
            estopped: false,
            command_fresh: false,
            bumped: false,
            odometer_m: self.odometer,
            backend: "fast-sim".into(),
            stamp_ns: self.stamp_ns,
            driver: None,
            refused_commands: 0,
            blocked_m: None,
        })
    }

    async fn go_to(&mut self, goal: (f64, f64)) -> Result<Pose2D, PlatformError> {
        let goal = if self.planner.fits(goal.0, goal.1) {
            goal
        } else {
            self.planner
                .nearest_free(goal.0, goal.1)
                // A goal a person covers moves beside them.
                .filter(|g| (g.0 - goal.0).hypot(g.1 - goal.1) < 1.0)
                .ok_or_else(|| PlatformError::Unreachable(format!("({:.1}, {:.1}) is blocked", goal.0, goal.1)))?
        };
        let path = self
            .planner
            .plan((self.pose.x, self.pose.y), goal)
            .map_err(|e| PlatformError::Unreachable(e.to_string()))?;
        if let Some(p) = self.planner.make_way_point(&path) {
            // The simulated person steps aside when asked (the path then runs where they stood).
            self.stamp_ns += 1;
            self.events.push(MissionEvent {
                // The mission's id, from the first event it published (its prior).
                mission_id: self.events.first().map(|e| e.mission_id.clone()).unwrap_or_default(),
                severity: Severity::Warning,
                kind: EventKind::MakeWay,
                message: format!("a person stands in the way at ({:.1}, {:.1}): asking them to make way", p.0, p.1),
                pose: Some(self.pose),
                person: None,
                stamp_ns: self.stamp_ns,
            });
        }
        self.odometer += socrates_map::path_length(&path);
        if let [.., a, b] = path.as_slice() {
            self.pose.theta = (b.1 - a.1).atan2(b.0 - a.0);
        }
        self.trajectory.extend(path.iter().skip(1));
        self.pose.x = goal.0;
        self.pose.y = goal.1;
        self.stamp_ns += 1;
        Ok(self.pose)
    }

    async fn turn_to(&mut self, heading: f64) -> Result<Pose2D, PlatformError> {
        self.pose.theta = heading.sin().atan2(heading.cos());
        self.stamp_ns += 1;
        Ok(self.pose)
    }

    async fn capture(&mut self) -> Result<CameraFrame, PlatformError> {
        self.stamp_ns += 1;
        Ok(self.world.observe(self.pose, self.stamp_ns))
    }

    async fn detect(&mut self, frame: &CameraFrame) -> Result<Vec<PersonDetection>, PlatformError> {
        self.oracle.detect(&Self::input(frame)).map_err(|e| PlatformError::Perception(e.message))
    }

    async fn appearance(
        &mut self,
        frame: &CameraFrame,
        person: Option<BoundingBox>,
        text: &str,
    ) -> Result<AppearanceAnswer, PlatformError> {
        self.oracle
            .appearance(&Self::input(frame), person.as_ref(), text)
            .map_err(|e| PlatformError::Perception(e.message))
    }

    async fn ask(&mut self, q: OperatorQuestion, _timeout: Duration) -> Result<Option<OperatorAnswer>, PlatformError> {
        Ok(Some(self.operator.answer(&q)))
    }

    async fn status(&mut self, _status: &MissionStatus) {}

    async fn event(&mut self, event: MissionEvent) {
        self.events.push(event);
    }
}
