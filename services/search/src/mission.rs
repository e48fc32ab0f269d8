//! One search mission (paper section III-E), written against [`Platform`] so the same code
//! drives the robot over Zenoh and the fast-forward benchmark.
//!
//! Global search: for every unvisited area, p_a is its closest reachable point (path length on
//! the grid, not a straight line) and c_l = ||p_r − p_a|| + w_e (1 − p(a | t2) / p_max), p_max
//! the likeliest area still to search (priors discounted by searches in vain); the robot drives
//! to the cheapest. Local search: look around (six headings); every person seen is a
//! candidate: indirect methods move to a viewpoint about 5 m away, centre the person, and check
//! the appearance there; direct methods check the appearance of the whole frame where they
//! stand. A score ≥ t_c goes to the operator: yes ends the search, no counts a false detection
//! and the person is remembered. With nobody (new) in view the robot goes to the next frontier
//! of the area; an exhausted area sends it back to the global search. People who nearly
//! matched get a second look before the robot leaves their area, or at the end of the pass
//! while the areas still to search hold more of the prior. The mission fails when
//! the path exceeds its budget, when false detections exceed theirs, or when every area is
//! exhausted.

use std::sync::Arc;
use std::time::Duration;

use socrates_map::{AnnotatedMap, Budget, GridPlanner};
use socrates_nav::PLAN_RADIUS_M;
use socrates_proto::EventKind;
use socrates_proto::{
    now_ns, AreaPrior, BoundingBox, CameraFrame, MissionEvent, MissionPhase, MissionRequest, MissionStatus,
    OperatorQuestion, Pose2D, SearchMethod, Severity,
};

use crate::explore::{self, Coverage};
use crate::platform::{locate, Platform, PlatformError};
use crate::prior::Prior;

/// Search parameters (the paper's appendix where it gives them).
#[derive(Debug, Clone)]
pub struct SearchConfig {
    pub method: SearchMethod,
    /// Weight of the prior in the area cost, metres.
    pub w_e: f64,
    /// Appearance threshold t_c.
    pub t_c: f32,
    /// Waypoint-visited threshold t_g, metres.
    pub t_g: f64,
    /// Indirect search verifies a person from about this far, metres.
    pub view_distance_m: f64,
    /// No need to move when the person is already between `min_view_distance_m` and
    /// `view_distance_m + view_tolerance_m` away.
    pub view_tolerance_m: f64,
    pub min_view_distance_m: f64,
    /// Cells within this range of a look count as searched, metres.
    pub coverage_range_m: f64,
    /// Camera headings per look-around.
    pub look_headings: usize,
    /// The camera's horizontal field of view, radians.
    pub hfov_rad: f64,
    /// Two sightings closer than this are the same person, metres.
    pub same_person_m: f64,
    /// Remember rejected people by appearance ([`crate::reid`]): a sighting whose colours match
    /// one of them (at least `reid_min_similarity`) where they could have walked (at
    /// `walk_speed_mps`) is not asked about again. Off: by position alone.
    pub remember_by_appearance: bool,
    pub reid_min_similarity: f64,
    pub walk_speed_mps: f64,
    pub budget: Budget,
    /// How long to wait for the operator's answer; no answer skips the candidate.
    pub operator_timeout: Duration,
    /// While travelling, look ahead every this many metres (0: only at waypoints).
    pub glance_every_m: f64,
    /// Searches of the whole map before giving up (a second pass re-checks people the first
    /// one saw only once, from new viewpoints).
    pub passes: usize,
    /// An approach follows the search: a confirmed person ends the search in
    /// [`MissionPhase::Approaching`] instead of `Succeeded`.
    pub hand_off: bool,
    /// Before leaving an area, look again at the people in it who nearly matched.
    pub second_looks: bool,
    /// A second look is from about this far (nearer than the first: a model misreads less
    /// from nearer), metres, from any reachable point that sees the person; when they are not
    /// seen from there, once more from `min_view_distance_m` + 0.5 m.
    pub second_look_distance_m: f64,
    /// Indirect search: a person seen farther than the viewpoint distance is first checked on
    /// the frame that found them, and none of the description read there rules them out
    /// without the trip (seen again from elsewhere, they are checked again).
    pub screen_from_afar: bool,
    /// The chance that searching an area finds the person when they are in it (misses and
    /// misreads take the rest). An area searched in vain has its prior multiplied by
    /// 1 − this (Bayes' rule, up to normalisation) and, while that is still above every other
    /// area's prior, is searched once more at once, forgetting what it saw there. 0 turns it
    /// off.
    pub area_recall: f64,
    /// Indirect search: a person not in view from their viewpoint is judged on the frame
    /// that found them; when it reads the whole description, the operator is asked about
    /// that view (otherwise a match the robot cannot see again is dropped).
    pub lost_judged_on_first_look: bool,
}

impl SearchConfig {
    pub fn new(method: SearchMethod, budget: Budget) -> Self {
        Self {
            method,
            w_e: 30.0,
            t_c: 0.5,
            t_g: 2.0,
            view_distance_m: 5.0,
            view_tolerance_m: 0.5,
            min_view_distance_m: 1.5,
            coverage_range_m: 5.0,
            // 60° apart with a 90° camera: 30° overlap, so nobody stands only at an image edge.
            look_headings: 6,
            hfov_rad: std::f64::consts::FRAC_PI_2,
            same_person_m: 1.0,
            // Off by default: measured with walking people it asks less but finds the target less
            // often, since a rejected look-alike's colours (read as the description, or misread
            // into it) are the target's (docs/search.md, "Walking people").
            remember_by_appearance: false,
            // Every region alike (the oracle's 5 regions: one misread gives 0.8; the offline
            // models' shares: chosen on the simulator only, not measured on photos).
            reid_min_similarity: 0.85,
            walk_speed_mps: 1.5,
            budget,
            operator_timeout: Duration::from_secs(60),
            glance_every_m: 2.0,
            passes: 2,
            hand_off: false,
            second_looks: true,
            second_look_distance_m: 4.0,
            screen_from_afar: true,
            area_recall: 0.8,
            lost_judged_on_first_look: true,
        }
    }
}

