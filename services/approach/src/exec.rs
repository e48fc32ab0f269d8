//! From a reward to motion: the approach problem for FMT*, the speed profile, and the path
//! follower that turns the plan into expiring velocity commands.
//!
//! Planning happens in the person's frame (where the reward lives); collision checks map each
//! pose back to the map frame and ask the occupancy grid. The goal region is every pose within
//! [`ApproachConfig::stop_distance_m`] of the person (and outside its keep-out disc) that faces
//! them, so the reward — not a fixed goal pose — decides where the robot ends: in front, at a
//! side.

use std::f64::consts::PI;

use socrates_proto::{Pose2D, Twist2D};

use crate::fmt::{self, Bounds, FmtConfig, FmtError, Metric, Problem, Se2};
use crate::grid::wrap;
use crate::reward::ApproachReward;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachConfig {
    /// Done when the robot's centre is this close to the person's, metres (paper: 0.6).
    pub stop_distance_m: f64,
    /// Nothing plans or drives closer than this to the person's centre, metres.
    pub keep_out_m: f64,
    /// Away from the goal, paths keep this far from the person's centre, metres.
    pub passing_clearance_m: f64,
    /// Radius around the goal pose inside which only `keep_out_m` applies, metres.
    pub funnel_m: f64,
    /// "Facing the person": heading within this of the bearing to them, radians.
    pub facing_tolerance: f64,
    /// ζ of the paper's cost.
    pub zeta: f64,
    pub fmt: FmtConfig,
    /// Sampling box margin around the robot and the person, metres.
    pub margin_m: f64,
    /// Acceleration limit of the speed profile, m/s².
    pub accel: f64,
    /// Speed of the baseline's straight drive, m/s.
    pub baseline_speed: f64,
    pub lookahead_m: f64,
    pub max_omega: f64,
    pub k_heading: f64,
    /// Re-plan when the person has moved more than this, metres.
    pub replan_on_move_m: f64,
}

impl Default for ApproachConfig {
    fn default() -> Self {
        Self {
            stop_distance_m: 0.6,
            // Robot radius 0.3 m + a person's 0.25 m: touching.
            keep_out_m: 0.55,
            passing_clearance_m: 1.0,
            funnel_m: 0.7,
            facing_tolerance: 0.35,
            zeta: 1.5,
            fmt: FmtConfig { samples: 2500, ..FmtConfig::default() },
            margin_m: 1.5,
            accel: 0.4,
            baseline_speed: 0.6,
            lookahead_m: 0.35,
            max_omega: 1.0,
            k_heading: 1.5,
            replan_on_move_m: 0.4,
        }
    }
}

/// `p` (map frame) in the frame of `person` (origin at the person, +x where they face).
pub fn to_person_frame(person: Pose2D, p: Pose2D) -> Se2 {
    let (x, y, theta) = crate::grid::person_frame(person, p);
    Se2::new(x, y, theta)
}

/// The inverse of [`to_person_frame`].
pub fn to_map_frame(person: Pose2D, q: Se2) -> Pose2D {
    let (s, c) = person.theta.sin_cos();
    Pose2D::new(person.x + c * q.x - s * q.y, person.y + s * q.x + c * q.y, wrap(q.theta + person.theta))
}

/// Heading error from facing the person, for a pose in the person's frame.
pub fn facing_error(q: &Se2) -> f64 {
    wrap((-q.y).atan2(-q.x) - q.theta).abs()
}

/// The approach as an FMT* problem. `free(x, y)` answers for the robot's disc in the map frame.
pub struct ApproachProblem<'a, F: Fn(f64, f64) -> bool> {
    pub person: Pose2D,
    /// Where to end, person frame; `None`: anywhere on the ring facing the person.
    pub goal: Option<Se2>,
    pub reward: Option<&'a ApproachReward>,
    pub free: F,
    pub config: ApproachConfig,
    pub metric: Metric,
}

impl<F: Fn(f64, f64) -> bool> std::fmt::Debug for ApproachProblem<'_, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ApproachProblem")
            .field("person", &self.person)
            .field("rewarded", &self.reward.is_some())
            .finish()
    }
}

