//! The approach evaluation: every method from a ring of starts around a person who looks at
//! the robot or not, simulated kinematically, with the proxies for comfort the paper's RoSAS
//! study cannot give us without people.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use socrates_proto::{Pose2D, Twist2D};

use crate::exec::{facing_error, plan_approach, to_person_frame, ApproachConfig, ApproachError, Follower};
use crate::grid::wrap;
use crate::kd::{distil, Distilled, KdError};
use crate::kdmrl::LearnedReward;
use crate::reward::{ApproachReward, Method, W_R};
use crate::svg::{ramp, Panel, Svg};

/// One start: `distance` metres from the person at `bearing` (person frame, 0 = in front).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub bearing_deg: f64,
    pub distance_m: f64,
    /// Whether the person looks at the robot (at bearings within 40°, a person facing ahead
    /// does; the flag is what perception's |yaw| < 40° rule would report).
    pub gaze: bool,
}

/// The evaluation's starts: five with gaze (bearings 0, ±20, ±35), seven without (±60, ±90,
/// ±135, 180), all 5 m out as in the paper's study.
pub fn scenarios() -> Vec<Scenario> {
    let mut out = Vec::new();
    for b in [0.0, 20.0, -20.0, 35.0, -35.0] {
        out.push(Scenario { name: format!("gaze{b:+.0}"), bearing_deg: b, distance_m: 5.0, gaze: true });
    }
    for b in [60.0, -60.0, 90.0, -90.0, 135.0, -135.0, 180.0] {
        out.push(Scenario { name: format!("nogaze{b:+.0}"), bearing_deg: b, distance_m: 5.0, gaze: false });
    }
    out
}

/// The robot's body in the evaluation: the simulator's 0.3 m disc, metres.
pub const BODY_RADIUS_M: f64 = 0.3;
/// What the planner keeps clear: the body and 5 cm to spare, as the navigation grid inflates.
pub const FOOTPRINT_RADIUS_M: f64 = 0.35;

/// What stands around the person (person frame: the person at the origin facing +x).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum World {
    /// Open floor, as in the paper's study.
    Open,
    /// A room's furniture: a wall 1.3 m behind the person (3.2 m long, so a start behind it must
    /// go round an end), a table at their front left, a chair at their right, a plant ahead
    /// right. Every start of [`scenarios`] is free; the straight line from the start at the
    /// right side (−90°) runs through the chair.
    Cluttered,
}

impl World {
    pub const ALL: [World; 2] = [World::Open, World::Cluttered];

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|w| w.name() == s)
    }

    pub fn name(self) -> &'static str {
        match self {
            World::Open => "open",
            World::Cluttered => "cluttered",
        }
    }

    /// The obstacles as discs `(x, y, radius)`, metres.
    pub fn discs(self) -> Vec<(f64, f64, f64)> {
        match self {
            World::Open => Vec::new(),
            World::Cluttered => {
                let mut d: Vec<(f64, f64, f64)> = (0..=16).map(|k| (-1.3, -1.6 + 0.2 * f64::from(k), 0.15)).collect();
                d.extend([(1.3, 1.4, 0.5), (0.1, -1.5, 0.3), (2.6, -1.1, 0.3)]);
                d
            }
        }
    }

    /// Distance from a disc of `radius` centred at `(x, y)` to the nearest obstacle's edge
    /// (negative inside one); infinite on open floor.
    pub fn clearance(discs: &[(f64, f64, f64)], x: f64, y: f64, radius: f64) -> f64 {
        discs.iter().map(|(cx, cy, r)| (x - cx).hypot(y - cy) - r - radius).fold(f64::INFINITY, f64::min)
    }
}

/// Where the robot ended relative to where the person faces (front within 45° of their facing
/// direction, back beyond 120°, side between): the approach result's own type.
pub use socrates_proto::ApproachSide as Side;