/// p / the likeliest p, in [0, 1]; 1 when nothing is likelier than nothing (all zero or not
/// finite), so a degenerate prior leaves the order to distance.
fn relative(p: f64, likeliest: f64) -> f64 {
    if likeliest > 0.0 && likeliest.is_finite() && p.is_finite() {
        (p / likeliest).clamp(0.0, 1.0)
    } else {
        1.0
    }
}

/// Whether a method uses the language prior / the general-person step.
pub fn uses_prior(m: SearchMethod) -> bool {
    matches!(m, SearchMethod::KnowledgePrior | SearchMethod::Socrates)
}
pub fn indirect(m: SearchMethod) -> bool {
    matches!(m, SearchMethod::CowIndirect | SearchMethod::Socrates)
}

/// Why a mission ended without finding the person.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Failure {
    #[error("path budget of {0:.0} m exceeded")]
    PathBudget(f64),
    #[error("more than {0} false detections")]
    FalseDetections(u32),
    #[error("every area searched without finding the person")]
    Exhausted,
    #[error("cancelled")]
    Cancelled,
    #[error("{0}")]
    Platform(String),
    #[error("approach: {0}")]
    Approach(String),
}

/// The confirmed person.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// Estimated position of the person (map frame).
    pub person: (f64, f64),
    /// Where the robot stood when the operator confirmed.
    pub robot: Pose2D,
    pub bbox: BoundingBox,
    pub score: f32,
}

/// How a mission went.
#[derive(Debug, Clone)]
pub struct MissionOutcome {
    pub result: Result<Found, Failure>,
    pub path_length_m: f64,
    pub false_detections: u32,
    pub questions: u32,
    pub waypoints: Vec<Pose2D>,
    pub areas_visited: Vec<String>,
    pub prior: Prior,
}

enum Step {
    Found(Found),
    Continue,
}

/// How a verification went.
enum Check {
    Found(Found),
    /// The appearance was checked (and the operator asked, where it matched): not the person.
    Checked,
    /// The person was not in view from the viewpoint (or perception failed): nothing learned.
    NotSeen,
}

enum Travel {
    Arrived,
    /// Stopped early: a glance led to a verification elsewhere.
    Diverted,
    Unreachable,
    Found(Found),
}

/// Points every `step` metres along `path`, ending at its end (`hops_*` tests below).
fn hops(path: &[(f64, f64)], step: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut since = 0.0;
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        let mut t = step - since;
        while t < len {
            out.push((a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len));
            t += step;
        }
        since = (since + len) % step;
    }
    if let Some(&end) = path.last() {
        // Drop a hop that would land within half a step of the end.
        if out.last().is_some_and(|h: &(f64, f64)| (h.0 - end.0).hypot(h.1 - end.1) < step / 2.0) {
            out.pop();
        }
        out.push(end);
    }
    out
}

/// A person whose appearance nearly matched.
#[derive(Debug, Clone, Copy)]
struct NearMiss {
    person: (f64, f64),
    /// Had their second look.
    looked: bool,
    /// How far away they were checked from, metres (a second look is from nearer).
    checked_from_m: f64,
}

/// Candidates seen but not confirmed, with the places from which looking at them again would
/// only repeat what was learned (a check from there takes the same view).
#[derive(Debug, Clone, Default)]
struct Checks {
    /// (person, from).
    entries: Vec<((f64, f64), (f64, f64))>,
}

impl Checks {
    /// Their appearance was read from `viewpoint`, after the robot saw them from `origin`: a
    /// new try from either leads to the same view.
    fn read(&mut self, person: (f64, f64), origin: (f64, f64), viewpoint: (f64, f64)) {
        self.entries.push((person, viewpoint));
        self.entries.push((person, origin));
    }

    /// Not in view from the viewpoint (or perception failed): nothing was learned about them,
    /// so only a new try from where this one started would repeat it; from the viewpoint or
    /// past it, where they may well be in view, they are tried again.
    fn lost(&mut self, person: (f64, f64), origin: (f64, f64)) {
        self.entries.push((person, origin));
    }

    /// Whether the person at `person`, seen from `here`, was checked from near here.
    fn seen_before(&self, person: (f64, f64), here: (f64, f64), same_person_m: f64, t_g: f64) -> bool {
        self.entries.iter().any(|(p, from)| {
            (p.0 - person.0).hypot(p.1 - person.1) < same_person_m && (from.0 - here.0).hypot(from.1 - here.1) < t_g
        })
    }

    fn forget(&mut self, forget: impl Fn((f64, f64)) -> bool) {
        self.entries.retain(|(p, _)| !forget(*p));
    }
}

struct Search<'a, P: Platform> {
    platform: &'a mut P,
    map: &'a AnnotatedMap,
    planner: GridPlanner<'a>,
    request: &'a MissionRequest,
    cfg: &'a SearchConfig,
    prior: Prior,
    status: MissionStatus,
    start_odometer: f64,
    coverage: Coverage,
    history: Vec<(f64, f64)>,
    rejected: Vec<(f64, f64)>,
    /// Rejected people by appearance, place and time.
    memory: crate::reid::Memory,
    checked: Checks,
    /// People whose appearance nearly matched (some of the description did, some did not:
    /// what one misread colour looks like), and whether they had their second look.
    near_misses: Vec<NearMiss>,
    questions: u32,
    areas_visited: Vec<String>,
    /// The area being searched (for the phase after a verification).
    area: String,
    /// Areas searched in vain once in this pass and queued again with a discounted prior.
    searched_again: Vec<bool>,
    /// The last distance field, reused while the robot stands where it was computed.
    last_distances: Option<DistanceField>,
}

