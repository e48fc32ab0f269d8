//! The search mission on the fast-forward simulator: it finds people, fails on its budgets
//! with the reason, and the metrics follow their definitions. Deterministic (seeded noise).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use socrates_map::{Budget, GridPlanner};
use socrates_nav::PLAN_RADIUS_M;
use socrates_proto::EventKind;
use socrates_proto::{
    AppearanceAnswer, ApproachMethod, BoundingBox, CameraFrame, MissionEvent, MissionRequest, PersonDetection, Pose2D,
    SearchMethod,
};
use socrates_search::explore;
use socrates_search::mission::{self, Failure, SearchConfig};
use socrates_search::operator::SimOperator;
use socrates_search::platform::{locate, Platform, PlatformError};
use socrates_search::prior::Prior;
use socrates_sim::eval::{self, Episode, EvalMap};
use socrates_sim::{people_planner, FastSim};
use socrates_sim::{OracleNoise, SimOracle};

fn house() -> EvalMap {
    EvalMap::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/house")).unwrap()
}

fn request(m: &EvalMap, person: &str, method: SearchMethod) -> MissionRequest {
    let p = m.map.scenario.person(person).unwrap();
    MissionRequest {
        mission_id: format!("t-{person}"),
        appearance: p.appearance.clone(),
        clue: p.clue.clone(),
        map: "house".into(),
        search: method,
        approach: ApproachMethod::Baseline,
    }
}

/// A prior that puts the kitchen first (what the embedding prior says for the dad).
fn kitchen_prior(m: &EvalMap) -> Prior {
    let p = m.map.labels().iter().map(|l| if *l == "kitchen" { 1.0 } else { 0.1 }).collect();
    Prior { source: socrates_proto::PriorSource::Embedding, p }
}

/// The fast simulator on `m` from `start`, the sim operator confirming only `target`.
fn sim<'w>(
    m: &'w EvalMap,
    planner: &'w GridPlanner<'w>,
    start: Pose2D,
    target: &str,
    noise: OracleNoise,
) -> FastSim<'w> {
    let operator = SimOperator::new(&m.map, Some(target.to_owned()));
    FastSim::new(&m.world, planner, start, SimOracle { noise }, operator)
}

/// The oracle's default detection, with every colour read right.
fn no_confusion() -> OracleNoise {
    OracleNoise { confusion: 0.0, ..Default::default() }
}

fn block_on<F: std::future::Future>(f: F) -> F::Output {
    tokio::runtime::Builder::new_current_thread().build().unwrap().block_on(f)
}

#[test]
fn socrates_finds_the_dad_in_the_kitchen_and_reports_how() {
    let m = house();
    let planner = people_planner(&m.world);
    let start = m.map.scenario.person("dad").unwrap().starts()[1];
    let mut fast = sim(&m, &planner, start, "dad", OracleNoise::default());
    let cfg = SearchConfig::new(SearchMethod::Socrates, m.map.scenario.budget);
    let req = request(&m, "dad", SearchMethod::Socrates);
    let out = block_on(mission::run(&mut fast, m.map.clone(), &req, kitchen_prior(&m), &cfg));
    let found = out.result.expect("the dad is found");
    let dad = m.map.scenario.person("dad").unwrap().pose();
    assert!((found.person.0 - dad.x).hypot(found.person.1 - dad.y) < 1.0, "{found:?}");
    // Verified from about the viewpoint distance, not from across the house.
    assert!((found.robot.x - dad.x).hypot(found.robot.y - dad.y) <= cfg.view_distance_m + 1.0);
    assert!(out.path_length_m > 1.0 && out.path_length_m < 30.0, "{}", out.path_length_m);
    assert_eq!(out.false_detections, 0);
    let kinds: Vec<EventKind> = fast.events.iter().map(|e| e.kind).collect();
    assert_eq!(kinds.first(), Some(&EventKind::Prior));
    assert!(kinds.contains(&EventKind::AreaSelected) && kinds.contains(&EventKind::OperatorQuestion), "{kinds:?}");
    assert_eq!(kinds.last(), Some(&EventKind::Found));
    assert!(fast.events.iter().any(|e| e.kind == EventKind::AreaSelected && e.message.starts_with("kitchen")));
}

#[test]
fn an_operator_who_always_says_no_ends_the_mission_on_false_detections() {
    let m = house();
    let planner = people_planner(&m.world);
    let start = m.map.default_start();
    // Nobody is "nobody": every candidate is refused.
    let mut fast = sim(&m, &planner, start, "nobody", no_confusion());
    let budget = Budget { path_length_m: 500.0, max_false_detections: 1 };
    let cfg = SearchConfig::new(SearchMethod::Socrates, budget);
    // "white shirt" matches the dad and the uncle: two refusals exceed one.
    let mut req = request(&m, "dad", SearchMethod::Socrates);
    req.appearance = "wearing a white shirt".into();
    let out = block_on(mission::run(&mut fast, m.map.clone(), &req, kitchen_prior(&m), &cfg));
    assert_eq!(out.result.unwrap_err(), Failure::FalseDetections(1));
    assert_eq!(out.false_detections, 2);
}

#[test]
fn a_short_path_budget_ends_the_mission_with_that_reason() {
    let m = house();
    let planner = people_planner(&m.world);
    let start = m.map.scenario.person("grandma").unwrap().starts()[0];
    let mut fast = sim(&m, &planner, start, "grandma", OracleNoise::default());
    let cfg = SearchConfig::new(SearchMethod::Cow, Budget { path_length_m: 3.0, max_false_detections: 3 });
    let req = request(&m, "grandma", SearchMethod::Cow);
    let out = block_on(mission::run(&mut fast, m.map.clone(), &req, Prior::uniform(3), &cfg));
    assert_eq!(out.result.unwrap_err(), Failure::PathBudget(3.0));
    // It stops at the first check after the budget is spent, not long after.
    assert!(
        out.path_length_m > 3.0 && out.path_length_m < 3.0 + 2.0 * cfg.glance_every_m + 1.0,
        "{}",
        out.path_length_m
    );
}