/// The proxies for one run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunMetrics {
    pub method: Method,
    pub scenario: String,
    pub gaze: bool,
    pub arrived: bool,
    pub final_distance_m: f64,
    /// Closest the robot came to the person at any time.
    pub closest_pass_m: f64,
    pub side: Side,
    /// Mean speed over the last metre travelled, m/s.
    pub speed_last_metre: f64,
    pub max_speed_last_metre: f64,
    pub heading_reversals: u32,
    pub path_length_m: f64,
    pub time_s: f64,
    pub plan_ms: f64,
    pub replans: u32,
    pub facing_error_deg: f64,
    /// Least distance between the robot's body and an obstacle over the run (negative: it
    /// drove into one; the planner keeps [`FOOTPRINT_RADIUS_M`] − [`BODY_RADIUS_M`] = 5 cm);
    /// `None` on open floor.
    pub obstacle_clearance_m: Option<f64>,
    /// Why planning failed, when it did.
    pub error: Option<String>,
}

/// A run's trajectory, for the plots.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub metrics: RunMetrics,
    /// (t, pose, speed), person frame.
    pub samples: Vec<(f64, Pose2D, f64)>,
}

/// The rewards every method plans on, for one gaze value.
#[derive(Debug, Clone)]
pub struct Rewards {
    pub lfd: ApproachReward,
    pub kd: Option<ApproachReward>,
    pub hybrid: ApproachReward,
    pub distilled: Option<Distilled>,
}

impl Rewards {
    /// From the learned reward and the advice (answers to the KD prompt). With no usable
    /// advice, `kd` is `None` and `hybrid` equals `lfd` (the approach says so).
    pub fn build(
        learned: &LearnedReward,
        gaze: bool,
        answers: Option<&[String]>,
        robot: (f64, f64),
    ) -> (Self, Option<KdError>) {
        let lfd = ApproachReward::combine(learned, gaze, None, W_R);
        let (distilled, error) = match answers.map(|a| distil(&learned.grid, a, robot)) {
            Some(Ok(d)) => (Some(d), None),
            Some(Err(e)) => (None, Some(e)),
            None => (None, None),
        };
        let kd = distilled.as_ref().map(|d| ApproachReward::distilled(learned.grid.clone(), d));
        let hybrid = ApproachReward::combine(learned, gaze, distilled.as_ref(), W_R);
        (Self { lfd, kd, hybrid, distilled }, error)
    }

    pub fn for_method(&self, method: Method) -> Option<Option<&ApproachReward>> {
        match method {
            Method::Baseline => Some(None),
            Method::Lfd => Some(Some(&self.lfd)),
            Method::Kd => self.kd.as_ref().map(Some),
            Method::Hybrid => Some(Some(&self.hybrid)),
        }
    }
}

const DT: f64 = 0.1;
const MAX_TIME_S: f64 = 90.0;

/// Integrates a body-frame twist for `dt` (the simulated base follows commands exactly).
pub fn integrate(p: Pose2D, t: Twist2D, dt: f64) -> Pose2D {
    let (s, c) = p.theta.sin_cos();
    Pose2D::new(p.x + (c * t.vx - s * t.vy) * dt, p.y + (s * t.vx + c * t.vy) * dt, wrap(p.theta + t.omega * dt))
}

