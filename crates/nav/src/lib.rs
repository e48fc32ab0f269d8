//! Navigation: plan on the occupancy grid, follow the plan with expiring velocity commands.
//!
//! [`PathFollower`] is a pure function of pose and path (a pure-pursuit variant for a
//! holonomic base that turns to face where it goes), so it is tested without a network.
//! [`Navigator`] wraps it for services: it reads [`RobotState`], publishes
//! [`VelocityCommand`]s at 10 Hz with a 300 ms time-to-live, re-plans when stuck, and stops on
//! E-stop, cancellation or timeout. If the navigator dies, the robot's deadman stops the robot.

use std::time::Duration;

use socrates_map::{path_length, AnnotatedMap, GridPlanner, PlanError, ROBOT_RADIUS_M};
use socrates_proto::{CommandSource, Keys, LaserScan, Pose2D, RobotState, Twist2D, VelocityCommand};
use socrates_runtime::{CancellationToken, Latest, Node, Publisher, RuntimeError};

/// Follower gains and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerConfig {
    /// Look-ahead distance along the path, metres.
    pub lookahead_m: f64,
    /// Cruise speed, m/s.
    pub max_speed: f64,
    /// Turn rate limit, rad/s.
    pub max_omega: f64,
    /// Heading gain, 1/s.
    pub k_heading: f64,
    /// Goal reached within this distance, metres.
    pub tolerance_m: f64,
}

impl Default for FollowerConfig {
    fn default() -> Self {
        Self { lookahead_m: 0.6, max_speed: 0.6, max_omega: 1.2, k_heading: 2.0, tolerance_m: 0.2 }
    }
}

/// One follower decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowStep {
    pub twist: Twist2D,
    pub done: bool,
    /// Path left to the goal, metres.
    pub remaining_m: f64,
}

/// Pure-pursuit path following for a holonomic base.
#[derive(Debug, Clone)]
pub struct PathFollower {
    path: Vec<(f64, f64)>,
    config: FollowerConfig,
    /// Index of the segment the robot is on.
    segment: usize,
}

fn wrap(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    t - std::f64::consts::PI
}

impl PathFollower {
    pub fn new(path: Vec<(f64, f64)>, config: FollowerConfig) -> Self {
        Self { path, config, segment: 0 }
    }

    pub fn path(&self) -> &[(f64, f64)] {
        &self.path
    }

    /// The command for the robot at `pose`.
    pub fn step(&mut self, pose: Pose2D) -> FollowStep {
        let Some(&goal) = self.path.last() else {
            return FollowStep { twist: Twist2D::ZERO, done: true, remaining_m: 0.0 };
        };
        let to_goal = (goal.0 - pose.x).hypot(goal.1 - pose.y);
        if to_goal < self.config.tolerance_m {
            return FollowStep { twist: Twist2D::ZERO, done: true, remaining_m: 0.0 };
        }
        // Advance the segment index past segments whose end is closer than the projection.
        while self.segment + 1 < self.path.len() - 1 {
            let (a, b) = (self.path[self.segment], self.path[self.segment + 1]);
            if project(a, b, (pose.x, pose.y)).1 >= 1.0 {
                self.segment += 1;
            } else {
                break;
            }
        }
        let target = self.lookahead_point((pose.x, pose.y));
        let remaining = self.remaining((pose.x, pose.y));
        let bearing = (target.1 - pose.y).atan2(target.0 - pose.x);
        let err = wrap(bearing - pose.theta);
        let c = &self.config;
        let omega = (c.k_heading * err).clamp(-c.max_omega, c.max_omega);
        // Slow down for the goal and for sharp turns; turn in place beyond 60°.
        let speed = c.max_speed.min(0.3 + remaining * 0.6).min(remaining * 1.5 + 0.05);
        let align = if err.abs() > std::f64::consts::FRAC_PI_3 { 0.0 } else { err.cos() };
        let v = speed * align;
        // Holonomic: a small sideways component removes lateral error without weaving.
        let twist = Twist2D { vx: v * err.cos(), vy: (v * err.sin()).clamp(-0.2, 0.2), omega };
        FollowStep { twist, done: false, remaining_m: remaining }
    }

