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

/// How long the fast-forward robot's actions take when people walk ([`FastSim::moving`]): it
/// drives at this speed, a turn takes this long, a capture this long, an operator's answer
/// this long.
pub const DRIVE_MPS: f64 = 0.5;
pub const TURN_S: f64 = 1.0;
pub const CAPTURE_S: f64 = 0.2;
pub const ANSWER_S: f64 = 4.0;
/// The people's time step.
const WALK_STEP_S: f64 = 0.1;

/// The planner of a world whose walkers move: its map with only the people who stand still;
/// walkers give way to the robot instead.
pub fn standing_people_planner(world: &SimWorld) -> GridPlanner<'_> {
    let people: Vec<(f64, f64)> =
        world.people().iter().filter(|p| p.walk.is_none()).map(|p| (p.pose.x, p.pose.y)).collect();
    GridPlanner::new(&world.map.grid, PLAN_RADIUS_M).with_people(&people, PERSON_RADIUS_M)
}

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
    /// Time passes and the walkers walk (see [`DRIVE_MPS`]).
    moving: bool,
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
            moving: false,
            trajectory: vec![(start.x, start.y)],
            events: Vec::new(),
        }
    }

    /// Time passes with each action and the people who walk (routes, wanderers) move on while
    /// the robot drives, turns, looks and waits for answers. Without it, nobody moves.
    pub fn moving(mut self, moving: bool) -> Self {
        self.moving = moving;
        self
    }

    /// Lets `seconds` pass with the robot at `at` (the stamps keep the simulated time).
    fn pass(&mut self, seconds: f64, at: (f64, f64)) {
        if !self.moving {
            return;
        }
        self.stamp_ns += (seconds * 1e9) as u64;
        let mut left = seconds;
        while left > 1e-9 {
            let dt = left.min(WALK_STEP_S);
            self.world.advance_people(dt, at);
            left -= dt;
        }
    }

    /// Drives `path` at [`DRIVE_MPS`], the people walking meanwhile.
    fn drive(&mut self, path: &[(f64, f64)]) {
        if !self.moving {
            return;
        }
        self.stamp_ns += (socrates_map::path_length(path) / DRIVE_MPS * 1e9) as u64;
        for w in path.windows(2) {
            let (a, b) = (w[0], w[1]);
            let steps = ((a.0 - b.0).hypot(a.1 - b.1) / (DRIVE_MPS * WALK_STEP_S)).ceil().max(1.0) as usize;
            for k in 1..=steps {
                let t = k as f64 / steps as f64;
                self.world.advance_people(
                    (a.0 - b.0).hypot(a.1 - b.1) / DRIVE_MPS / steps as f64,
                    (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t),
                );
            }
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
        self.drive(&path);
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
        self.pass(TURN_S, (self.pose.x, self.pose.y));
        self.pose.theta = heading.sin().atan2(heading.cos());
        self.stamp_ns += 1;
        Ok(self.pose)
    }

    async fn capture(&mut self) -> Result<CameraFrame, PlatformError> {
        self.pass(CAPTURE_S, (self.pose.x, self.pose.y));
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
        // People walk: the operator sees where everyone is now, not where they started.
        let now: Vec<(String, (f64, f64))> =
            self.world.people().iter().map(|p| (p.id.clone(), (p.pose.x, p.pose.y))).collect();
        let answer = self.operator.answer_among(&q, &now);
        self.pass(ANSWER_S, (self.pose.x, self.pose.y));
        Ok(Some(answer))
    }

    async fn status(&mut self, _status: &MissionStatus) {}

    async fn event(&mut self, event: MissionEvent) {
        self.events.push(event);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use std::path::Path;

    use socrates_map::AnnotatedMap;

    use super::*;
    use crate::eval::block_on;
    use crate::world::SimConfig;

    fn poses(world: &SimWorld) -> Vec<Pose2D> {
        world.people().iter().map(|p| p.pose).collect()
    }

    #[test]
    fn walkers_move_only_while_time_passes_and_the_planner_leaves_them_out() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/house");
        let map = AnnotatedMap::load(&dir).unwrap();
        let world = SimWorld::new(map.clone(), &SimConfig { wander_all: true, ..SimConfig::new(&dir) }).unwrap();
        let walkers = world.people().iter().filter(|p| p.walk.is_some()).count();
        assert!(walkers >= 3, "only {walkers} of the house's people wander");
        let planner = standing_people_planner(&world);
        let start = map.default_start();
        let before = poses(&world);
        // Without `moving`, a turn, a look and an answer leave everyone where they were.
        let mut still = FastSim::new(&world, &planner, start, SimOracle::default(), SimOperator::new(&map, None));
        block_on(still.turn_to(1.0)).unwrap();
        block_on(still.capture()).unwrap();
        assert_eq!(poses(&world), before);
        // With it, a 3 m drive (6 s) and a turn move the walkers on.
        let mut moving =
            FastSim::new(&world, &planner, start, SimOracle::default(), SimOperator::new(&map, None)).moving(true);
        block_on(moving.go_to((start.x - 3.0, start.y))).unwrap();
        block_on(moving.turn_to(0.0)).unwrap();
        let moved = before.iter().zip(poses(&world)).map(|(a, b)| a.distance(&b)).fold(0.0, f64::max);
        assert!(moved > 1.0, "the farthest walker moved {moved:.2} m");
        // Each walker is still in a free spot of the map.
        assert!(poses(&world).iter().all(|p| map.grid.disc_is_free(p.x, p.y, socrates_map::WALK_RADIUS_M)));
        // A fresh world starts from where this one's people are.
        assert_eq!(poses(&world.fresh()), poses(&world));
    }

    /// Two 6 x 6 m rooms side by side, a 1 m door between them: `left` (x < 6) and `right`.
    fn two_rooms(dir: &Path, people: &str, distractors: &str, start: [f64; 3]) -> AnnotatedMap {
        socrates_map::OccupancyGrid::from_predicate(240, 120, 0.05, (0.0, 0.0), |x, y| {
            let inside = (0.2..11.8).contains(&x) && (0.2..5.8).contains(&y);
            let wall = (5.9..6.1).contains(&x) && !(2.5..3.5).contains(&y);
            inside && !wall
        })
        .unwrap()
        .save(dir)
        .unwrap();
        std::fs::write(
            dir.join("areas.yaml"),
            "areas:\n  - label: left\n    polygon: [[0.2, 0.2], [6.0, 0.2], [6.0, 5.8], [0.2, 5.8]]\n  - label: right\n    polygon: [[6.0, 0.2], [11.8, 0.2], [11.8, 5.8], [6.0, 5.8]]\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("scenarios.yaml"),
            format!(
                "default_start: [{}, {}, {}]\nbudget: {{path_length_m: 80, max_false_detections: 6}}\npeople:\n{people}distractors:\n{distractors}",
                start[0], start[1], start[2]
            ),
        )
        .unwrap();
        AnnotatedMap::load(dir).unwrap()
    }

    fn person(id: &str, pose: [f64; 2], shirt: &str, hair: &str, walk: &str) -> String {
        format!(
            "  - id: {id}\n    appearance: \"wearing a {shirt} shirt\"\n    clue: \"someone\"\n    pose: [{}, {}, 0.0]\n    attributes: {{upper_colour: {shirt}, upper_garment: shirt, pattern: plain, hair_colour: {hair}, hat: null}}\n{walk}",
            pose[0], pose[1]
        )
    }

    /// One mission for `target` in a world where people walk, with an exact oracle and the
    /// simulated operator; `prior` over (left, right).
    fn walking_mission(
        map: &AnnotatedMap,
        dir: &Path,
        target: &str,
        prior: [f64; 2],
        memory: bool,
    ) -> (socrates_search::mission::MissionOutcome, Vec<String>, SimWorld) {
        let world = SimWorld::new(map.clone(), &SimConfig::new(dir)).unwrap();
        let planner = standing_people_planner(&world);
        let person = map.scenario.person(target).unwrap();
        let request = socrates_proto::MissionRequest {
            mission_id: "walking".into(),
            appearance: person.appearance.clone(),
            clue: person.clue.clone(),
            map: map.name.clone(),
            search: socrates_proto::SearchMethod::Socrates,
            approach: socrates_proto::ApproachMethod::Baseline,
        };
        let mut cfg =
            socrates_search::mission::SearchConfig::new(socrates_proto::SearchMethod::Socrates, map.scenario.budget);
        cfg.hfov_rad = world.camera.hfov_deg.to_radians();
        cfg.remember_by_appearance = memory;
        let oracle = SimOracle { noise: crate::OracleNoise::exact() };
        let operator = SimOperator::new(map, Some(target.into()));
        let mut platform = FastSim::new(&world, &planner, map.default_start(), oracle, operator).moving(true);
        let prior = socrates_search::prior::Prior { source: socrates_proto::PriorSource::Uniform, p: prior.to_vec() };
        let outcome = block_on(socrates_search::mission::run(
            &mut platform,
            std::sync::Arc::new(map.clone()),
            &request,
            prior,
            &cfg,
        ));
        let log = platform.events.iter().map(|e| format!("{} {}", e.kind, e.message)).collect();
        let world = world.fresh();
        (outcome, log, world)
    }

    #[test]
    fn a_target_who_left_the_room_before_the_robot_arrived_is_still_found() {
        let dir = tempfile::tempdir().unwrap();
        // The prior sends the robot to the left room, where the target stood; they walk out
        // through the door to the far corner of the right room as the mission starts.
        let walk = "    route: {waypoints: [[5.0, 3.0], [7.0, 3.0], [11.2, 0.7]], speed_mps: 1.2}\n";
        let map = two_rooms(
            dir.path(),
            &person("target", [1.5, 4.5], "red", "white", walk),
            "  - id: bystander\n    pose: [3.0, 1.0, 0.0]\n    attributes: {upper_colour: green, upper_garment: shirt, pattern: plain, hair_colour: brown, hat: null}\n",
            [11.0, 5.0, 3.1],
        );
        let (outcome, log, world) = walking_mission(&map, dir.path(), "target", [0.95, 0.05], false);
        let found = outcome.result.as_ref().unwrap_or_else(|e| panic!("{e}: {log:#?}"));
        let now = world.people().iter().find(|p| p.id == "target").unwrap().pose;
        assert!(now.x > 6.0, "the target walked into the right room: {now:?}");
        // Seen and confirmed on their way (they walk on while the operator answers), far from
        // where the scenario put them, with nobody else asked about.
        assert!(found.person.0 > 5.5, "found at {:?}", found.person);
        assert_eq!((outcome.questions, outcome.false_detections), (1, 0), "{log:#?}");
    }

    #[test]
    fn a_rejected_look_alike_who_keeps_walking_past_is_asked_about_once_with_the_memory() {
        let dir = tempfile::tempdir().unwrap();
        // A look-alike (red shirt, black hair) paces the left room, where the prior sends the
        // robot; the target (red shirt, white hair) stands in the right room.
        let pacing = "    route: {waypoints: [[5.2, 1.0], [0.8, 1.0]], speed_mps: 0.8, repeat: true}\n";
        let map = two_rooms(
            dir.path(),
            &person("target", [10.5, 4.5], "red", "white", ""),
            &format!(
                "  - id: lookalike\n    pose: [0.8, 4.8, 0.0]\n    attributes: {{upper_colour: red, upper_garment: shirt, pattern: plain, hair_colour: black, hat: null}}\n{}",
                pacing.replace("[0.8, 1.0]", "[0.8, 4.8]").replace("[5.2, 1.0]", "[5.2, 1.0], [5.2, 4.8]")
            ),
            [0.8, 0.6, 0.0],
        );
        let (with_memory, log, _) = walking_mission(&map, dir.path(), "target", [0.9, 0.1], true);
        let (by_position, log_position, _) = walking_mission(&map, dir.path(), "target", [0.9, 0.1], false);
        eprintln!("questions: {} with the memory, {} by position", with_memory.questions, by_position.questions);
        assert!(with_memory.result.is_ok(), "{log:#?}");
        // One question about the look-alike, one about the target.
        assert_eq!((with_memory.questions, with_memory.false_detections), (2, 1), "{log:#?}");
        // By position alone the look-alike, met again elsewhere, is asked about again.
        assert!(by_position.questions > with_memory.questions, "{log_position:#?}");
    }
}