/// Simulates one approach in `world` with the person at the origin facing +x.
pub fn simulate(
    method: Method,
    reward: Option<&ApproachReward>,
    scenario: &Scenario,
    config: &ApproachConfig,
    world: World,
) -> Run {
    let person = Pose2D::new(0.0, 0.0, 0.0);
    let b = scenario.bearing_deg.to_radians();
    let mut robot = Pose2D::new(scenario.distance_m * b.cos(), scenario.distance_m * b.sin(), wrap(b + PI));
    let discs = world.discs();
    let free = |x: f64, y: f64| World::clearance(&discs, x, y, FOOTPRINT_RADIUS_M) >= 0.0;
    let mut samples = vec![(0.0, robot, 0.0)];
    let started = Instant::now();
    let planned = plan_approach(robot, 0.0, person, reward, free, config);
    let mut plan_ms = started.elapsed().as_secs_f64() * 1e3;
    let mut error = None;
    let mut arrived = false;
    let mut replans = 0;
    let mut t = 0.0;
    let mut speed = 0.0;
    match planned {
        Err(e) => error = Some(e.to_string()),
        Ok(trajectory) => {
            let mut follower = Follower::new(trajectory, *config);
            while t < MAX_TIME_S {
                let step = follower.step(robot, person, free);
                if step.arrived {
                    arrived = true;
                    break;
                }
                if step.replan {
                    if replans >= 5 {
                        error = Some("path ran out five times".into());
                        break;
                    }
                    replans += 1;
                    let started = Instant::now();
                    match plan_approach(robot, speed, person, reward, free, config) {
                        Ok(tr) => follower = Follower::new(tr, *config),
                        Err(ApproachError::AlreadyThere) => {
                            arrived = true;
                            break;
                        }
                        Err(e) => {
                            error = Some(e.to_string());
                            break;
                        }
                    }
                    plan_ms += started.elapsed().as_secs_f64() * 1e3;
                    continue;
                }
                let next = integrate(robot, step.twist, DT);
                speed = step.twist.vx.hypot(step.twist.vy);
                robot = next;
                t += DT;
                samples.push((t, robot, speed));
            }
        }
    }
    let mut metrics = measure(method, scenario, &samples, person, arrived, plan_ms, replans, error);
    if !discs.is_empty() {
        let least =
            samples.iter().map(|s| World::clearance(&discs, s.1.x, s.1.y, BODY_RADIUS_M)).fold(f64::INFINITY, f64::min);
        metrics.obstacle_clearance_m = Some(least);
    }
    Run { metrics, samples }
}

#[allow(clippy::too_many_arguments)]
fn measure(
    method: Method,
    scenario: &Scenario,
    samples: &[(f64, Pose2D, f64)],
    person: Pose2D,
    arrived: bool,
    plan_ms: f64,
    replans: u32,
    error: Option<String>,
) -> RunMetrics {
    let dist = |p: &Pose2D| (p.x - person.x).hypot(p.y - person.y);
    let last = samples.last().map(|s| s.1).unwrap_or(person);
    let q = to_person_frame(person, last);
    let mut travelled = vec![0.0];
    for w in samples.windows(2) {
        let step = (w[1].1.x - w[0].1.x).hypot(w[1].1.y - w[0].1.y);
        travelled.push(travelled.last().copied().unwrap_or(0.0) + step);
    }
    let total = travelled.last().copied().unwrap_or(0.0);
    let from = travelled.iter().position(|&s| s >= total - 1.0).unwrap_or(0);
    let (t0, t1) = (samples[from].0, samples.last().map(|s| s.0).unwrap_or(0.0));
    let speed_last_metre = if t1 > t0 { (total - travelled[from]) / (t1 - t0) } else { 0.0 };
    let max_speed_last_metre = samples[from..].iter().map(|s| s.2).fold(0.0, f64::max);
    // Heading reversals: sign changes of the turn rate, ignoring rates under 0.1 rad/s.
    let mut reversals = 0;
    let mut last_sign = 0.0;
    for w in samples.windows(2) {
        let rate = wrap(w[1].1.theta - w[0].1.theta) / (w[1].0 - w[0].0).max(1e-9);
        if rate.abs() < 0.1 {
            continue;
        }
        let sign = rate.signum();
        if last_sign != 0.0 && sign != last_sign {
            reversals += 1;
        }
        last_sign = sign;
    }
    RunMetrics {
        method,
        scenario: scenario.name.clone(),
        gaze: scenario.gaze,
        arrived,
        final_distance_m: dist(&last),
        closest_pass_m: samples.iter().map(|s| dist(&s.1)).fold(f64::INFINITY, f64::min),
        side: Side::of(q.y.atan2(q.x)),
        speed_last_metre,
        max_speed_last_metre,
        heading_reversals: reversals,
        path_length_m: total,
        time_s: t1,
        plan_ms,
        replans,
        facing_error_deg: facing_error(&q).to_degrees(),
        obstacle_clearance_m: None,
        error,
    }
}

/// What the evaluation produced.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub runs: Vec<Run>,
    /// Per gaze value `[0, 1]`: the rewards planned on.
    pub rewards: [Rewards; 2],
    /// Where the advice came from ("synthetic advisor", "LLM model at URL", "none").
    pub advice: String,
    pub world: World,
}