/// A distance field and the exact position (x and y bits) it was computed from.
type DistanceField = ((u64, u64), Arc<Vec<f64>>);

/// Runs one mission to its end.
pub async fn run<P: Platform>(
    platform: &mut P,
    map: Arc<AnnotatedMap>,
    request: &MissionRequest,
    prior: Prior,
    cfg: &SearchConfig,
) -> MissionOutcome {
    let map_ref: &AnnotatedMap = &map;
    let prior = if uses_prior(cfg.method) { prior } else { Prior::uniform(map_ref.areas.len()) };
    let status = MissionStatus {
        mission_id: request.mission_id.clone(),
        phase: MissionPhase::Planning,
        prior_source: Some(prior.source),
        prior: map_ref
            .labels()
            .iter()
            .zip(&prior.p)
            .map(|(l, p)| AreaPrior { label: (*l).to_owned(), probability: *p })
            .collect(),
        path_length_m: 0.0,
        false_detections: 0,
        waypoints: Vec::new(),
        plan: Vec::new(),
        stamp_ns: now_ns(),
    };
    let mut s = Search {
        planner: GridPlanner::new(&map_ref.grid, PLAN_RADIUS_M),
        platform,
        map: map_ref,
        request,
        cfg,
        prior,
        status,
        start_odometer: 0.0,
        coverage: Coverage::new(map_ref),
        history: Vec::new(),
        rejected: Vec::new(),
        memory: crate::reid::Memory::new(
            Box::new(crate::reid::ColourShares),
            cfg.reid_min_similarity,
            cfg.walk_speed_mps,
            cfg.same_person_m,
        ),
        checked: Checks::default(),
        near_misses: Vec::new(),
        questions: 0,
        areas_visited: Vec::new(),
        area: String::new(),
        searched_again: vec![false; map_ref.areas.len()],
        last_distances: None,
    };
    let result = match s.search().await {
        Ok(found) => s.close_in(found).await,
        Err(e) => Err(e),
    };
    let phase = match &result {
        Ok(_) if cfg.hand_off => MissionPhase::Approaching,
        Ok(_) => MissionPhase::Succeeded,
        Err(Failure::Cancelled) => MissionPhase::Cancelled,
        Err(f) => MissionPhase::Failed { reason: f.to_string() },
    };
    let (severity, kind, message, person) = match &result {
        Ok(f) => (
            Severity::Info,
            EventKind::Found,
            format!("person confirmed at ({:.1}, {:.1})", f.person.0, f.person.1),
            Some(Pose2D::new(f.person.0, f.person.1, 0.0)),
        ),
        Err(Failure::Cancelled) => (Severity::Info, EventKind::Cancelled, "mission cancelled".to_owned(), None),
        Err(f) => (Severity::Warning, EventKind::Failed, f.to_string(), None),
    };
    s.event_on(severity, kind, message, person).await;
    s.status.phase = phase;
    s.publish_status().await;
    MissionOutcome {
        result,
        path_length_m: s.status.path_length_m,
        false_detections: s.status.false_detections,
        questions: s.questions,
        waypoints: s.status.waypoints.clone(),
        areas_visited: s.areas_visited.clone(),
        prior: s.prior.clone(),
    }
}

fn platform_failure(e: PlatformError) -> Failure {
    match e {
        PlatformError::Cancelled => Failure::Cancelled,
        other => Failure::Platform(other.to_string()),
    }
}