#[test]
fn a_person_is_located_from_the_box_with_and_without_depth() {
    let m = house();
    let dad = m.map.scenario.person("dad").unwrap().pose();
    let cam = Pose2D::new(4.5, 2.5, -2.8);
    // Truth-only frame: no depth, the box meets the floor.
    let frame = m.world.observe(cam, 1);
    let seen = frame.sim_truth.as_ref().unwrap().iter().find(|p| p.person_id == "dad").unwrap();
    let p = locate(&frame, &seen.bbox).unwrap();
    assert!((p.0 - dad.x).hypot(p.1 - dad.y) < 0.5, "{p:?} vs {dad:?}");
    // A rendered frame: from the depth image.
    let rendered = socrates_robot::Sensors::camera(&m.world, cam, 1).unwrap();
    let seen = rendered.sim_truth.as_ref().unwrap().iter().find(|p| p.person_id == "dad").unwrap();
    let q = locate(&rendered, &seen.bbox).unwrap();
    assert!((q.0 - dad.x).hypot(q.1 - dad.y) < 0.5, "{q:?} vs {dad:?}");
}

fn episode(success: bool, path: f64, shortest: f64, fd: u32) -> Episode {
    Episode {
        map: "m".into(),
        person: "p".into(),
        start: 0,
        method: "socrates".into(),
        seed: 0,
        success,
        failure: None,
        path_m: path,
        shortest_m: shortest,
        false_detections: fd,
        questions: fd + 1,
        prior_source: "Embedding".into(),
        trajectory: Vec::new(),
        log: Vec::new(),
    }
}

#[test]
fn metrics_follow_their_definitions() {
    let e = [episode(true, 20.0, 10.0, 0), episode(true, 5.0, 10.0, 1), episode(false, 60.0, 10.0, 4)];
    let r = eval::aggregate(&e.iter().collect::<Vec<_>>());
    assert!((r.sr - 2.0 / 3.0).abs() < 1e-9);
    // SPL: 0.5 and (path shorter than shortest counts as 1) 1.0 and 0.
    assert!((r.spl - 0.5).abs() < 1e-9, "{}", r.spl);
    // SPF: 0.5 / 1 and 1.0 / 2.
    assert!((r.spf - (0.5 + 0.5) / 3.0).abs() < 1e-9, "{}", r.spf);
    assert!((r.fd - 5.0 / 3.0).abs() < 1e-9);
    assert_eq!(r.episodes, 3);
}

fn run(method: &str, person: &str, seed: u64, path: f64) -> Episode {
    Episode { method: method.into(), person: person.into(), seed, ..episode(true, path, 10.0, 0) }
}

#[test]
fn the_ordering_is_tested_on_paired_episodes_and_noise_is_not_called_an_ordering() {
    assert_eq!(eval::standard_error(&[1.0]), None);
    // Sample sd of (1, 2, 3) is 1: s.e. 1/√3.
    assert!((eval::standard_error(&[1.0, 2.0, 3.0]).unwrap() - 1.0 / 3f64.sqrt()).abs() < 1e-12);
    assert_eq!(eval::Verdict::of(0.1, Some(0.05)), eval::Verdict::Holds);
    assert_eq!(eval::Verdict::of(0.1, Some(0.06)), eval::Verdict::WithinNoise);
    assert_eq!(eval::Verdict::of(-0.2, Some(0.1)), eval::Verdict::Reversed);
    assert_eq!(eval::Verdict::of(0.5, None), eval::Verdict::WithinNoise);

    // socrates is better on every pair (SPL 1.0 or 0.5 against 0.5 or 0.25); the extra
    // knowledge-prior episode has no partner and must not count.
    let episodes = vec![
        run("socrates", "a", 0, 10.0),
        run("knowledge-prior", "a", 0, 20.0),
        run("socrates", "b", 0, 20.0),
        run("knowledge-prior", "b", 0, 40.0),
        run("socrates", "a", 1, 10.0),
        run("knowledge-prior", "a", 1, 20.0),
        run("knowledge-prior", "c", 1, 10.0),
    ];
    let c = eval::compare(&episodes, "socrates", "knowledge-prior");
    assert_eq!(c.pairs, 3);
    assert!((c.spl_difference - (0.5 + 0.25 + 0.5) / 3.0).abs() < 1e-12, "{c:?}");
    assert_eq!(c.verdict, eval::Verdict::Holds);
    // The other way round it is reversed; against itself, within noise.
    assert_eq!(eval::compare(&episodes, "knowledge-prior", "socrates").verdict, eval::Verdict::Reversed);
    let same = eval::compare(&episodes, "socrates", "socrates");
    assert_eq!((same.spl_difference, same.verdict), (0.0, eval::Verdict::WithinNoise));

    let methods = [SearchMethod::KnowledgePrior, SearchMethod::Socrates];
    let r = eval::summarise(&["m".into()], &methods, &episodes, OracleNoise::default());
    assert_eq!(r.seeds, vec![0, 1]);
    // Per seed: socrates 0.75 (seed 0: 1.0 and 0.5) and 1.0 (seed 1).
    let soc = &r.spread["socrates"];
    assert_eq!(soc.spl, vec![0.75, 1.0]);
    assert!((soc.spl_se.unwrap() - 0.125).abs() < 1e-12, "{soc:?}");
    assert_eq!(r.ordering.len(), 1);
    assert_eq!((r.ordering[0].better.as_str(), r.ordering[0].worse.as_str()), ("socrates", "knowledge-prior"));
    let table = eval::table(&r);
    assert!(table.contains("Noise seeds 0, 1") && table.contains("| socrates > knowledge-prior | +0.417"), "{table}");
    assert!(table.contains("| holds |"), "{table}");
}