impl<F: Fn(f64, f64) -> bool> ApproachProblem<'_, F> {
    fn position_free(&self, x: f64, y: f64) -> bool {
        // Personal space: pass the person no closer than `passing_clearance_m`, except in the
        // funnel around the goal where the approach ends.
        let near_goal = self.goal.is_some_and(|g| (x - g.x).hypot(y - g.y) <= self.config.funnel_m);
        let clearance =
            if near_goal || self.goal.is_none() { self.config.keep_out_m } else { self.config.passing_clearance_m };
        if x.hypot(y) < clearance {
            return false;
        }
        let p = to_map_frame(self.person, Se2::new(x, y, 0.0));
        (self.free)(p.x, p.y)
    }
}

impl<F: Fn(f64, f64) -> bool> Problem for ApproachProblem<'_, F> {
    fn valid(&self, q: &Se2) -> bool {
        self.position_free(q.x, q.y)
    }
    fn motion_valid(&self, a: &Se2, b: &Se2) -> bool {
        fmt::segment_free(a, b, 0.05, |x, y| self.position_free(x, y))
    }
    fn cost(&self, a: &Se2, b: &Se2) -> f64 {
        let d = self.metric.distance(a, b);
        match self.reward {
            // c_m = ζ (1 − R_T(x₂)) · d(x₁, x₂), as the paper prints it.
            Some(r) => self.config.zeta * (1.0 - r.value(b.x, b.y, b.theta)).max(0.0) * d,
            None => d,
        }
    }
    fn is_goal(&self, q: &Se2) -> bool {
        let r = q.x.hypot(q.y);
        let on_ring = r <= self.config.stop_distance_m
            && r >= self.config.keep_out_m
            && facing_error(q) <= self.config.facing_tolerance;
        on_ring && self.goal.is_none_or(|g| (q.x - g.x).hypot(q.y - g.y) <= GOAL_TOLERANCE_M)
    }
    fn goal_samples(&self) -> Vec<Se2> {
        match self.goal {
            Some(g) => vec![g],
            None => ring(&self.config),
        }
    }
}

/// How far from the chosen goal pose still counts as there, metres.
const GOAL_TOLERANCE_M: f64 = 0.15;

/// Poses on the ring within reach, facing the person (person frame).
fn ring(config: &ApproachConfig) -> Vec<Se2> {
    let r = (config.stop_distance_m + config.keep_out_m) / 2.0;
    (0..48)
        .map(|i| {
            let a = -PI + 2.0 * PI * i as f64 / 48.0;
            Se2::new(r * a.cos(), r * a.sin(), wrap(a + PI))
        })
        .collect()
}

/// The best-rewarded free pose on the ring; of poses within 2 % of the best (the two sides of
/// a symmetric reward), the nearest to `start`.
pub fn choose_goal(
    reward: &ApproachReward,
    start: &Se2,
    valid: impl Fn(&Se2) -> bool,
    config: &ApproachConfig,
) -> Option<Se2> {
    let candidates: Vec<(Se2, f64)> =
        ring(config).into_iter().filter(|q| valid(q)).map(|q| (q, reward.value(q.x, q.y, q.theta))).collect();
    let best = candidates.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
    let lo = candidates.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    let cut = best - 0.02 * (best - lo);
    candidates.into_iter().filter(|c| c.1 >= cut).map(|c| c.0).min_by(|a, b| {
        let d = |q: &Se2| (q.x - start.x).hypot(q.y - start.y);
        d(a).partial_cmp(&d(b)).unwrap_or(std::cmp::Ordering::Equal)
    })
}

/// A planned approach in the map frame: poses and the speed to drive at each.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub poses: Vec<Pose2D>,
    /// m/s, one per pose; the last is 0.
    pub speeds: Vec<f64>,
    /// FMT*'s cost (the metric length for the baseline).
    pub cost: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ApproachError {
    #[error("pose is not finite")]
    NotFinite,
    #[error("the robot is already within reach")]
    AlreadyThere,
    #[error("planning failed: {0}")]
    Plan(#[from] FmtError),
}

/// Densifies a path of poses to about `step` metres, interpolating headings the short way.
fn densify(path: &[Pose2D], step: f64) -> Vec<Pose2D> {
    let mut out = Vec::new();
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((b.x - a.x).hypot(b.y - a.y) / step).ceil().max(1.0) as usize;
        let dtheta = wrap(b.theta - a.theta);
        for k in 0..n {
            let t = k as f64 / n as f64;
            out.push(Pose2D::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), wrap(a.theta + t * dtheta)));
        }
    }
    if let Some(&last) = path.last() {
        out.push(last);
    }
    out
}