impl<P: Platform> Search<'_, P> {
    async fn event(&mut self, severity: Severity, kind: EventKind, message: String) {
        self.event_on(severity, kind, message, None).await;
    }

    /// An event about the person standing at `person`.
    async fn event_about(&mut self, severity: Severity, kind: EventKind, message: String, person: (f64, f64)) {
        self.event_on(severity, kind, message, Some(Pose2D::new(person.0, person.1, 0.0))).await;
    }

    async fn event_on(&mut self, severity: Severity, kind: EventKind, message: String, person: Option<Pose2D>) {
        let pose = self.platform.state().await.ok().map(|s| s.pose);
        self.platform
            .event(MissionEvent {
                mission_id: self.request.mission_id.clone(),
                severity,
                kind,
                message,
                pose,
                person,
                stamp_ns: now_ns(),
            })
            .await;
    }

    async fn publish_status(&mut self) {
        self.status.stamp_ns = now_ns();
        let s = self.status.clone();
        self.platform.status(&s).await;
    }

    async fn set_phase(&mut self, phase: MissionPhase) {
        self.status.phase = phase;
        self.publish_status().await;
    }

    async fn pose(&mut self) -> Result<Pose2D, Failure> {
        let st = self.platform.state().await.map_err(platform_failure)?;
        self.status.path_length_m = (st.odometer_m - self.start_odometer).max(0.0);
        Ok(st.pose)
    }

    /// Fails when a budget is spent.
    async fn check_budget(&mut self) -> Result<(), Failure> {
        self.pose().await?;
        if self.status.path_length_m > self.cfg.budget.path_length_m {
            return Err(Failure::PathBudget(self.cfg.budget.path_length_m));
        }
        if self.status.false_detections > self.cfg.budget.max_false_detections {
            return Err(Failure::FalseDetections(self.cfg.budget.max_false_detections));
        }
        Ok(())
    }

    async fn drive(&mut self, goal: (f64, f64)) -> Result<bool, Failure> {
        let here = self.pose().await?;
        self.status.plan = self
            .planner
            .plan((here.x, here.y), goal)
            .map(|p| p.into_iter().map(|(x, y)| Pose2D::new(x, y, 0.0)).collect())
            .unwrap_or_default();
        self.publish_status().await;
        let r = self.platform.go_to(goal).await;
        self.status.plan.clear();
        match r {
            Ok(_) => {
                self.pose().await?;
                Ok(true)
            }
            Err(PlatformError::Unreachable(why)) => {
                self.event(Severity::Warning, EventKind::Unreachable, format!("({:.1}, {:.1}): {why}", goal.0, goal.1))
                    .await;
                self.pose().await?;
                Ok(false)
            }
            Err(e) => Err(platform_failure(e)),
        }
    }

    /// A search succeeds with the person localized within the viewpoint distance (the paper:
    /// within 5 m, and confirmed): a person confirmed from farther (direct search asks about
    /// whatever the frame shows, from up to the camera's range) is closed in on first, and
    /// that path counts.
    async fn close_in(&mut self, mut found: Found) -> Result<Found, Failure> {
        let here = self.pose().await?;
        let d = (found.person.0 - here.x).hypot(found.person.1 - here.y);
        let within = self.cfg.view_distance_m;
        if d <= within {
            return Ok(found);
        }
        self.event(
            Severity::Info,
            EventKind::ClosingIn,
            format!("confirmed from {d:.1} m: moving to within {within:.1} m"),
        )
        .await;
        let dist = self.distances_from((here.x, here.y))?;
        let viewpoint =
            explore::viewpoint(self.map, &self.planner, &dist, (here.x, here.y), found.person, within - 0.1, true);
        if let Some(vp) = viewpoint {
            self.drive(vp).await?;
            let here = self.pose().await?;
            let bearing = (found.person.1 - here.y).atan2(found.person.0 - here.x);
            found.robot = self.platform.turn_to(bearing).await.map_err(platform_failure)?;
        }
        Ok(found)
    }

    /// Path lengths from `p` to every cell. The planner's grid does not change during a
    /// mission, so the last answer is reused while the robot has not moved (choosing an area,
    /// a frontier and a viewpoint from one spot asked for the same field up to three times).
    fn distances_from(&mut self, p: (f64, f64)) -> Result<Arc<Vec<f64>>, Failure> {
        let key = (p.0.to_bits(), p.1.to_bits());
        if let Some((k, d)) = &self.last_distances {
            if *k == key {
                return Ok(d.clone());
            }
        }
        let d = Arc::new(
            self.planner.distances_from(p).map_err(|e| Failure::Platform(format!("robot pose off the map: {e}")))?,
        );
        self.last_distances = Some((key, d.clone()));
        Ok(d)
    }

    async fn search(&mut self) -> Result<Found, Failure> {
        let st = self.platform.state().await.map_err(platform_failure)?;
        self.start_odometer = st.odometer_m;
        let source = self.prior.source;
        let summary: Vec<String> =
            self.map.labels().iter().zip(&self.prior.p).map(|(l, p)| format!("{l} {p:.2}")).collect();
        self.event(Severity::Info, EventKind::Prior, format!("{source:?} prior: {}", summary.join(", "))).await;
        for pass in 0..self.cfg.passes.max(1) {
            if pass > 0 {
                self.event(
                    Severity::Info,
                    EventKind::SecondPass,
                    "every area searched: searching again from new viewpoints".into(),
                )
                .await;
                self.coverage = Coverage::new(self.map);
                self.history.clear();
                self.checked = Checks::default();
                self.searched_again.fill(false);
            }
            if let Some(f) = self.search_areas().await? {
                return Ok(f);
            }
            // The second looks put off while other areas were likelier.
            if let Step::Found(f) = self.second_looks(None).await? {
                return Ok(f);
            }
        }
        Err(Failure::Exhausted)
    }

    /// One pass over every area, cheapest first.
    async fn search_areas(&mut self) -> Result<Option<Found>, Failure> {
        let mut unvisited: Vec<usize> = (0..self.map.areas.len()).collect();
        while !unvisited.is_empty() {
            self.check_budget().await?;
            let here = self.pose().await?;
            let dist = self.distances_from((here.x, here.y))?;
            // c_l = ||p_r − p_a|| + w_e (1 − p / p_max): path length to the area's closest reachable point.
            let mut best: Option<(usize, (f64, f64), f64)> = None;
            let mut unreachable = Vec::new();
            // The prior counts relative to the likeliest area still to search (after the
            // discounts of areas searched in vain): the second guess costs no more than the
            // first did, and an area the clue rules out still costs the full w_e.
            let likeliest_left = unvisited.iter().map(|&a| self.prior.p[a]).fold(0.0, f64::max);
            for &i in &unvisited {
                match explore::closest_point(self.map, &self.map.areas[i], &dist) {
                    Some((p, d)) => {
                        let cost = d + self.cfg.w_e * (1.0 - relative(self.prior.p[i], likeliest_left));
                        if best.is_none_or(|(_, _, c)| cost < c) {
                            best = Some((i, p, cost));
                        }
                    }
                    None => unreachable.push(i),
                }
            }
            for i in unreachable {
                let label = self.map.areas[i].label.clone();
                self.event(Severity::Warning, EventKind::AreaUnreachable, format!("no reachable point in {label}"))
                    .await;
                unvisited.retain(|&a| a != i);
            }
            let Some((i, goal, cost)) = best else { break };
            let label = self.map.areas[i].label.clone();
            self.area = label.clone();
            self.event(Severity::Info, EventKind::AreaSelected, format!("{label} (cost {cost:.1})")).await;
            self.set_phase(MissionPhase::GlobalSearch { area: label.clone() }).await;
            if (goal.0 - here.x).hypot(goal.1 - here.y) > 0.3 {
                if let Travel::Found(f) = self.travel(goal).await? {
                    return Ok(Some(f));
                }
            }
            self.set_phase(MissionPhase::LocalSearch { area: label.clone() }).await;
            // Second looks at this area's near misses before leaving it only when it holds at
            // least as much of the prior as every area still to search together; otherwise they
            // wait for the end of the pass (a half-matching person is then a worse bet than the
            // other areas).
            let elsewhere: f64 = unvisited.iter().filter(|&&a| a != i).map(|&a| self.prior.p[a]).sum();
            let look_again = self.prior.p[i] >= elsewhere;
            if let Step::Found(f) = self.local_search(i, look_again).await? {
                return Ok(Some(f));
            }
            if !self.areas_visited.contains(&label) {
                self.areas_visited.push(label.clone());
            }
            self.event(Severity::Info, EventKind::AreaExhausted, format!("{label} searched")).await;
            if self.cfg.area_recall > 0.0 {
                self.searched_in_vain(i).await;
            }
            // Searched again at once only while, discounted, it is still likelier than every
            // other area, searched or not (otherwise the second pass comes back to it).
            let best_other = (0..self.prior.p.len()).filter(|&a| a != i).map(|a| self.prior.p[a]).fold(0.0, f64::max);
            if self.cfg.area_recall > 0.0 && !self.searched_again[i] && self.prior.p[i] > best_other {
                self.searched_again[i] = true;
                self.forget_area(i);
                self.event(
                    Severity::Info,
                    EventKind::SearchAgain,
                    format!("{label} is still the likeliest: searching it again"),
                )
                .await;
            } else {
                unvisited.retain(|&a| a != i);
            }
        }
        Ok(None)
    }

    /// The person was not found in area `i`: its prior falls to p (1 − recall), the chance they
    /// are there yet were missed (Bayes' rule up to normalisation).
    async fn searched_in_vain(&mut self, i: usize) {
        let area = &self.map.areas[i];
        self.prior.p[i] *= 1.0 - self.cfg.area_recall.clamp(0.0, 1.0);
        if let Some(entry) = self.status.prior.get_mut(i) {
            entry.probability = self.prior.p[i];
        }
        let label = area.label.clone();
        let p = self.prior.p[i];
        self.event(Severity::Info, EventKind::Posterior, format!("{label} searched in vain: its prior is now {p:.2}"))
            .await;
    }

    /// Forgets what was seen and checked in area `i`, for a new search of it (which checks
    /// people from nearer: the same view would give the same answer).
    fn forget_area(&mut self, i: usize) {
        let area = &self.map.areas[i];
        self.coverage.forget(self.map, area);
        self.history.retain(|h| !area.contains(h.0, h.1));
        self.checked.forget(|p| area.contains(p.0, p.1));
    }

    /// Drives to `goal`, looking ahead every `glance_every_m`; stops early when a glance found
    /// the person or led the robot elsewhere to verify someone.
    async fn travel(&mut self, goal: (f64, f64)) -> Result<Travel, Failure> {
        let here = self.pose().await?;
        let step = self.cfg.glance_every_m;
        let hops = match self.planner.plan((here.x, here.y), goal) {
            Ok(path) if step > 0.0 => hops(&path, step),
            _ => vec![goal],
        };
        for (k, hop) in hops.iter().enumerate() {
            if !self.drive(*hop).await? {
                return Ok(Travel::Unreachable);
            }
            self.check_budget().await?;
            if k + 1 == hops.len() {
                break;
            }
            let before = self.pose().await?;
            if let Step::Found(f) = self.glance().await? {
                return Ok(Travel::Found(f));
            }
            let after = self.pose().await?;
            if (after.x - before.x).hypot(after.y - before.y) > 0.3 {
                return Ok(Travel::Diverted);
            }
        }
        Ok(Travel::Arrived)
    }

    async fn local_search(&mut self, area: usize, look_again: bool) -> Result<Step, Failure> {
        loop {
            self.check_budget().await?;
            if let Step::Found(f) = self.look_around().await? {
                return Ok(Step::Found(f));
            }
            let here = self.pose().await?;
            self.history.push((here.x, here.y));
            self.status.waypoints.push(here);
            let dist = self.distances_from((here.x, here.y))?;
            let Some(goal) = explore::frontier_goal(
                self.map,
                &self.map.areas[area],
                &self.coverage,
                &dist,
                &self.history,
                self.cfg.t_g,
            ) else {
                if !look_again {
                    self.event(
                        Severity::Info,
                        EventKind::SecondLooksDeferred,
                        "other areas are likelier: near misses here are looked at again after them".into(),
                    )
                    .await;
                    return Ok(Step::Continue);
                }
                return self.second_looks(Some(area)).await;
            };
            self.event(
                Severity::Info,
                EventKind::Frontier,
                format!("exploring towards ({:.1}, {:.1})", goal.0, goal.1),
            )
            .await;
            match self.travel(goal).await? {
                Travel::Found(f) => return Ok(Step::Found(f)),
                Travel::Arrived | Travel::Diverted => {}
                // Never try it again.
                Travel::Unreachable => self.history.push(goal),
            }
        }
    }

    /// Before leaving an area searched in vain (`area`; or, with `None` at the end of a pass,
    /// anywhere): a second look, from nearer than the first, at each person in it who nearly
    /// matched, nearest first (when they are not in view from there, once more from nearer
    /// still). A model misreads a colour now and then, and the same view gives it the same
    /// answer; a new view an independent one. Costs path only when the area did not give the
    /// target up.
    async fn second_looks(&mut self, area: Option<usize>) -> Result<Step, Failure> {
        if !self.cfg.second_looks {
            return Ok(Step::Continue);
        }
        let label = area.map(|a| self.map.areas[a].label.clone());
        loop {
            let here = self.pose().await?;
            let next = self
                .near_misses
                .iter()
                .enumerate()
                .filter(|(_, m)| {
                    let p = m.person;
                    !m.looked
                        && !self.is_rejected(p)
                        && label.as_ref().is_none_or(|l| self.map.area_at(p.0, p.1).is_some_and(|a| &a.label == l))
                })
                .min_by(|a, b| {
                    let d = |p: (f64, f64)| (p.0 - here.x).hypot(p.1 - here.y);
                    d(a.1.person).total_cmp(&d(b.1.person))
                })
                .map(|(i, m)| (i, *m));
            let Some((i, miss)) = next else { return Ok(Step::Continue) };
            let person = miss.person;
            self.near_misses[i].looked = true;
            self.event(
                Severity::Info,
                EventKind::SecondLook,
                format!("the person at ({:.1}, {:.1}) nearly matched: looking again", person.0, person.1),
            )
            .await;
            // Nearer than the first look, from any reachable point that sees them (the first
            // look's line of sight may be the only one across a table); not seen from there,
            // once more from nearer still.
            // Only from nearer than the first look: from as near, the view (and so the answer)
            // would be much the same.
            let nearer = self.cfg.min_view_distance_m + 0.5;
            let mut wants: Vec<f64> = [self.cfg.second_look_distance_m, nearer]
                .into_iter()
                .filter(|w| w + self.cfg.view_tolerance_m < miss.checked_from_m)
                .collect();
            if wants.is_empty() {
                wants.push(nearer);
            }
            for want in wants {
                match self.verify(person, want, true).await? {
                    Check::Found(f) => return Ok(Step::Found(f)),
                    Check::Checked => break,
                    Check::NotSeen => self.check_budget().await?,
                }
            }
            self.check_budget().await?;
        }
    }

    /// Looks in `look_headings` directions, starting straight ahead.
    async fn look_around(&mut self) -> Result<Step, Failure> {
        let start = self.pose().await?.theta;
        let n = self.cfg.look_headings.max(1);
        for k in 0..n {
            let heading = start + std::f64::consts::TAU * k as f64 / n as f64;
            if k > 0 {
                self.platform.turn_to(heading).await.map_err(platform_failure)?;
            }
            if let Step::Found(f) = self.glance().await? {
                return Ok(Step::Found(f));
            }
            self.check_budget().await?;
        }
        Ok(Step::Continue)
    }

    /// A frame from where the robot stands: what it covers is searched, whoever is in it is
    /// checked (directly or indirectly, by method).
    async fn glance(&mut self) -> Result<Step, Failure> {
        let frame = self.platform.capture().await.map_err(platform_failure)?;
        self.mark_seen(&frame);
        if indirect(self.cfg.method) {
            self.indirect(&frame).await
        } else {
            self.direct(&frame).await
        }
    }

    fn mark_seen(&mut self, frame: &CameraFrame) {
        let (pose, cfg) = (frame.pose, self.cfg);
        self.coverage.look(self.map, (pose.x, pose.y), pose.theta, cfg.hfov_rad, cfg.coverage_range_m);
    }

    fn is_rejected(&self, p: (f64, f64)) -> bool {
        self.rejected.iter().any(|r| (r.0 - p.0).hypot(r.1 - p.1) < self.cfg.same_person_m)
    }

    /// Direct search: the appearance of the whole frame, from where the robot stands.
    async fn direct(&mut self, frame: &CameraFrame) -> Result<Step, Failure> {
        let answer = match self.platform.appearance(frame, None, &self.request.appearance).await {
            Ok(a) => a,
            Err(PlatformError::Cancelled) => return Err(Failure::Cancelled),
            Err(e) => {
                self.event(Severity::Warning, EventKind::Perception, e.to_string()).await;
                return Ok(Step::Continue);
            }
        };
        let Some(bbox) = answer.bbox.filter(|_| answer.score >= self.cfg.t_c) else { return Ok(Step::Continue) };
        let Some(person) = locate(frame, &bbox) else { return Ok(Step::Continue) };
        if self.is_rejected(person) {
            return Ok(Step::Continue);
        }
        self.ask(frame, bbox, answer, person).await
    }

    /// Indirect search: every person in view, from a good viewpoint.
    async fn indirect(&mut self, frame: &CameraFrame) -> Result<Step, Failure> {
        let mut people = match self.platform.detect(frame).await {
            Ok(d) => d,
            Err(PlatformError::Cancelled) => return Err(Failure::Cancelled),
            Err(e) => {
                self.event(Severity::Warning, EventKind::Perception, e.to_string()).await;
                return Ok(Step::Continue);
            }
        };
        // Nearest (tallest box) first.
        people.sort_by(|a, b| b.bbox.height().total_cmp(&a.bbox.height()));
        let here = (frame.pose.x, frame.pose.y);
        let candidates: Vec<((f64, f64), BoundingBox)> =
            people.iter().filter_map(|d| locate(frame, &d.bbox).map(|p| (p, d.bbox))).collect();
        for (person, bbox) in candidates {
            if self.is_rejected(person) {
                continue;
            }
            if self.checked.seen_before(person, here, self.cfg.same_person_m, self.cfg.t_g) {
                continue;
            }
            self.event_about(
                Severity::Info,
                EventKind::PersonSeen,
                format!("a person at ({:.1}, {:.1})", person.0, person.1),
                person,
            )
            .await;
            let far =
                (person.0 - here.0).hypot(person.1 - here.1) > self.cfg.view_distance_m + self.cfg.view_tolerance_m;
            // The appearance read on the frame that found them, when it was read.
            let mut first_look = None;
            if far && self.cfg.screen_from_afar {
                first_look = self.read_first_look(frame, bbox).await?;
                if let Some(a) = first_look.as_ref().filter(|a| self.reads_none(a)) {
                    self.ruled_out_from_afar(a, person).await;
                    // Not again from here; from elsewhere the view is a new one.
                    self.checked.lost(person, here);
                    continue;
                }
            }
            let again =
                self.map.areas.iter().position(|a| a.label == self.area).is_some_and(|a| self.searched_again[a]);
            let view = if again { self.cfg.min_view_distance_m + 0.5 } else { self.cfg.view_distance_m };
            match self.verify(person, view, false).await? {
                Check::Found(f) => return Ok(Step::Found(f)),
                // Not in view from the viewpoint: the frame that found them is the best view of
                // them there is; when it reads the whole description, the operator judges it.
                Check::NotSeen if self.cfg.lost_judged_on_first_look => {
                    if first_look.is_none() {
                        first_look = self.read_first_look(frame, bbox).await?;
                    }
                    if let Some(answer) = first_look.filter(|a| a.score >= self.cfg.t_c) {
                        self.event(
                            Severity::Info,
                            EventKind::FirstLook,
                            format!(
                                "the person at ({:.1}, {:.1}) matched where first seen (score {:.2}): asking about that view",
                                person.0, person.1, answer.score
                            ),
                        )
                        .await;
                        if let Step::Found(f) = self.ask(frame, bbox, answer, person).await? {
                            return Ok(Step::Found(f));
                        }
                    }
                }
                Check::NotSeen | Check::Checked => {}
            }
            self.set_phase(MissionPhase::LocalSearch { area: self.area.clone() }).await;
        }
        Ok(Step::Continue)
    }

    /// The appearance of the person in `bbox` on the frame that found them; `None` when
    /// perception failed (nothing learned: go and look).
    async fn read_first_look(
        &mut self,
        frame: &CameraFrame,
        bbox: BoundingBox,
    ) -> Result<Option<socrates_proto::AppearanceAnswer>, Failure> {
        match self.platform.appearance(frame, Some(bbox), &self.request.appearance).await {
            Ok(a) => Ok(Some(a)),
            Err(PlatformError::Cancelled) => Err(Failure::Cancelled),
            Err(_) => Ok(None),
        }
    }

    /// Whether a look read none of the description (every attribute asked for measured as
    /// something else): from afar, the trip to a viewpoint is then not worth it.
    fn reads_none(&self, answer: &socrates_proto::AppearanceAnswer) -> bool {
        let mut verifiable = answer.evidence.iter().filter(|e| e.verifiable).peekable();
        verifiable.peek().is_some() && verifiable.all(|e| e.score < self.cfg.t_c)
    }

    async fn ruled_out_from_afar(&mut self, answer: &socrates_proto::AppearanceAnswer, person: (f64, f64)) {
        let evidence: Vec<String> = answer
            .evidence
            .iter()
            .filter(|e| e.verifiable)
            .map(|e| format!("{} {}", e.attribute, e.measured))
            .collect();
        let (x, y) = person;
        self.event_about(
            Severity::Info,
            EventKind::RuledOut,
            format!("the person at ({x:.1}, {y:.1}), from afar: {}", evidence.join(", ")),
            person,
        )
        .await;
    }

    /// Moves to a viewpoint about `view` metres from the person (unless they are already
    /// between `min_view_distance_m` and `view + view_tolerance_m` away), centres them, and
    /// checks their appearance.
    async fn verify(&mut self, person: (f64, f64), view: f64, anywhere: bool) -> Result<Check, Failure> {
        self.set_phase(MissionPhase::Verifying).await;
        let here = self.pose().await?;
        let origin = (here.x, here.y);
        let d = (person.0 - here.x).hypot(person.1 - here.y);
        let cfg = self.cfg;
        if d > view + cfg.view_tolerance_m || d < cfg.min_view_distance_m {
            let want = if d < cfg.min_view_distance_m { cfg.min_view_distance_m + 0.5 } else { view };
            let dist = self.distances_from((here.x, here.y))?;
            if let Some(vp) =
                explore::viewpoint(self.map, &self.planner, &dist, (here.x, here.y), person, want, anywhere)
            {
                self.drive(vp).await?;
                self.check_budget().await?;
            }
        }
        let here = self.pose().await?;
        let bearing = (person.1 - here.y).atan2(person.0 - here.x);
        self.platform.turn_to(bearing).await.map_err(platform_failure)?;
        let frame = self.platform.capture().await.map_err(platform_failure)?;
        self.mark_seen(&frame);
        let viewpoint = (here.x, here.y);
        let mark_lost = |s: &mut Self| s.checked.lost(person, origin);
        let mark_checked = |s: &mut Self| s.checked.read(person, origin, viewpoint);
        let detections = match self.platform.detect(&frame).await {
            Ok(d) => d,
            Err(PlatformError::Cancelled) => return Err(Failure::Cancelled),
            Err(e) => {
                self.event(Severity::Warning, EventKind::Perception, e.to_string()).await;
                mark_lost(self);
                return Ok(Check::NotSeen);
            }
        };
        // The detection that is the same person.
        let target = detections
            .iter()
            .filter_map(|det| locate(&frame, &det.bbox).map(|p| (det.bbox, (p.0 - person.0).hypot(p.1 - person.1))))
            .filter(|(_, e)| *e < cfg.same_person_m * 1.5)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((bbox, _)) = target else {
            self.event(Severity::Info, EventKind::Lost, "the person is not in view from the viewpoint".into()).await;
            mark_lost(self);
            return Ok(Check::NotSeen);
        };
        let answer = match self.platform.appearance(&frame, Some(bbox), &self.request.appearance).await {
            Ok(a) => a,
            Err(PlatformError::Cancelled) => return Err(Failure::Cancelled),
            Err(e) => {
                self.event(Severity::Warning, EventKind::Perception, e.to_string()).await;
                mark_lost(self);
                return Ok(Check::NotSeen);
            }
        };
        let evidence: Vec<String> =
            answer.evidence.iter().map(|e| format!("{}: {} {:.2}", e.region, e.measured, e.score)).collect();
        self.event(
            Severity::Info,
            EventKind::Appearance,
            format!("score {:.2} ({})", answer.score, evidence.join("; ")),
        )
        .await;
        let person = locate(&frame, &bbox).unwrap_or(person);
        if answer.score < cfg.t_c {
            mark_checked(self);
            let near_miss = answer.evidence.iter().any(|e| e.score >= cfg.t_c);
            let known = self
                .near_misses
                .iter()
                .any(|m| (m.person.0 - person.0).hypot(m.person.1 - person.1) < cfg.same_person_m);
            if near_miss && !known {
                let checked_from_m = (person.0 - here.x).hypot(person.1 - here.y);
                self.near_misses.push(NearMiss { person, looked: false, checked_from_m });
            }
            return Ok(Check::Checked);
        }
        Ok(match self.ask(&frame, bbox, answer, person).await? {
            Step::Found(f) => Check::Found(f),
            Step::Continue => Check::Checked,
        })
    }

    /// "Is this the person?" — unless they look like someone the operator already rejected who
    /// could have walked here since.
    async fn ask(
        &mut self,
        frame: &CameraFrame,
        bbox: BoundingBox,
        answer: socrates_proto::AppearanceAnswer,
        person: (f64, f64),
    ) -> Result<Step, Failure> {
        let socrates_proto::AppearanceAnswer { score, evidence, signature, .. } = answer;
        if let Some(sig) = signature.as_ref().filter(|_| self.cfg.remember_by_appearance) {
            if let Some((j, similarity)) = self.memory.recognise(sig, person, frame.stamp_ns) {
                let (at, ago) = (j.at, frame.stamp_ns.saturating_sub(j.stamp_ns) as f64 / 1e9);
                self.rejected.push(person);
                self.event_about(
                    Severity::Info,
                    EventKind::RuledOut,
                    format!(
                        "the person at ({:.1}, {:.1}) looks like the one rejected at ({:.1}, {:.1}) {ago:.0} s ago (similarity {similarity:.2}): not asked again",
                        person.0, person.1, at.0, at.1
                    ),
                    person,
                )
                .await;
                return Ok(Step::Continue);
            }
        }
        self.set_phase(MissionPhase::AwaitingOperator).await;
        self.questions += 1;
        let question = OperatorQuestion {
            question_id: format!("{}-q{}", self.request.mission_id, self.questions),
            mission_id: self.request.mission_id.clone(),
            appearance: self.request.appearance.clone(),
            crop: socrates_vision::image_io::crop_jpeg(frame, &bbox),
            score,
            evidence,
            candidate_pose: Some(Pose2D::new(person.0, person.1, 0.0)),
        };
        self.event_about(
            Severity::Info,
            EventKind::OperatorQuestion,
            format!("is the person at ({:.1}, {:.1}) the one?", person.0, person.1),
            person,
        )
        .await;
        let answer = match self.platform.ask(question, self.cfg.operator_timeout).await {
            Ok(a) => a,
            Err(PlatformError::Cancelled) => return Err(Failure::Cancelled),
            Err(e) => {
                self.event(Severity::Warning, EventKind::Operator, e.to_string()).await;
                None
            }
        };
        let here = self.pose().await?;
        match answer {
            Some(a) if a.is_target => {
                self.event(Severity::Info, EventKind::OperatorAnswer, format!("{}: yes", a.operator)).await;
                Ok(Step::Found(Found { person, robot: here, bbox, score }))
            }
            Some(a) => {
                self.status.false_detections += 1;
                self.rejected.push(person);
                if let Some(signature) = signature {
                    self.memory.reject(crate::reid::Judged { signature, at: person, stamp_ns: frame.stamp_ns });
                }
                self.event_about(
                    Severity::Info,
                    EventKind::FalseDetection,
                    format!("{}: no (false detection {})", a.operator, self.status.false_detections),
                    person,
                )
                .await;
                self.publish_status().await;
                self.check_budget().await?;
                Ok(Step::Continue)
            }
            None => {
                self.event(
                    Severity::Warning,
                    EventKind::OperatorTimeout,
                    format!("no answer within {:?}: candidate skipped", self.cfg.operator_timeout),
                )
                .await;
                self.checked.lost(person, (here.x, here.y));
                Ok(Step::Continue)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{hops, Checks};

    #[test]
    fn a_lost_person_is_tried_again_from_the_viewpoint_and_a_read_one_is_not() {
        let (person, origin, viewpoint) = ((0.0, 0.0), (8.0, 0.0), (5.0, 0.0));
        let mut lost = Checks::default();
        lost.lost(person, origin);
        // Seen again from where the try started: skipped; from the viewpoint: tried again.
        assert!(lost.seen_before((0.3, 0.0), (8.5, 0.5), 1.0, 2.0));
        assert!(!lost.seen_before(person, viewpoint, 1.0, 2.0));
        let mut read = Checks::default();
        read.read(person, origin, viewpoint);
        assert!(read.seen_before(person, viewpoint, 1.0, 2.0) && read.seen_before(person, origin, 1.0, 2.0));
        // From elsewhere, or another person: checked.
        assert!(!read.seen_before(person, (0.0, 5.0), 1.0, 2.0));
        assert!(!read.seen_before((3.0, 0.0), viewpoint, 1.0, 2.0));
        read.forget(|p| p.0 < 1.0);
        assert!(!read.seen_before(person, viewpoint, 1.0, 2.0));
    }

    #[test]
    fn hops_are_evenly_spaced_along_the_path_and_end_at_its_end() {
        let h = hops(&[(0.0, 0.0), (5.0, 0.0), (5.0, 3.0)], 2.0);
        assert_eq!(h, vec![(2.0, 0.0), (4.0, 0.0), (5.0, 1.0), (5.0, 3.0)]);
        // Nothing within half a step of the end.
        assert_eq!(hops(&[(0.0, 0.0), (4.5, 0.0)], 2.0), vec![(2.0, 0.0), (4.5, 0.0)]);
        assert_eq!(hops(&[(0.0, 0.0), (1.0, 0.0)], 2.0), vec![(1.0, 0.0)]);
        assert!(hops(&[], 2.0).is_empty());
    }
}