#[test]
fn the_benchmark_runs_every_person_from_every_start_and_socrates_beats_cow() {
    let mut m = house();
    for p in m.map.scenario.people.clone() {
        // Each person's own area first: what a good prior says.
        let area = m.map.area_at(p.pose().x, p.pose().y).unwrap().label.clone();
        let prior = m.map.labels().iter().map(|l| if *l == area { 1.0 } else { 0.2 }).collect();
        m.priors.insert(p.id.clone(), Prior { source: socrates_proto::PriorSource::Embedding, p: prior });
    }
    let planner = eval::planner(&m);
    let methods = [SearchMethod::Cow, SearchMethod::Socrates];
    let specs = m.specs(0, &methods, &[0]);
    assert_eq!(specs.len(), 4 * 2 * 2);
    assert_eq!(m.specs(0, &methods, &[3, 4]).len(), 2 * specs.len());
    assert!(m.specs(0, &methods, &[3, 4]).iter().all(|s| s.seed == 3 || s.seed == 4));
    let episodes: Vec<Episode> =
        specs.iter().map(|s| eval::run_episode(&m, s, OracleNoise::default(), &planner)).collect();
    let r = eval::summarise(&["house".into()], &methods, &episodes, OracleNoise::default());
    let (cow, soc) = (&r.overall["cow"], &r.overall["socrates"]);
    assert!(soc.spl > cow.spl, "socrates {soc:?} cow {cow:?}");
    assert!(soc.sr >= 0.75, "{soc:?}");
    assert!(episodes.iter().all(|e| e.shortest_m.is_finite() && e.shortest_m > 0.0));
    let table = eval::table(&r);
    assert!(table.contains("| socrates |") && table.contains("0.709"), "{table}");
    let csv = eval::csv(&episodes);
    assert_eq!(csv.lines().count(), 1 + episodes.len());
}

/// A [`Tweak`] of the fast simulator: the person near `misread` comes back a near miss (the shirt
/// misread, the hair right: what one confused colour does) until the search announces the
/// event `until` (a second look at them, or any `posterior`). `done` = they were checked at
/// least once.
struct MisreadOnce {
    misread: (f64, f64),
    done: bool,
    until: EventKind,
}

/// Changes to what the fast simulator's perception reports, for [`Tweaked`].
trait Tweak {
    fn detections(&mut self, _frame: &CameraFrame, _people: &mut Vec<PersonDetection>) {}
    fn answer(
        &mut self,
        _frame: &CameraFrame,
        _person: Option<BoundingBox>,
        _answer: &mut AppearanceAnswer,
        _events: &[MissionEvent],
    ) {
    }
}

/// The fast simulator with its perception changed by `tweak`.
struct Tweaked<'w, T> {
    inner: FastSim<'w>,
    tweak: T,
}

impl<T: Tweak> Platform for Tweaked<'_, T> {
    async fn state(&mut self) -> Result<socrates_proto::RobotState, PlatformError> {
        self.inner.state().await
    }
    async fn go_to(&mut self, goal: (f64, f64)) -> Result<Pose2D, PlatformError> {
        self.inner.go_to(goal).await
    }
    async fn turn_to(&mut self, heading: f64) -> Result<Pose2D, PlatformError> {
        self.inner.turn_to(heading).await
    }
    async fn capture(&mut self) -> Result<CameraFrame, PlatformError> {
        self.inner.capture().await
    }
    async fn detect(&mut self, frame: &CameraFrame) -> Result<Vec<PersonDetection>, PlatformError> {
        let mut people = self.inner.detect(frame).await?;
        self.tweak.detections(frame, &mut people);
        Ok(people)
    }
    async fn appearance(
        &mut self,
        frame: &CameraFrame,
        person: Option<BoundingBox>,
        text: &str,
    ) -> Result<AppearanceAnswer, PlatformError> {
        let mut a = self.inner.appearance(frame, person, text).await?;
        self.tweak.answer(frame, person, &mut a, &self.inner.events);
        Ok(a)
    }
    async fn ask(
        &mut self,
        q: socrates_proto::OperatorQuestion,
        timeout: std::time::Duration,
    ) -> Result<Option<socrates_proto::OperatorAnswer>, PlatformError> {
        self.inner.ask(q, timeout).await
    }
    async fn status(&mut self, status: &socrates_proto::MissionStatus) {
        self.inner.status(status).await;
    }
    async fn event(&mut self, event: MissionEvent) {
        self.inner.event(event).await;
    }
}

impl Tweak for MisreadOnce {
    fn answer(
        &mut self,
        frame: &CameraFrame,
        person: Option<BoundingBox>,
        a: &mut AppearanceAnswer,
        events: &[MissionEvent],
    ) {
        let here = person.and_then(|b| locate(frame, &b));
        // A second look clears the misread only when it is at this person.
        let at_them = |m: &str| {
            let (x, y) = parse_position(m);
            (x - self.misread.0).hypot(y - self.misread.1) < 1.0
        };
        let cleared =
            events.iter().any(|e| e.kind == self.until && (e.kind != EventKind::SecondLook || at_them(&e.message)));
        if !cleared && here.is_some_and(|p| (p.0 - self.misread.0).hypot(p.1 - self.misread.1) < 1.0) {
            self.done = true;
            a.matches = false;
            a.score = 0.1;
            if let Some(e) = a.evidence.iter_mut().find(|e| e.attribute == "upper_colour") {
                e.measured = "gray".into();
                e.score = 0.1;
            }
        }
    }
}