/// Limits speed changes to `accel` along the path, from `v0` at the start to 0 at the end.
fn limit_acceleration(poses: &[Pose2D], speeds: &mut [f64], v0: f64, accel: f64) {
    let n = speeds.len();
    if n == 0 {
        return;
    }
    let ds: Vec<f64> = poses.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).collect();
    speeds[0] = speeds[0].min(v0.max(0.05));
    for i in 1..n {
        speeds[i] = speeds[i].min((speeds[i - 1].powi(2) + 2.0 * accel * ds[i - 1]).sqrt());
    }
    speeds[n - 1] = 0.0;
    for i in (0..n - 1).rev() {
        speeds[i] = speeds[i].min((speeds[i + 1].powi(2) + 2.0 * accel * ds[i]).sqrt());
    }
}

/// FMT* in the box around the start and the person (`margin_m` beyond both), widened twice
/// (2x, then 4x the margin, with samples for the same density up to 4x) when no path fits: a
/// wall between the robot and the person needs a detour wider than the margin.
fn plan_widening<P: fmt::Problem>(problem: &P, start: Se2, config: &ApproachConfig) -> Result<fmt::Plan, FmtError> {
    let bounds = |margin: f64| Bounds {
        x: (start.x.min(0.0) - margin, start.x.max(0.0) + margin),
        y: (start.y.min(0.0) - margin, start.y.max(0.0) + margin),
    };
    let area = |b: &Bounds| (b.x.1 - b.x.0) * (b.y.1 - b.y.0);
    let first = bounds(config.margin_m);
    let mut result = fmt::plan(problem, start, first, &config.fmt);
    for widen in [2.0, 4.0] {
        if !matches!(result, Err(FmtError::NoPath { .. })) {
            break;
        }
        let wider = bounds(config.margin_m * widen);
        let density = (area(&wider) / area(&first)).min(4.0);
        let fmt = FmtConfig { samples: (config.fmt.samples as f64 * density).round() as usize, ..config.fmt };
        result = fmt::plan(problem, start, wider, &fmt);
    }
    result
}

/// The cost of the straight edge `a` → `b`, integrated in steps of about 0.25 m (headings
/// interpolated the short way): an edge's cost read at its end alone would let a long shortcut
/// borrow the goal's reward for states far from it.
fn integrated_cost<P: fmt::Problem>(problem: &P, a: &Se2, b: &Se2) -> f64 {
    let n = ((b.x - a.x).hypot(b.y - a.y) / 0.25).ceil().max(1.0) as usize;
    let dtheta = wrap(b.theta - a.theta);
    let at = |k: usize| {
        let t = k as f64 / n as f64;
        Se2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), wrap(a.theta + t * dtheta))
    };
    (0..n).map(|k| problem.cost(&at(k), &at(k + 1))).sum()
}

/// Cost-aware shortcutting (OMPL's `PathSimplifier::shortcutPath`, made deterministic): from
/// each pose, jump to the farthest later pose whose straight edge is free and costs no more
/// than the stretch of path it replaces. FMT*'s paths zigzag between random samples; a
/// robot that follows the zigzag turns left and right by turns near a person.
fn shortcut<P: fmt::Problem>(problem: &P, path: &[Se2]) -> Vec<Se2> {
    if path.len() < 3 {
        return path.to_vec();
    }
    // prefix[k]: the path's integrated cost from its start to pose k.
    let mut prefix = vec![0.0];
    for w in path.windows(2) {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + integrated_cost(problem, &w[0], &w[1]));
    }
    let mut out = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let next = (i + 2..path.len())
            .rev()
            .find(|&j| {
                problem.motion_valid(&path[i], &path[j])
                    && integrated_cost(problem, &path[i], &path[j]) <= prefix[j] - prefix[i] + 1e-9
            })
            .unwrap_or(i + 1);
        out.push(path[next]);
        i = next;
    }
    out
}