    fn lookahead_point(&self, p: (f64, f64)) -> (f64, f64) {
        let mut budget = self.config.lookahead_m;
        // On the first segment head for its end: when the robot starts inside an obstacle's
        // inflation, the planner's first waypoint is the way out, and cutting the corner
        // towards a later point would push into the obstacle.
        if self.segment == 0 && self.path.len() > 2 {
            let first = self.path[1];
            if (first.0 - p.0).hypot(first.1 - p.1) < budget {
                return first;
            }
        }
        let (a, b) = (self.path[self.segment], self.path[(self.segment + 1).min(self.path.len() - 1)]);
        let (_, t) = project(a, b, p);
        let mut start = lerp(a, b, t.clamp(0.0, 1.0));
        for i in self.segment..self.path.len().saturating_sub(1) {
            let end = self.path[i + 1];
            let len = (end.0 - start.0).hypot(end.1 - start.1);
            if len >= budget {
                return lerp(start, end, budget / len.max(1e-9));
            }
            budget -= len;
            start = end;
        }
        *self.path.last().unwrap_or(&p)
    }

    fn remaining(&self, p: (f64, f64)) -> f64 {
        let (a, b) = (self.path[self.segment], self.path[(self.segment + 1).min(self.path.len() - 1)]);
        let (_, t) = project(a, b, p);
        let here = lerp(a, b, t.clamp(0.0, 1.0));
        let mut rest = vec![here];
        rest.extend_from_slice(&self.path[(self.segment + 1).min(self.path.len() - 1)..]);
        path_length(&rest) + (here.0 - p.0).hypot(here.1 - p.1)
    }
}

fn lerp(a: (f64, f64), b: (f64, f64), t: f64) -> (f64, f64) {
    (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t)
}