/// The search for the dad from his second start on a kitchen-first prior, with the dad misread
/// (a near miss) until the event `until`; asserts that he was checked at all.
fn dad_misread_in_the_kitchen(
    m: &EvalMap,
    until: EventKind,
    cfg: &SearchConfig,
) -> (mission::MissionOutcome, Vec<socrates_proto::MissionEvent>) {
    let planner = people_planner(&m.world);
    let dad = m.map.scenario.person("dad").unwrap().pose();
    let start = m.map.scenario.person("dad").unwrap().starts()[1];
    let inner = sim(m, &planner, start, "dad", no_confusion());
    let mut platform = Tweaked { inner, tweak: MisreadOnce { misread: (dad.x, dad.y), done: false, until } };
    let req = request(m, "dad", SearchMethod::Socrates);
    let out = block_on(mission::run(&mut platform, m.map.clone(), &req, kitchen_prior(m), cfg));
    assert!(platform.tweak.done, "the dad was never checked");
    (out, platform.inner.events)
}

#[test]
fn a_target_misread_once_gets_a_second_look_before_the_robot_leaves_the_area() {
    let m = house();
    let run = |second_looks: bool| {
        let mut cfg = SearchConfig::new(SearchMethod::Socrates, m.map.scenario.budget);
        cfg.second_looks = second_looks;
        // Only the second look differs between the two runs.
        cfg.area_recall = 0.0;
        let (out, events) = dad_misread_in_the_kitchen(&m, EventKind::SecondLook, &cfg);
        (out, kinds(&events))
    };
    // With second looks: found in the kitchen, after a second look, without visiting another area.
    let (out, kinds) = run(true);
    assert!(out.result.is_ok(), "{kinds:?}");
    let second =
        kinds.iter().position(|k| *k == EventKind::SecondLook).unwrap_or_else(|| panic!("no second look: {kinds:?}"));
    assert!(second < kinds.iter().position(|k| *k == EventKind::Found).unwrap(), "{kinds:?}");
    assert_eq!(kinds.iter().filter(|k| **k == EventKind::AreaSelected).count(), 1, "{kinds:?}");
    // Without: the robot leaves the kitchen with the dad unconfirmed (here the misread never
    // clears, so it searches the whole house, twice, and fails).
    let (without, kinds_without) = run(false);
    assert!(kinds_without.iter().filter(|k| **k == EventKind::AreaSelected).count() > 1, "{kinds_without:?}");
    assert!(without.result.is_err() || without.path_length_m > out.path_length_m);
    eprintln!(
        "misread once: found after {:.1} m with a second look, {:.1} m without ({:?})",
        out.path_length_m,
        without.path_length_m,
        without.result.as_ref().map(|_| ())
    );
}

/// A near miss in an area that holds less of the prior than the areas still to search waits:
/// the robot searches those first and looks again at the end of the pass.
#[test]
fn a_second_look_waits_while_the_areas_still_to_search_are_likelier() {
    let m = house();
    let planner = people_planner(&m.world);
    let dad = m.map.scenario.person("dad").unwrap().pose();
    // In the kitchen, where the search starts: kitchen 0.6 against 0.5 + 0.5 elsewhere.
    let inner = sim(&m, &planner, Pose2D::new(4.0, 3.0, 3.0), "dad", no_confusion());
    let tweak = MisreadOnce { misread: (dad.x, dad.y), done: false, until: EventKind::SecondLook };
    let mut platform = Tweaked { inner, tweak };
    let p = m.map.labels().iter().map(|l| if *l == "kitchen" { 0.6 } else { 0.5 }).collect();
    let prior = Prior { source: socrates_proto::PriorSource::Embedding, p };
    let cfg = SearchConfig::new(SearchMethod::Socrates, Budget { path_length_m: 200.0, max_false_detections: 3 });
    let req = request(&m, "dad", SearchMethod::Socrates);
    let out = block_on(mission::run(&mut platform, m.map.clone(), &req, prior, &cfg));
    let kinds: Vec<EventKind> = platform.inner.events.iter().map(|e| e.kind).collect();
    assert!(platform.tweak.done && out.result.is_ok(), "{kinds:?}");
    let at = |k: EventKind| kinds.iter().position(|x| *x == k).unwrap_or_else(|| panic!("no {k}: {kinds:?}"));
    // Deferred in the kitchen; every area searched before the dad's second look confirms them.
    assert!(at(EventKind::SecondLooksDeferred) < at(EventKind::SecondLook), "{kinds:?}");
    let selected_before_found = kinds[..at(EventKind::Found)].iter().filter(|k| **k == EventKind::AreaSelected).count();
    assert_eq!(selected_before_found, 3, "{kinds:?}");
    assert_eq!(out.areas_visited.len(), 3, "{:?}", out.areas_visited);
    let found = out.result.unwrap().person;
    assert!((found.0 - dad.x).hypot(found.1 - dad.y) < 1.0, "{found:?}");
}