/// Runs `methods` over [`scenarios`]. `answers[g]` are the advice answers for gaze `g`
/// (`None`: no advice, and `kd` runs are skipped).
pub fn evaluate(
    learned: &LearnedReward,
    answers: [Option<Vec<String>>; 2],
    advice: &str,
    methods: &[Method],
    config: &ApproachConfig,
    world: World,
    mut progress: impl FnMut(&RunMetrics),
) -> Evaluation {
    // The advice's `straight` and `45` read the robot's position; the evaluation distils once
    // per gaze value from a representative start (5 m in front, or behind).
    let (r0, _) = Rewards::build(learned, false, answers[0].as_deref(), (-5.0, 0.0));
    let (r1, _) = Rewards::build(learned, true, answers[1].as_deref(), (5.0, 0.0));
    let rewards = [r0, r1];
    let mut runs = Vec::new();
    for scenario in scenarios() {
        for &method in methods {
            let Some(reward) = rewards[usize::from(scenario.gaze)].for_method(method) else { continue };
            let run = simulate(method, reward, &scenario, config, world);
            progress(&run.metrics);
            runs.push(run);
        }
    }
    Evaluation { runs, rewards, advice: advice.to_owned(), world }
}

/// Per-method summary row.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub method: Method,
    pub runs: usize,
    pub arrived: usize,
    pub max_final_distance_m: f64,
    pub min_closest_pass_m: f64,
    /// Runs with gaze that ended in front, of those with gaze.
    pub front_when_gaze: (usize, usize),
    /// Runs without gaze that ended at a side, of those without.
    pub side_when_not: (usize, usize),
    pub max_speed_last_metre: f64,
    pub mean_speed_last_metre: f64,
    pub mean_reversals: f64,
    pub mean_path_m: f64,
    pub mean_time_s: f64,
    pub mean_plan_ms: f64,
    /// Least body-to-obstacle distance over the runs; `None` on open floor.
    pub min_obstacle_clearance_m: Option<f64>,
}

pub fn summarise(runs: &[Run]) -> Vec<Summary> {
    let mut out = Vec::new();
    for method in Method::ALL {
        let rs: Vec<&RunMetrics> = runs.iter().map(|r| &r.metrics).filter(|m| m.method == method).collect();
        if rs.is_empty() {
            continue;
        }
        let n = rs.len() as f64;
        let mean = |f: &dyn Fn(&RunMetrics) -> f64| rs.iter().map(|m| f(m)).sum::<f64>() / n;
        let gaze: Vec<_> = rs.iter().filter(|m| m.gaze).collect();
        let nogaze: Vec<_> = rs.iter().filter(|m| !m.gaze).collect();
        out.push(Summary {
            method,
            runs: rs.len(),
            arrived: rs.iter().filter(|m| m.arrived).count(),
            max_final_distance_m: rs.iter().map(|m| m.final_distance_m).fold(0.0, f64::max),
            min_closest_pass_m: rs.iter().map(|m| m.closest_pass_m).fold(f64::INFINITY, f64::min),
            front_when_gaze: (gaze.iter().filter(|m| m.side == Side::Front).count(), gaze.len()),
            side_when_not: (nogaze.iter().filter(|m| m.side == Side::Side).count(), nogaze.len()),
            max_speed_last_metre: rs.iter().map(|m| m.speed_last_metre).fold(0.0, f64::max),
            mean_speed_last_metre: mean(&|m| m.speed_last_metre),
            mean_reversals: mean(&|m| f64::from(m.heading_reversals)),
            mean_path_m: mean(&|m| m.path_length_m),
            mean_time_s: mean(&|m| m.time_s),
            mean_plan_ms: mean(&|m| m.plan_ms),
            min_obstacle_clearance_m: rs.iter().filter_map(|m| m.obstacle_clearance_m).reduce(f64::min),
        });
    }
    out
}