/// Plans an approach from `robot` to `person` (both map frame). `reward` is `None` for the
/// baseline (straight position control). `speed` is the robot's current speed.
pub fn plan_approach(
    robot: Pose2D,
    speed: f64,
    person: Pose2D,
    reward: Option<&ApproachReward>,
    free: impl Fn(f64, f64) -> bool,
    config: &ApproachConfig,
) -> Result<Trajectory, ApproachError> {
    if !robot.is_finite() || !person.is_finite() {
        return Err(ApproachError::NotFinite);
    }
    let start = to_person_frame(person, robot);
    let mut problem = ApproachProblem { person, goal: None, reward, free, config: *config, metric: config.fmt.metric };
    if start.x.hypot(start.y) <= config.stop_distance_m && problem.is_goal(&start) {
        return Err(ApproachError::AlreadyThere);
    }
    let Some(reward) = reward else {
        // Baseline: straight at the person, stopping short, facing them; when something stands
        // on that line, the shortest collision-free path to the same pose (FMT* on length).
        let r = (config.stop_distance_m + config.keep_out_m) / 2.0;
        let bearing = start.y.atan2(start.x);
        let end = Se2::new(r * bearing.cos(), r * bearing.sin(), wrap(bearing + PI));
        let first = Se2::new(start.x, start.y, wrap(bearing + PI));
        let (path, cost) = if problem.motion_valid(&first, &end) {
            (vec![robot, to_map_frame(person, first), to_map_frame(person, end)], start.x.hypot(start.y) - r)
        } else {
            problem.goal = Some(end);
            let plan = plan_widening(&problem, start, config)?;
            (plan.path.iter().map(|q| to_map_frame(person, *q)).collect(), plan.cost)
        };
        let poses = densify(&path, 0.1);
        let mut speeds = vec![config.baseline_speed; poses.len()];
        limit_acceleration(&poses, &mut speeds, speed, config.accel);
        return Ok(Trajectory { poses, speeds, cost });
    };
    problem.goal = Some(choose_goal(reward, &start, |q| problem.valid(q), config).ok_or(FmtError::NoGoal)?);
    let plan = plan_widening(&problem, start, config)?;
    let path: Vec<Pose2D> = shortcut(&problem, &plan.path).iter().map(|q| to_map_frame(person, *q)).collect();
    let poses = densify(&path, 0.1);
    let mut speeds: Vec<f64> = poses
        .iter()
        .map(|p| {
            let q = to_person_frame(person, *p);
            reward.speed(q.x, q.y, q.theta)
        })
        .collect();
    limit_acceleration(&poses, &mut speeds, speed, config.accel);
    Ok(Trajectory { poses, speeds, cost: plan.cost })
}

/// One follower decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Body-frame command.
    pub twist: Twist2D,
    /// Within reach and facing the person.
    pub arrived: bool,
    /// The path ran out before arriving (the person moved, or tracking lagged): re-plan.
    pub replan: bool,
}

/// Follows a [`Trajectory`] with a holonomic base: velocity toward a look-ahead point at the
/// planned speed, heading toward the planned heading there.
#[derive(Debug, Clone)]
pub struct Follower {
    trajectory: Trajectory,
    config: ApproachConfig,
    index: usize,
}