/// The office's boss sits at the meeting table; from the far side of the room the line towards
/// the robot crosses the table, so no viewpoint lies near it. A second look then takes the
/// reachable point that sees them with the shortest path (the first look's failure mode: the
/// robot stayed put 6 m away, missed them and left the room).
#[test]
fn a_viewpoint_off_the_line_of_approach_is_found_when_the_line_is_blocked() {
    let office = EvalMap::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/office")).unwrap();
    let map = &office.map;
    let planner = GridPlanner::new(&map.grid, PLAN_RADIUS_M);
    let person = (21.2, 15.0);
    let robot = (26.9, 13.1);
    let dist = planner.distances_from(robot).unwrap();
    assert_eq!(socrates_search::explore::viewpoint(map, &planner, &dist, robot, person, 4.0, false), None);
    let vp = socrates_search::explore::viewpoint(map, &planner, &dist, robot, person, 4.0, true)
        .expect("a reachable viewpoint that sees the person");
    let d = (vp.0 - person.0).hypot(vp.1 - person.1);
    assert!((1.5..=4.0).contains(&d), "{vp:?} is {d:.2} m from the person");
    assert!(planner.fits(vp.0, vp.1) && map.grid.line_of_sight(vp, person), "{vp:?}");
    let w = map.grid.width();
    let (cx, cy) = map.grid.cell_of(vp.0, vp.1).unwrap();
    assert!(dist[cy * w + cx].is_finite(), "reachable from the robot");
}