/// The summary and the per-run table as Markdown.
pub fn markdown(eval: &Evaluation) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Approach evaluation\n\nAdvice: {}\n\nWorld: {}\n", eval.advice, eval.world.name());
    let _ = writeln!(
        s,
        "| method | arrived | max final (m) | min pass (m) | front w/ gaze | side w/o gaze | last-metre speed mean / max (m/s) | reversals | path (m) | time (s) | plan (ms) | obstacle clearance (m) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for m in summarise(&eval.runs) {
        let clearance = m.min_obstacle_clearance_m.map_or_else(|| "-".to_owned(), |c| format!("{c:.2}"));
        let _ = writeln!(
            s,
            "| {} | {}/{} | {:.2} | {:.2} | {}/{} | {}/{} | {:.2} / {:.2} | {:.1} | {:.1} | {:.1} | {:.0} | {clearance} |",
            m.method,
            m.arrived,
            m.runs,
            m.max_final_distance_m,
            m.min_closest_pass_m,
            m.front_when_gaze.0,
            m.front_when_gaze.1,
            m.side_when_not.0,
            m.side_when_not.1,
            m.mean_speed_last_metre,
            m.max_speed_last_metre,
            m.mean_reversals,
            m.mean_path_m,
            m.mean_time_s,
            m.mean_plan_ms
        );
    }
    let _ = writeln!(s, "\n## Runs\n");
    let _ = writeln!(s, "| scenario | method | arrived | final (m) | pass (m) | side | last-metre speed (m/s) | reversals | path (m) | time (s) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in &eval.runs {
        let m = &r.metrics;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.2} | {:.2} | {} | {:.2} | {} | {:.1} | {:.1} |",
            m.scenario,
            m.method,
            if m.arrived { "yes".to_owned() } else { format!("no: {}", m.error.as_deref().unwrap_or("timeout")) },
            m.final_distance_m,
            m.closest_pass_m,
            m.side.name(),
            m.speed_last_metre,
            m.heading_reversals,
            m.path_length_m,
            m.time_s
        );
    }
    s
}

const COLOURS: [(Method, &str); 4] =
    [(Method::Baseline, "#777777"), (Method::Lfd, "#1f77b4"), (Method::Kd, "#2ca02c"), (Method::Hybrid, "#d62728")];

fn colour(method: Method) -> &'static str {
    COLOURS.iter().find(|(m, _)| *m == method).map(|(_, c)| *c).unwrap_or("black")
}

fn person_marker(svg: &mut Svg, p: &Panel) {
    svg.circle(p, 0.0, 0.0, 6.0, "#ffcc80", "black");
    svg.arrow(p, 0.0, 0.0, 0.0, 0.8, "black", 2.0);
}

/// Fig. 7-style plot: every method's path from each start with one gaze value, robot headings
/// every second, the person at the origin facing +x (arrow).
pub fn trajectory_plot(eval: &Evaluation, gaze: bool) -> String {
    let methods: Vec<Method> =
        Method::ALL.into_iter().filter(|m| eval.runs.iter().any(|r| r.metrics.method == *m)).collect();
    let (pw, ph) = (360.0, 300.0);
    let mut svg = Svg::new(pw * methods.len() as f64 + 40.0, ph + 70.0);
    for (k, method) in methods.iter().enumerate() {
        let panel =
            Panel { x: (-5.5, 5.5), y: (-5.5, 5.5), origin: (30.0 + k as f64 * pw, 30.0), size: (pw - 30.0, ph) };
        svg.axes(&panel, 1.0, &format!("{method}, person {}looking", if gaze { "" } else { "not " }));
        for (x, y, r) in eval.world.discs() {
            svg.disc(&panel, x, y, r, "#bbbbbb");
        }
        person_marker(&mut svg, &panel);
        for run in eval.runs.iter().filter(|r| r.metrics.method == *method && r.metrics.gaze == gaze) {
            let pts: Vec<(f64, f64)> = run.samples.iter().map(|s| (s.1.x, s.1.y)).collect();
            svg.polyline(&panel, &pts, colour(*method), 1.6);
            for s in run.samples.iter().step_by(10) {
                svg.arrow(&panel, s.1.x, s.1.y, s.1.theta, 0.35, colour(*method), 1.0);
            }
        }
    }
    svg.text(30.0, ph + 55.0, 11.0, "start", "metres, person frame; arrows: robot heading each second");
    svg.finish()
}