/// Projection of `p` on segment `ab`: (distance, parameter t).
fn project(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> (f64, f64) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    if len2 < 1e-12 {
        return ((p.0 - a.0).hypot(p.1 - a.1), 1.0);
    }
    let t = ((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2;
    let q = lerp(a, b, t.clamp(0.0, 1.0));
    ((p.0 - q.0).hypot(p.1 - q.1), t)
}

/// How a navigation ended.
#[derive(Debug, Clone, PartialEq)]
pub struct NavOutcome {
    pub final_pose: Pose2D,
    /// Length of the (last) planned path, metres.
    pub planned_m: f64,
    pub replans: u32,
}

/// Why a navigation failed.
#[derive(Debug, thiserror::Error)]
pub enum NavError {
    #[error("no robot state received within {0:?}: is the robot service running?")]
    NoRobotState(Duration),
    #[error("goal unreachable: {0}")]
    Unreachable(#[from] PlanError),
    #[error("the robot is E-stopped")]
    EStopped,
    #[error("navigation cancelled")]
    Cancelled,
    #[error("did not reach the goal within {0:?}")]
    Timeout(Duration),
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
}

/// Drives the robot to goals on a map.
#[derive(Debug)]
pub struct Navigator {
    state: Latest<RobotState>,
    scan: Latest<LaserScan>,
    cmd: Publisher<VelocityCommand>,
    map: std::sync::Arc<AnnotatedMap>,
    pub follower: FollowerConfig,
    /// Inflation used for planning (robot radius plus a margin).
    pub plan_radius_m: f64,
}

/// Inflation radius for planning: the robot disc plus 5 cm, so plans never graze walls.
pub const PLAN_RADIUS_M: f64 = ROBOT_RADIUS_M + 0.05;

/// Laser returns nearer than this are added to the planning grid.
pub const SCAN_OBSTACLE_RANGE_M: f64 = 4.0;

/// Laser returns within [`SCAN_OBSTACLE_RANGE_M`], as world points.
pub fn scan_points(scan: &LaserScan) -> Vec<(f64, f64)> {
    let p = scan.pose;
    scan.ranges
        .iter()
        .enumerate()
        .filter(|(_, &r)| f64::from(r) < scan.range_max.min(SCAN_OBSTACLE_RANGE_M) && r > 0.05)
        .map(|(i, &r)| {
            let a = p.theta + scan.angle_min + i as f64 * scan.angle_increment;
            // A hair beyond the surface, so the marked cell is the obstacle's, not ours.
            let d = f64::from(r) + 0.03;
            (p.x + d * a.cos(), p.y + d * a.sin())
        })
        .collect()
}

/// Rate of velocity commands.
const CMD_PERIOD: Duration = Duration::from_millis(100);
/// Time-to-live of each command: three periods, within the robot's 300 ms deadman.
const CMD_TTL_MS: u32 = 300;

impl Navigator {
    pub async fn new(node: &Node, keys: &Keys, map: std::sync::Arc<AnnotatedMap>) -> Result<Self, NavError> {
        let state = node.latest::<RobotState>(keys.robot_state()).await?;
        let scan = node.latest::<LaserScan>(keys.scan()).await?;
        let cmd = node.publisher::<VelocityCommand>(keys.cmd_velocity()).await?;
        Ok(Self { state, scan, cmd, map, follower: FollowerConfig::default(), plan_radius_m: PLAN_RADIUS_M })
    }

    /// The latest robot state, waiting up to `timeout` for the first one.
    pub async fn robot_state(&mut self, timeout: Duration) -> Result<RobotState, NavError> {
        if let Some(s) = self.state.get() {
            return Ok(s.msg.clone());
        }
        match tokio::time::timeout(timeout, self.state.next()).await {
            Ok(Some(s)) => Ok(s.msg.clone()),
            _ => Err(NavError::NoRobotState(timeout)),
        }
    }

    /// The map plus the obstacles in the latest laser scan (people and anything else the map
    /// lacks, within [`SCAN_OBSTACLE_RANGE_M`]).
    fn planning_grid(&self) -> socrates_map::OccupancyGrid {
        let obstacles = self.scan.get().map(|s| scan_points(&s.msg)).unwrap_or_default();
        self.map.grid.with_obstacles(obstacles)
    }

    /// Plans from the robot's pose to `goal` on [`Self::planning_grid`]. A goal that an
    /// obstacle now covers moves to the nearest free point within half a metre.
    pub async fn plan_to(&mut self, goal: (f64, f64)) -> Result<Vec<(f64, f64)>, NavError> {
        let pose = self.robot_state(Duration::from_secs(5)).await?.pose;
        let grid = self.planning_grid();
        let planner = GridPlanner::new(&grid, self.plan_radius_m);
        let goal = if planner.fits(goal.0, goal.1) {
            goal
        } else {
            planner
                .nearest_free(goal.0, goal.1)
                .filter(|g| (g.0 - goal.0).hypot(g.1 - goal.1) < 0.5)
                .ok_or(PlanError::GoalBlocked(goal.0, goal.1))?
        };
        Ok(planner.plan((pose.x, pose.y), goal)?)
    }

    /// True when the path ahead of `pose` is still clear on the current planning grid.
    fn path_still_clear(&self, path: &[(f64, f64)], pose: Pose2D) -> bool {
        let grid = self.planning_grid();
        let planner = GridPlanner::new(&grid, self.plan_radius_m);
        // Only the next few metres matter: the scan sees no further.
        let mut ahead = vec![(pose.x, pose.y)];
        let nearest = path
            .iter()
            .enumerate()
            .min_by(|a, b| {
                let da = (a.1 .0 - pose.x).hypot(a.1 .1 - pose.y);
                let db = (b.1 .0 - pose.x).hypot(b.1 .1 - pose.y);
                da.total_cmp(&db)
            })
            .map_or(0, |(i, _)| i);
        ahead.extend(path.iter().skip(nearest + 1).take(4));
        ahead.windows(2).skip(1).all(|w| planner.segment_fits(w[0], w[1]))
    }

    /// Drives to `goal`, calling `on_step` with each pose (for logs and plots).
    pub async fn go_to(
        &mut self,
        goal: (f64, f64),
        timeout: Duration,
        shutdown: &CancellationToken,
        mut on_step: impl FnMut(&RobotState),
    ) -> Result<NavOutcome, NavError> {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut path = self.plan_to(goal).await?;
        let mut follower = PathFollower::new(path.clone(), self.follower);
        let mut replans = 0;
        let mut best_remaining = f64::INFINITY;
        let mut last_progress = tokio::time::Instant::now();
        let mut tick = tokio::time::interval(CMD_PERIOD);
        let mut last_check = tokio::time::Instant::now();
        loop {
            let state = self.next_tick(&mut tick, shutdown).await?;
            on_step(&state);
            let step = follower.step(state.pose);
            if step.done {
                self.stop().await;
                return Ok(NavOutcome { final_pose: state.pose, planned_m: path_length(&path), replans });
            }
            if tokio::time::Instant::now() > deadline {
                self.stop().await;
                return Err(NavError::Timeout(timeout));
            }
            let blocked = last_check.elapsed() >= Duration::from_secs(1) && {
                last_check = tokio::time::Instant::now();
                !self.path_still_clear(follower.path(), state.pose)
            };
            if blocked {
                // Something the map lacks (a person) stands on the path: go round it.
                replans += 1;
                tracing::debug!(replans, "path blocked by a scanned obstacle: re-planning");
                path = self.plan_to(goal).await?;
                follower = PathFollower::new(path.clone(), self.follower);
            } else if step.remaining_m < best_remaining - 0.05 {
                best_remaining = step.remaining_m;
                last_progress = tokio::time::Instant::now();
            } else if last_progress.elapsed() > Duration::from_secs(3) {
                // Stuck (bumped into a person or a corner): plan again from here.
                replans += 1;
                tracing::debug!(replans, "no progress for 3 s: re-planning");
                path = self.plan_to(goal).await?;
                follower = PathFollower::new(path.clone(), self.follower);
                best_remaining = f64::INFINITY;
                last_progress = tokio::time::Instant::now();
            }
            self.cmd.put(&VelocityCommand::new(CommandSource::Navigation, step.twist, CMD_TTL_MS)).await?;
        }
    }

    /// Waits for the next control tick and returns the robot's state then; stops the robot and
    /// errors when cancelled, and errors when the robot is E-stopped.
    async fn next_tick(
        &mut self,
        tick: &mut tokio::time::Interval,
        shutdown: &CancellationToken,
    ) -> Result<RobotState, NavError> {
        tokio::select! {
            _ = shutdown.cancelled() => {
                self.stop().await;
                return Err(NavError::Cancelled);
            }
            _ = tick.tick() => {}
        }
        let state = self.robot_state(Duration::from_secs(2)).await?;
        if state.estopped {
            return Err(NavError::EStopped);
        }
        Ok(state)
    }

    /// Turns in place to `heading` (map frame, radians), within 3°.
    pub async fn turn_to(
        &mut self,
        heading: f64,
        timeout: Duration,
        shutdown: &CancellationToken,
    ) -> Result<Pose2D, NavError> {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut tick = tokio::time::interval(CMD_PERIOD);
        loop {
            let state = self.next_tick(&mut tick, shutdown).await?;
            let err = wrap(heading - state.pose.theta);
            if err.abs() < 3f64.to_radians() {
                self.stop().await;
                return Ok(state.pose);
            }
            if tokio::time::Instant::now() > deadline {
                self.stop().await;
                return Err(NavError::Timeout(timeout));
            }
            // Proportional, capped below the safety gate's 1.5 rad/s; at least 0.15 rad/s so
            // the last degrees do not take forever.
            let omega = (1.5 * err).clamp(-1.2, 1.2);
            let omega = if omega.abs() < 0.15 { 0.15 * err.signum() } else { omega };
            self.cmd
                .put(&VelocityCommand::new(CommandSource::Navigation, Twist2D { vx: 0.0, vy: 0.0, omega }, CMD_TTL_MS))
                .await?;
        }
    }

    /// Sends one zero command (the deadman would stop the robot anyway; this is faster).
    pub async fn stop(&self) {
        if let Err(e) = self.cmd.put(&VelocityCommand::new(CommandSource::Navigation, Twist2D::ZERO, CMD_TTL_MS)).await
        {
            tracing::warn!("stop command failed: {e}");
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn simulate(path: Vec<(f64, f64)>, start: Pose2D) -> (Pose2D, usize) {
        let mut f = PathFollower::new(path, FollowerConfig::default());
        let mut p = start;
        for i in 0..2000 {
            let s = f.step(p);
            if s.done {
                return (p, i);
            }
            let dt = 0.1;
            let th = p.theta;
            p.x += (s.twist.vx * th.cos() - s.twist.vy * th.sin()) * dt;
            p.y += (s.twist.vx * th.sin() + s.twist.vy * th.cos()) * dt;
            p.theta = wrap(th + s.twist.omega * dt);
        }
        (p, usize::MAX)
    }

    #[test]
    fn follows_an_l_shaped_path_to_the_goal() {
        let (end, steps) =
            simulate(vec![(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)], Pose2D::new(0.0, 0.0, std::f64::consts::PI));
        assert!(steps < 2000, "never arrived, ended at {end:?}");
        assert!((end.x - 4.0).hypot(end.y - 3.0) < 0.2);
    }

    #[test]
    fn empty_or_reached_paths_are_done_with_zero_velocity() {
        let mut f = PathFollower::new(vec![], FollowerConfig::default());
        assert!(f.step(Pose2D::default()).done);
        let mut f = PathFollower::new(vec![(0.0, 0.0), (0.1, 0.0)], FollowerConfig::default());
        let s = f.step(Pose2D::default());
        assert!(s.done && s.twist == Twist2D::ZERO);
    }

    #[test]
    fn slows_down_near_the_goal() {
        let mut f = PathFollower::new(vec![(0.0, 0.0), (10.0, 0.0)], FollowerConfig::default());
        let far = f.step(Pose2D::new(1.0, 0.0, 0.0)).twist.vx;
        let near = f.step(Pose2D::new(9.7, 0.0, 0.0)).twist.vx;
        assert!(far > 0.55 && near < 0.5 && near > 0.0, "far {far} near {near}");
    }
}