/// The area cost weighs the prior relative to the likeliest area *still to search*: once the
/// first guess (the break room the robot starts in, 0.70) is searched in vain, the second guess
/// (the maintenance workshop at the far end, 0.20) costs only its distance, and goes before
/// the nearer rooms the clue rules out (0.0125 each). Weighed against the first guess's 0.70
/// instead, the workshop kept 21 of the 30 m penalty and the nearer warehouse went first.
#[test]
fn the_second_guess_goes_next_once_the_first_is_searched_in_vain() {
    let venues = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/venues");
    let venue = socrates_map::venue::Venue::load(&venues.join("factory.yaml")).unwrap();
    let generated = socrates_map::generate::generate(
        &venue,
        &socrates_map::generate::GenerateOptions { seed: 0, ..Default::default() },
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    generated.write(dir.path()).unwrap();
    let m = EvalMap::load(dir.path()).unwrap();
    let target = m.map.scenario.person("t1").unwrap();
    let truth = m.map.area_at(target.pose().x, target.pose().y).map(|a| a.label.clone());
    assert_eq!(truth.as_deref(), Some("maintenance workshop"), "the generator changed: pick another target");
    let start = target.starts()[0];
    assert_eq!(m.map.area_at(start.x, start.y).map(|a| a.label.as_str()), Some("break room"));
    let p = m
        .map
        .labels()
        .iter()
        .map(|l| match *l {
            "break room" => 0.70,
            "maintenance workshop" => 0.20,
            _ => 0.0125,
        })
        .collect();
    let prior = Prior { source: socrates_proto::PriorSource::Embedding, p };
    let planner = people_planner(&m.world);
    let mut platform = sim(&m, &planner, start, "t1", no_confusion());
    let cfg = SearchConfig::new(SearchMethod::Socrates, Budget { path_length_m: 300.0, max_false_detections: 3 });
    let mut req = request(&m, "t1", SearchMethod::Socrates);
    req.map = m.map.name.clone();
    let out = block_on(mission::run(&mut platform, m.map.clone(), &req, prior, &cfg));
    let selected: Vec<&str> = platform
        .events
        .iter()
        .filter(|e| e.kind == EventKind::AreaSelected)
        .map(|e| e.message.split(" (cost").next().unwrap_or_default())
        .collect();
    assert_eq!(selected.first(), Some(&"break room"), "{selected:?}");
    assert_eq!(selected.get(1), Some(&"maintenance workshop"), "{selected:?}");
    assert!(out.result.is_ok(), "{:?} after {selected:?}", out.result);
}

/// Kinds of the events, in order.
fn kinds(events: &[socrates_proto::MissionEvent]) -> Vec<EventKind> {
    events.iter().map(|e| e.kind).collect()
}

/// The likeliest area searched in vain (the dad misread at every look in it, second looks
/// included) is searched once more, forgetting what it saw, before the areas the prior
/// rules out: its prior falls to 1 − recall of what it was, still above theirs. With
/// `area_recall` 0 the robot moves on to the other areas instead.
#[test]
fn the_likeliest_area_searched_in_vain_is_searched_again_before_the_unlikely_ones() {
    let m = house();
    let run = |recall: f64| {
        let mut cfg =
            SearchConfig::new(SearchMethod::Socrates, Budget { path_length_m: 200.0, max_false_detections: 3 });
        cfg.area_recall = recall;
        dad_misread_in_the_kitchen(&m, EventKind::Posterior, &cfg)
    };
    let (out, events) = run(0.8);
    let k = kinds(&events);
    assert!(out.result.is_ok(), "{k:?}");
    let posterior =
        events.iter().find(|e| e.kind == EventKind::Posterior).unwrap_or_else(|| panic!("no posterior: {k:?}"));
    assert!(posterior.message.starts_with("kitchen") && posterior.message.ends_with("0.20"), "{}", posterior.message);
    // Only the kitchen, twice, before the dad is found.
    let found = k.iter().position(|x| *x == EventKind::Found).unwrap();
    let selected: Vec<&str> = events[..found]
        .iter()
        .filter(|e| e.kind == EventKind::AreaSelected)
        .map(|e| e.message.split(" (").next().unwrap())
        .collect();
    assert_eq!(selected, ["kitchen", "kitchen"], "{k:?}");
    // Without the posterior the robot leaves for the unlikely areas and never clears the misread
    // in this pass.
    let (without, events) = run(0.0);
    let k = kinds(&events);
    assert!(!k.contains(&EventKind::Posterior), "{k:?}");
    assert!(events.iter().filter(|e| e.kind == EventKind::AreaSelected).count() >= 3, "{k:?}");
    assert!(without.result.is_err() || without.path_length_m > out.path_length_m, "{k:?}");
}

/// With a uniform prior a searched area is never likelier than one not yet searched, so
/// nothing is searched again before every area has had its turn (and, all discounted alike,
/// not at once then either: the second pass comes back to them).
#[test]
fn with_a_uniform_prior_no_area_is_searched_again_before_every_area_was_searched() {
    let m = house();
    let planner = people_planner(&m.world);
    let start = m.map.default_start();
    let mut fast = sim(&m, &planner, start, "nobody", no_confusion());
    let cfg = SearchConfig::new(SearchMethod::CowIndirect, Budget { path_length_m: 400.0, max_false_detections: 10 });
    // Nobody fits a hat: the search runs to its end.
    let mut req = request(&m, "dad", SearchMethod::CowIndirect);
    req.appearance = "wearing a hat".into();
    let out = block_on(mission::run(&mut fast, m.map.clone(), &req, Prior::uniform(3), &cfg));
    let k = kinds(&fast.events);
    assert_eq!(out.result.unwrap_err(), Failure::Exhausted, "{k:?}");
    assert!(!k.contains(&EventKind::SearchAgain), "{k:?}");
    // Each area once per pass, and every area searched in vain discounted twice by 1 − 0.8
    // (from a third each: 0.2 / 3 then 0.04 / 3).
    let selected: Vec<&str> = fast
        .events
        .iter()
        .filter(|e| e.kind == EventKind::AreaSelected)
        .map(|e| e.message.split(" (").next().unwrap())
        .collect();
    assert_eq!(selected.len(), 6, "{selected:?}");
    let (first, second) = selected.split_at(3);
    let distinct = |v: &[&str]| {
        let mut v = v.to_vec();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    assert_eq!((distinct(first), distinct(second)), (3, 3), "{selected:?}");
    assert!(out.prior.p.iter().all(|p| (p - 0.04 / 3.0).abs() < 1e-9), "{:?}", out.prior.p);
}

/// A person seen beyond the viewpoint distance whose every asked-for attribute reads wrong on
/// that frame is ruled out without the trip; the target (read right by an exact oracle) never
/// is, and the paths are no longer in all than without the screen. The office: its people
/// differ from each other in both shirt and hair, and its desk area is seen across from afar.
#[test]
fn strangers_ruled_out_from_afar_cost_no_trip_and_the_target_is_never_ruled_out() {
    let m = EvalMap::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/office")).unwrap();
    let planner = people_planner(&m.world);
    let run = |screen: bool, person: &socrates_map::ScenarioPerson, start: Pose2D| {
        let mut fast = sim(&m, &planner, start, &person.id, no_confusion());
        let mut cfg = SearchConfig::new(SearchMethod::Socrates, m.map.scenario.budget);
        cfg.screen_from_afar = screen;
        let req = MissionRequest {
            mission_id: format!("t-{}", person.id),
            appearance: person.appearance.clone(),
            clue: person.clue.clone(),
            map: "office".into(),
            search: SearchMethod::Socrates,
            approach: ApproachMethod::Baseline,
        };
        // The truth as the prior: one area first.
        let target = person.pose();
        let area = m.map.area_at(target.x, target.y).map(|a| a.label.clone());
        let p = m.map.labels().iter().map(|l| if Some(*l) == area.as_deref() { 1.0 } else { 0.0 }).collect();
        let prior = Prior { source: socrates_proto::PriorSource::Embedding, p };
        let out = block_on(mission::run(&mut fast, m.map.clone(), &req, prior, &cfg));
        (out, fast.events)
    };
    let (mut ruled_out, mut path_with, mut path_without) = (0, 0.0, 0.0);
    for person in &m.map.scenario.people {
        let target = person.pose();
        for start in person.starts() {
            let (with, events) = run(true, person, start);
            let (without, events_without) = run(false, person, start);
            assert!(!events_without.iter().any(|e| e.kind == EventKind::RuledOut));
            for e in events.iter().filter(|e| e.kind == EventKind::RuledOut) {
                ruled_out += 1;
                let (x, y) = parse_position(&e.message);
                assert!((x - target.x).hypot(y - target.y) > 1.0, "the target was ruled out: {}", e.message);
            }
            assert_eq!(with.result.is_ok(), without.result.is_ok(), "{}: {:?}", person.id, kinds(&events));
            path_with += with.path_length_m;
            path_without += without.path_length_m;
        }
    }
    eprintln!("{ruled_out} ruled out from afar; paths {path_with:.1} m with the screen, {path_without:.1} m without");
    assert!(ruled_out > 0, "nobody was ruled out from afar");
    assert!(path_with <= path_without, "{path_with} vs {path_without}");
}

/// "(x, y)" in an event message.
fn parse_position(message: &str) -> (f64, f64) {
    let inside = message.split_once('(').and_then(|(_, r)| r.split_once(')')).map(|(i, _)| i).unwrap();
    let (x, y) = inside.split_once(',').unwrap();
    (x.trim().parse().unwrap(), y.trim().parse().unwrap())
}

/// Office e1 sits half a metre south of a desk row: seen past the desk's corner from the east
/// their centre is in view but one shoulder is behind the desk; from lower down all of them
/// is. The viewpoint for a check from the east is one that sees all of them.
#[test]
fn a_person_seated_by_a_desk_is_half_hidden_along_its_edge_and_the_viewpoint_sees_all_of_them() {
    let m = EvalMap::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/office")).unwrap();
    let e1 = m.map.scenario.person("e1").unwrap().pose();
    let e1 = (e1.x, e1.y);
    // The desk: x 2-7 m, y 3.0-3.75 m; e1 half a metre south of it. The line from (8.0, 3.15),
    // between two desks, passes just under its corner (7, 3.0).
    let along_the_edge = (8.0, 3.15);
    assert!(m.map.grid.line_of_sight(along_the_edge, e1));
    assert!(!explore::sees_whole_person(&m.map, along_the_edge, e1));
    assert!(explore::sees_whole_person(&m.map, (8.9, 2.6), e1));
    let planner = GridPlanner::new(&m.map.grid, PLAN_RADIUS_M);
    let robot = (13.0, 2.0);
    let dist = planner.distances_from(robot).unwrap();
    let vp = explore::viewpoint(&m.map, &planner, &dist, robot, e1, 5.0, false).expect("a viewpoint");
    assert!(explore::sees_whole_person(&m.map, vp, e1), "{vp:?}");
    assert!((vp.0 - e1.0).hypot(vp.1 - e1.1) < 6.6, "{vp:?}");
}

/// A [`Tweak`] of the fast simulator: the person at `person` is detected in one frame only (the
/// first that finds them): from the viewpoint the robot moves to, they are not in view.
struct SeenOnce {
    person: (f64, f64),
    /// The capture time of the frame that found them.
    first: Option<u64>,
}

impl Tweak for SeenOnce {
    fn detections(&mut self, frame: &CameraFrame, people: &mut Vec<PersonDetection>) {
        let person = self.person;
        let is_them =
            |d: &PersonDetection| locate(frame, &d.bbox).is_some_and(|p| (p.0 - person.0).hypot(p.1 - person.1) < 1.0);
        if people.iter().any(is_them) {
            let first = *self.first.get_or_insert(frame.stamp_ns);
            if first != frame.stamp_ns {
                people.retain(|d| !is_them(d));
            }
        }
    }
}

#[test]
fn a_person_lost_from_the_viewpoint_is_judged_on_the_frame_that_found_them() {
    let m = house();
    let planner = people_planner(&m.world);
    let dad = m.map.scenario.person("dad").unwrap();
    let run = |judge: bool, method: SearchMethod| {
        let inner = sim(&m, &planner, dad.starts()[1], "dad", OracleNoise::exact());
        let mut platform = Tweaked { inner, tweak: SeenOnce { person: (dad.pose().x, dad.pose().y), first: None } };
        let mut cfg = SearchConfig::new(method, m.map.scenario.budget);
        cfg.lost_judged_on_first_look = judge;
        let req = request(&m, "dad", method);
        let out = block_on(mission::run(&mut platform, m.map.clone(), &req, kitchen_prior(&m), &cfg));
        // Direct search never asks the detector.
        assert!(platform.tweak.first.is_some() || method == SearchMethod::KnowledgePrior, "the dad was never seen");
        (out, kinds(&platform.inner.events))
    };
    // Lost from the viewpoint, the dad is asked about on the frame that found him: found,
    // with no false detection (strangers who read wrong there are not asked about).
    let (out, k) = run(true, SearchMethod::Socrates);
    assert!(out.result.is_ok(), "{k:?}");
    assert_eq!(out.false_detections, 0, "{k:?}");
    let lost = k.iter().position(|e| *e == EventKind::Lost).unwrap_or_else(|| panic!("never lost: {k:?}"));
    let first = k.iter().position(|e| *e == EventKind::FirstLook).unwrap_or_else(|| panic!("no first look: {k:?}"));
    let question = k.iter().rposition(|e| *e == EventKind::OperatorQuestion).unwrap();
    assert!(lost < first && first < question, "{k:?}");
    assert_eq!(k.iter().filter(|e| **e == EventKind::FirstLook).count(), 1, "{k:?}");
    // Without it the only view of him is dropped, and the search never sees him again.
    let (without, k_without) = run(false, SearchMethod::Socrates);
    assert!(without.result.is_err(), "{k_without:?}");
    assert!(!k_without.contains(&EventKind::FirstLook));
    // Direct search has no viewpoint to lose him from: it asks about the frame it has.
    let (direct, k_direct) = run(true, SearchMethod::KnowledgePrior);
    assert!(direct.result.is_ok(), "{k_direct:?}");
    assert!(!k_direct.iter().any(|e| *e == EventKind::FirstLook || *e == EventKind::Lost), "{k_direct:?}");
}

#[test]
fn a_person_confirmed_from_afar_is_closed_in_on_and_every_search_ends_within_five_metres() {
    let m = house();
    let planner = people_planner(&m.world);
    let mut closed_in = 0;
    let mut failures = Vec::new();
    for method in [SearchMethod::Cow, SearchMethod::KnowledgePrior, SearchMethod::Socrates] {
        for person in &m.map.scenario.people {
            for start in person.starts() {
                // Every person in view is detected out to the camera's range: direct search
                // asks about them from there.
                let mut fast = sim(&m, &planner, start, &person.id, OracleNoise::exact());
                let cfg = SearchConfig::new(method, m.map.scenario.budget);
                let req = request(&m, &person.id, method);
                let out = block_on(mission::run(&mut fast, m.map.clone(), &req, kitchen_prior(&m), &cfg));
                let k = kinds(&fast.events);
                let found = match out.result {
                    Ok(f) => f,
                    Err(e) => {
                        failures.push(format!("{} from {:?} ({method:?}): {e}", person.id, (start.x, start.y)));
                        continue;
                    }
                };
                let d = (found.person.0 - found.robot.x).hypot(found.person.1 - found.robot.y);
                assert!(d <= cfg.view_distance_m, "{}: ended {d:.2} m from them ({k:?})", person.id);
                if let Some(i) = k.iter().position(|e| *e == EventKind::ClosingIn) {
                    closed_in += 1;
                    assert_eq!(k[i + 1], EventKind::Found, "{k:?}");
                }
            }
        }
    }
    assert!(closed_in > 0, "nobody was confirmed from beyond 5 m");
    // With the exact oracle every search succeeds: a failure is not skipped over.
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Two rooms joined by a corridor of `corridor_w` metres with a bystander standing in its middle:
/// the robot starts in the left room, the target stands in the right one.
fn pinch_map(dir: &Path, corridor_w: f64) -> EvalMap {
    let half = corridor_w / 2.0;
    let room = |x: f64, y: f64, x0: f64, x1: f64, y0: f64, y1: f64| (x0..x1).contains(&x) && (y0..y1).contains(&y);
    socrates_map::OccupancyGrid::from_predicate(320, 120, 0.05, (0.0, 0.0), |x, y| {
        room(x, y, 0.2, 6.0, 0.2, 5.8)
            || room(x, y, 10.0, 15.8, 0.2, 5.8)
            || room(x, y, 6.0, 10.0, 3.0 - half, 3.0 + half)
    })
    .unwrap()
    .save(dir)
    .unwrap();
    std::fs::write(
        dir.join("areas.yaml"),
        "areas:\n  - label: office\n    polygon: [[0.2, 0.2], [6.0, 0.2], [6.0, 5.8], [0.2, 5.8]]\n  - label: storage\n    polygon: [[10.0, 0.2], [15.8, 0.2], [15.8, 5.8], [10.0, 5.8]]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("scenarios.yaml"),
        "budget: {path_length_m: 60, max_false_detections: 3}\npeople:\n  - id: t1\n    appearance: \"wearing a red shirt with black hair\"\n    clue: \"a clerk counting boxes\"\n    pose: [14.0, 3.0, 3.1]\n    attributes: {upper_colour: red, upper_garment: shirt, pattern: plain, hair_colour: black, hat: null}\n    starts:\n      - [2.0, 3.0, 0.0]\ndistractors:\n  - id: bystander\n    pose: [8.0, 3.0, 1.57]\n    attributes: {upper_colour: blue, upper_garment: coat, pattern: plain, hair_colour: brown, hat: null}\n",
    )
    .unwrap();
    EvalMap::load(dir).unwrap()
}

#[test]
fn a_person_in_a_corridor_pinch_is_passed_or_asked_to_make_way_and_the_target_is_still_found() {
    for (corridor_w, asks) in [(2.2, false), (1.6, true), (0.9, true)] {
        let dir = tempfile::tempdir().unwrap();
        let m = pinch_map(dir.path(), corridor_w);
        // Burned into the grid as a wall (the old rule), the bystander cuts the map in two
        // wherever the robot cannot pass them at full clearance.
        let walls = m.map.grid.with_obstacles((0..24).flat_map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 24.0;
            [0.05, 0.125, 0.25].map(|r| (8.0 + r * a.cos(), 3.0 + r * a.sin()))
        }));
        let old = GridPlanner::new(&walls, PLAN_RADIUS_M);
        assert_eq!(old.plan((2.0, 3.0), (13.0, 3.0)).is_err(), asks, "{corridor_w} m: the old rule");
        let planner = people_planner(&m.world);
        let path = planner.plan((2.0, 3.0), (13.0, 3.0)).unwrap();
        assert_eq!(planner.make_way_point(&path).is_some(), asks, "{corridor_w} m corridor");
        // The metric's shortest path is finite.
        let target = m.map.scenario.person("t1").unwrap();
        let shortest = eval::shortest_to_success(&m.map, &planner, target.starts()[0], (14.0, 3.0), 5.0);
        assert!(shortest.is_finite() && shortest > 5.0, "{shortest}");

        let mut fast = sim(&m, &planner, target.starts()[0], "t1", no_confusion());
        let cfg = SearchConfig::new(SearchMethod::Socrates, m.map.scenario.budget);
        let mut req = request(&m, "t1", SearchMethod::Socrates);
        req.map = m.map.name.clone();
        let prior = Prior { source: socrates_proto::PriorSource::Embedding, p: vec![0.1, 0.9] };
        let out = block_on(mission::run(&mut fast, m.map.clone(), &req, prior, &cfg));
        let k = kinds(&fast.events);
        out.result.unwrap_or_else(|e| panic!("{corridor_w} m: {e} ({k:?})"));
        assert_eq!(k.contains(&EventKind::MakeWay), asks, "{corridor_w} m: {k:?}");
        if asks {
            let e = fast.events.iter().find(|e| e.kind == EventKind::MakeWay).unwrap();
            assert!(e.message.contains("make way") && e.mission_id == req.mission_id, "{e:?}");
        }
    }
}

/// `explore::area_cells` looks only under each area's bounding box; it must give exactly the
/// cells (and order) of the definition: every reachable cell whose centre is inside the area.
/// The house's bedroom has two polygons.
#[test]
fn area_cells_are_every_reachable_cell_inside_the_area_in_map_order() {
    for name in ["house", "office"] {
        let m = EvalMap::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps").join(name)).unwrap();
        let map = &m.map;
        let planner = GridPlanner::new(&map.grid, PLAN_RADIUS_M);
        let start = map.scenario.default_start().expect("a default start");
        let dist = planner.distances_from((start.x, start.y)).unwrap();
        let w = map.grid.width();
        for area in &map.areas {
            let brute: Vec<usize> = (0..dist.len())
                .filter(|&i| dist[i].is_finite())
                .filter(|&i| {
                    let (x, y) = map.grid.centre_of(i % w, i / w);
                    area.contains(x, y)
                })
                .collect();
            assert!(!brute.is_empty(), "{name}: {} has reachable cells", area.label);
            assert_eq!(explore::area_cells(map, area, &dist), brute, "{name}: {}", area.label);
        }
    }
}