impl Follower {
    pub fn new(trajectory: Trajectory, config: ApproachConfig) -> Self {
        Self { trajectory, config, index: 0 }
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The next command toward the person. `free` is the planner's own "the footprint fits
    /// here": the look-ahead point moves along the path only while the straight line to it
    /// stays free, so cutting a corner of the path never cuts into what the path goes round.
    pub fn step(&mut self, robot: Pose2D, person: Pose2D, free: impl Fn(f64, f64) -> bool) -> Step {
        let stop = Step { twist: Twist2D::ZERO, arrived: false, replan: false };
        let q = to_person_frame(person, robot);
        let d = q.x.hypot(q.y);
        let facing = facing_error(&q);
        // Within reach and facing the person, at the end of the plan: passing through reach on
        // the way round to a side does not count.
        let end = self.trajectory.poses.last().copied().unwrap_or(robot);
        let near_end = (end.x - robot.x).hypot(end.y - robot.y) <= 0.3;
        if d <= self.config.stop_distance_m && facing <= self.config.facing_tolerance && near_end {
            return Step { arrived: true, ..stop };
        }
        if d <= self.config.stop_distance_m + 0.05 && facing > self.config.facing_tolerance {
            // Close enough: only turn to face the person.
            let wanted = wrap((person.y - robot.y).atan2(person.x - robot.x) - robot.theta);
            let omega = (self.config.k_heading * wanted).clamp(-self.config.max_omega, self.config.max_omega);
            return Step { twist: Twist2D { vx: 0.0, vy: 0.0, omega }, ..stop };
        }
        let poses = &self.trajectory.poses;
        // Advance along the path (never backwards) to the closest pose within a window.
        let window = (self.index + 30).min(poses.len());
        let dist = |p: &Pose2D| (p.x - robot.x).hypot(p.y - robot.y);
        if let Some((i, _)) = (self.index..window)
            .map(|i| (i, dist(&poses[i])))
            .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(std::cmp::Ordering::Equal))
        {
            self.index = i;
        }
        let last = poses.len().saturating_sub(1);
        if self.index >= last && dist(&poses[last]) < 0.1 {
            return Step { replan: true, ..stop };
        }
        let mut target = self.index;
        let here = Se2::new(robot.x, robot.y, robot.theta);
        if free(robot.x, robot.y) {
            let reachable = |p: &Pose2D| fmt::segment_free(&here, &Se2::new(p.x, p.y, p.theta), 0.05, &free);
            while target < last && dist(&poses[target]) < self.config.lookahead_m && reachable(&poses[target + 1]) {
                target += 1;
            }
        } else {
            // Closer to something than the planner allows (a start beside a wall, or a corner
            // cut): steer for the next pose of the path, which is free, without looking ahead.
            target = (target + 1).min(last);
        }
        let goal = poses[target];
        // The profile ends at 0; creep over the last centimetres instead of stalling short.
        let speed = self.trajectory.speeds[self.index].max(0.08);
        let (dx, dy) = (goal.x - robot.x, goal.y - robot.y);
        let len = dx.hypot(dy).max(1e-9);
        let v = speed.min(len / 0.3);
        let (wx, wy) = (v * dx / len, v * dy / len);
        // Never move inward past the keep-out disc, whatever the path says.
        let (rx, ry) = (robot.x - person.x, robot.y - person.y);
        let (wx, wy) = if d <= self.config.keep_out_m + 0.03 {
            let (nx, ny) = (rx / d.max(1e-9), ry / d.max(1e-9));
            let inward = -(wx * nx + wy * ny);
            if inward > 0.0 {
                (wx + inward * nx, wy + inward * ny)
            } else {
                (wx, wy)
            }
        } else {
            (wx, wy)
        };
        let (s, c) = robot.theta.sin_cos();
        let omega = (self.config.k_heading * wrap(goal.theta - robot.theta))
            .clamp(-self.config.max_omega, self.config.max_omega);
        Step { twist: Twist2D { vx: c * wx + s * wy, vy: -s * wx + c * wy, omega }, ..stop }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip() {
        let person = Pose2D::new(2.0, -1.0, 0.7);
        let p = Pose2D::new(-0.5, 3.0, -2.0);
        let q = to_person_frame(person, p);
        let back = to_map_frame(person, q);
        assert!(
            (back.x - p.x).abs() < 1e-12 && (back.y - p.y).abs() < 1e-12 && wrap(back.theta - p.theta).abs() < 1e-12
        );
        // One metre in front of the person, facing them.
        let front = to_map_frame(person, Se2::new(1.0, 0.0, PI));
        assert!((front.x - (2.0 + 0.7f64.cos())).abs() < 1e-12);
        assert!(facing_error(&Se2::new(1.0, 0.0, PI)) < 1e-12);
    }

    /// A zigzag path across open floor collapses to the straight line; round a wall it keeps
    /// the corner; and no shortcut costs more than the stretch it replaces.
    #[test]
    fn shortcutting_straightens_zigzags_keeps_corners_and_never_costs_more() {
        let person = Pose2D::new(0.0, 0.0, 0.0);
        let zigzag: Vec<Se2> = (0..=8)
            .map(|k| Se2::new(5.0 - 0.5 * k as f64, if k % 2 == 1 { 0.2 } else { -0.2 }, PI))
            .chain([Se2::new(0.575, 0.0, PI)])
            .collect();
        let problem = |free: fn(f64, f64) -> bool| ApproachProblem {
            person,
            goal: Some(Se2::new(0.575, 0.0, PI)),
            reward: None,
            free,
            config: ApproachConfig::default(),
            metric: ApproachConfig::default().fmt.metric,
        };
        let cost = |p: &dyn Fn(&Se2, &Se2) -> f64, path: &[Se2]| path.windows(2).map(|w| p(&w[0], &w[1])).sum::<f64>();
        let open = problem(|_, _| true);
        let straight = shortcut(&open, &zigzag);
        assert_eq!(straight, vec![zigzag[0], *zigzag.last().unwrap()]);
        let c = |a: &Se2, b: &Se2| integrated_cost(&open, a, b);
        assert!(cost(&c, &straight) <= cost(&c, &zigzag));
        // A wall across y = 0 between x = 2.9 and 3.1 (a gap above y = 1): the path round it
        // keeps its corner.
        let walled = problem(|x, y| !((2.9..3.1).contains(&x) && y < 1.0));
        let round = [Se2::new(5.0, 0.0, PI), Se2::new(3.0, 1.4, PI), Se2::new(2.5, 1.2, PI), Se2::new(0.575, 0.0, PI)];
        let kept = shortcut(&walled, &round);
        assert!(kept.contains(&round[1]), "{kept:?}");
        assert!(kept.windows(2).all(|w| walled.motion_valid(&w[0], &w[1])), "{kept:?}");
    }

    #[test]
    fn the_baseline_drives_straight_and_stops_facing_the_person() {
        let cfg = ApproachConfig::default();
        let person = Pose2D::new(0.0, 0.0, 0.0);
        let t = plan_approach(Pose2D::new(4.0, 3.0, 0.0), 0.0, person, None, |_, _| true, &cfg).unwrap();
        let end = *t.poses.last().unwrap();
        let d = end.x.hypot(end.y);
        assert!(d <= cfg.stop_distance_m && d >= cfg.keep_out_m, "{d}");
        assert!(facing_error(&to_person_frame(person, end)) < 1e-9);
        assert_eq!(*t.speeds.last().unwrap(), 0.0);
        assert!(t.speeds.iter().all(|&v| v <= cfg.baseline_speed + 1e-12));
        // A box on the line: the baseline goes round it to the same end pose.
        let boxed = |x: f64, y: f64| !((1.6..2.4).contains(&x) && (-0.5..0.5).contains(&y));
        let round = plan_approach(Pose2D::new(4.0, 0.0, 0.0), 0.0, person, None, boxed, &cfg).unwrap();
        assert!(round.poses.iter().all(|p| boxed(p.x, p.y)), "the path avoids the box");
        let end = *round.poses.last().unwrap();
        assert!((end.x - 0.575).abs() < 0.15 && end.y.abs() < 0.15, "same end pose: {end:?}");
        // A wall across the whole room: no path, a typed error.
        let wall = plan_approach(Pose2D::new(4.0, 0.0, 0.0), 0.0, person, None, |x, _| !(1.9..2.1).contains(&x), &cfg);
        assert!(matches!(wall, Err(ApproachError::Plan(FmtError::NoPath { .. }))), "{wall:?}");
        let nan = plan_approach(Pose2D::new(f64::NAN, 0.0, 0.0), 0.0, person, None, |_, _| true, &cfg);
        assert_eq!(nan, Err(ApproachError::NotFinite));
        let there = plan_approach(Pose2D::new(0.55, 0.0, PI), 0.0, person, None, |_, _| true, &cfg);
        assert_eq!(there, Err(ApproachError::AlreadyThere));
    }

    #[test]
    fn the_speed_profile_respects_the_acceleration_limit_and_stops() {
        let poses: Vec<Pose2D> = (0..50).map(|i| Pose2D::new(i as f64 * 0.1, 0.0, 0.0)).collect();
        let mut speeds = vec![0.65; 50];
        limit_acceleration(&poses, &mut speeds, 0.0, 0.4);
        assert_eq!(speeds[49], 0.0);
        for w in speeds.windows(2) {
            assert!((w[1] * w[1] - w[0] * w[0]).abs() <= 2.0 * 0.4 * 0.1 + 1e-9);
        }
    }
}