/// Fig. 6-style plot: per (x, y) cell, an arrow along the best heading, its length the best
/// speed, its colour the reward.
pub fn reward_plot(reward: &ApproachReward, title: &str) -> String {
    let panel = Panel { x: (-6.3, 5.8), y: (-3.3, 3.3), origin: (40.0, 30.0), size: (720.0, 394.0) };
    let mut svg = Svg::new(800.0, 470.0);
    svg.axes(&panel, 1.0, title);
    for (x, y, theta, v, value) in reward.best_per_cell() {
        svg.circle(&panel, x, y, 2.0, &ramp(value), "none");
        svg.arrow(&panel, x, y, theta, 0.25 + 0.5 * v, &ramp(value), 1.4);
    }
    person_marker(&mut svg, &panel);
    svg.text(
        40.0,
        455.0,
        11.0,
        "start",
        "arrow: best heading; length: best speed (0.15 / 0.4 / 0.65 m/s); colour: reward (dark low, yellow high)",
    );
    svg.finish()
}

/// Writes `results.md`, `results.json`, `runs.csv` and the plots under `out`.
pub fn write_outputs(eval: &Evaluation, out: &Path, plots: bool) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("results.md"), markdown(eval))?;
    let metrics: Vec<&RunMetrics> = eval.runs.iter().map(|r| &r.metrics).collect();
    let json = serde_json::json!({
        "advice": eval.advice,
        "world": eval.world,
        "obstacles": eval.world.discs(),
        "summary": summarise(&eval.runs),
        "runs": metrics,
    });
    std::fs::write(out.join("results.json"), serde_json::to_string_pretty(&json).map_err(std::io::Error::other)?)?;
    let mut csv = String::from(
        "scenario,method,gaze,arrived,final_distance_m,closest_pass_m,side,speed_last_metre,max_speed_last_metre,heading_reversals,path_length_m,time_s,plan_ms\n",
    );
    for m in &metrics {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.3},{:.3},{},{:.3},{:.3},{},{:.3},{:.2},{:.1}",
            m.scenario,
            m.method,
            u8::from(m.gaze),
            m.arrived,
            m.final_distance_m,
            m.closest_pass_m,
            m.side.name(),
            m.speed_last_metre,
            m.max_speed_last_metre,
            m.heading_reversals,
            m.path_length_m,
            m.time_s,
            m.plan_ms
        );
    }
    std::fs::write(out.join("runs.csv"), csv)?;
    if plots {
        for gaze in [true, false] {
            let tag = if gaze { "gaze" } else { "nogaze" };
            std::fs::write(out.join(format!("trajectories-{tag}.svg")), trajectory_plot(eval, gaze))?;
            let r = &eval.rewards[usize::from(gaze)];
            std::fs::write(
                out.join(format!("reward-lfd-{tag}.svg")),
                reward_plot(&r.lfd, &format!("LfD reward, {tag}")),
            )?;
            if let Some(kd) = &r.kd {
                std::fs::write(
                    out.join(format!("reward-kd-{tag}.svg")),
                    reward_plot(kd, &format!("KD reward, {tag}")),
                )?;
            }
            std::fs::write(
                out.join(format!("reward-hybrid-{tag}.svg")),
                reward_plot(&r.hybrid, &format!("hybrid reward R_T, {tag}")),
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_are_classified_by_bearing() {
        assert_eq!(Side::of(0.2), Side::Front);
        assert_eq!(Side::of(-1.6), Side::Side);
        assert_eq!(Side::of(3.0), Side::Back);
    }

    #[test]
    fn the_baseline_arrives_straight_and_fast() {
        let s = &scenarios()[0];
        let run = simulate(Method::Baseline, None, s, &ApproachConfig::default(), World::Open);
        let m = &run.metrics;
        assert!(m.arrived, "{m:?}");
        assert!(m.final_distance_m <= 0.6 && m.closest_pass_m >= 0.5, "{m:?}");
        assert_eq!(m.side, Side::Front);
        assert!(m.speed_last_metre > 0.3, "the baseline does not slow down: {m:?}");
        assert!((m.path_length_m - 4.45).abs() < 0.2, "{m:?}");
    }
}
