//! People who walk: a scenario person with a `route` follows it in straight legs at their
//! speed, stands `pause_s` at each waypoint, and gives way to the robot: a step that would come
//! within [`GIVE_WAY_M`] of it turns aside (45°, either side, or 90° away from it) where the
//! floor is free, and otherwise waits.

use socrates_map::{OccupancyGrid, Route, ROBOT_RADIUS_M, WALK_RADIUS_M};
use socrates_proto::Pose2D;

/// The clearance a walker keeps from the robot's centre.
pub const GIVE_WAY_M: f64 = ROBOT_RADIUS_M + socrates_map::PERSON_RADIUS_M + 0.1;

/// Longest single move of a walker, metres (under one 5 cm cell).
const SUBSTEP_M: f64 = 0.04;

/// A walker's progress along their route.
#[derive(Debug, Clone, PartialEq)]
pub struct Walk {
    /// The person's pose, then the waypoints.
    points: Vec<(f64, f64)>,
    /// The point being walked to.
    next: usize,
    /// +1 walking out, -1 walking back (a repeating route).
    direction: i8,
    speed: f64,
    pause_s: f64,
    repeat: bool,
    /// Seconds left standing at the last point reached.
    pausing: f64,
    done: bool,
    /// Seconds spent waiting for the robot, in all.
    pub waited_s: f64,
}

impl Walk {
    pub fn new(from: Pose2D, route: &Route) -> Self {
        let mut points = vec![(from.x, from.y)];
        points.extend(route.waypoints.iter().map(|&[x, y]| (x, y)));
        Self {
            points,
            next: 1,
            direction: 1,
            speed: route.speed_mps,
            pause_s: route.pause_s,
            repeat: route.repeat,
            pausing: 0.0,
            done: false,
            waited_s: 0.0,
        }
    }

    /// Whether the route has ended (a route that does not repeat, at its last waypoint).
    pub fn finished(&self) -> bool {
        self.done
    }

    /// Moves `pose` on by `dt` seconds, keeping clear of walls (`grid`) and of the robot at
    /// `robot`.
    pub fn advance(&mut self, pose: &mut Pose2D, dt: f64, grid: &OccupancyGrid, robot: (f64, f64)) {
        let mut left = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        while left > 1e-9 && !self.done {
            if self.pausing > 0.0 {
                let t = self.pausing.min(left);
                self.pausing -= t;
                left -= t;
                continue;
            }
            let Some(&(tx, ty)) = self.points.get(self.next) else {
                self.done = true;
                break;
            };
            let (dx, dy) = (tx - pose.x, ty - pose.y);
            let remaining = dx.hypot(dy);
            if remaining < 1e-6 {
                self.arrive();
                continue;
            }
            let h = (SUBSTEP_M / self.speed).min(left).min(remaining / self.speed);
            let step = self.speed * h;
            let heading = dy.atan2(dx);
            let clear = |x: f64, y: f64| {
                grid.disc_is_free(x, y, WALK_RADIUS_M) && (x - robot.0).hypot(y - robot.1) >= GIVE_WAY_M
            };
            // Straight on, else half-left or half-right; a step square to the way (to go round
            // the robot) only where it takes them further from it, so a walker boxed in stands
            // still instead of shuffling.
            let gap = (pose.x - robot.0).hypot(pose.y - robot.1);
            let turns = [0.0, 0.25, -0.25, 0.5, -0.5].map(|f: f64| f * std::f64::consts::PI);
            let moved = turns.iter().find_map(|&t| {
                let a = heading + t;
                let (x, y) = (pose.x + step * a.cos(), pose.y + step * a.sin());
                let away = t.abs() < 1.0 || (x - robot.0).hypot(y - robot.1) > gap;
                (away && clear(x, y)).then_some((x, y, a))
            });
            match moved {
                Some((x, y, a)) => *pose = Pose2D::new(x, y, a),
                // Boxed in by the robot: wait, facing where they were going.
                None => {
                    pose.theta = heading;
                    self.waited_s += h;
                }
            }
            left -= h;
            if moved.is_some_and(|(x, y, _)| (tx - x).hypot(ty - y) < 1e-6) {
                self.arrive();
            }
        }
    }

    fn arrive(&mut self) {
        self.pausing = self.pause_s;
        let last = self.points.len() - 1;
        let at_end = (self.direction > 0 && self.next == last) || (self.direction < 0 && self.next == 0);
        if at_end {
            if !self.repeat {
                self.done = true;
                return;
            }
            self.direction = -self.direction;
        }
        self.next = (self.next as i64 + i64::from(self.direction)).clamp(0, last as i64) as usize;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// A 10 x 10 m grid of 5 cm cells, free where `free(x, y)` of the cell's centre.
    fn grid_where(free: impl Fn(f64, f64) -> bool) -> OccupancyGrid {
        OccupancyGrid::from_predicate(200, 200, 0.05, (0.0, 0.0), free).unwrap()
    }

    fn open_floor() -> OccupancyGrid {
        grid_where(|_, _| true)
    }

    fn route(points: &[[f64; 2]], repeat: bool, pause_s: f64) -> Route {
        Route { waypoints: points.to_vec(), speed_mps: 1.0, pause_s, repeat }
    }

    #[test]
    fn a_walker_follows_the_legs_at_their_speed_pauses_and_stops_at_the_end() {
        let grid = open_floor();
        let mut pose = Pose2D::new(1.0, 1.0, 0.0);
        let mut walk = Walk::new(pose, &route(&[[4.0, 1.0], [4.0, 3.0]], false, 1.0));
        let far = (9.0, 9.0);
        walk.advance(&mut pose, 1.5, &grid, far);
        assert!((pose.x - 2.5).abs() < 1e-6 && (pose.y - 1.0).abs() < 1e-9, "{pose:?}");
        assert!(pose.theta.abs() < 1e-9, "facing the way they walk");
        // 1.5 s more to the corner, then 1 s standing there, then 0.5 s up the second leg.
        walk.advance(&mut pose, 3.0, &grid, far);
        assert!((pose.x - 4.0).abs() < 1e-6 && (pose.y - 1.5).abs() < 1e-6, "{pose:?}");
        walk.advance(&mut pose, 10.0, &grid, far);
        assert!((pose.x - 4.0).abs() < 1e-6 && (pose.y - 3.0).abs() < 1e-6, "{pose:?}");
        assert!(walk.finished());
    }

    #[test]
    fn a_repeating_route_walks_back_and_out_again() {
        let grid = open_floor();
        let mut pose = Pose2D::new(1.0, 1.0, 0.0);
        let mut walk = Walk::new(pose, &route(&[[3.0, 1.0]], true, 0.0));
        walk.advance(&mut pose, 3.0, &grid, (9.0, 9.0));
        assert!((pose.x - 2.0).abs() < 1e-6, "out 2 m and back 1 m: {pose:?}");
        walk.advance(&mut pose, 2.0, &grid, (9.0, 9.0));
        assert!((pose.x - 2.0).abs() < 1e-6, "back to the start and out again: {pose:?}");
        assert!(!walk.finished());
    }

    #[test]
    fn a_walker_turns_aside_for_the_robot_and_waits_when_boxed_in() {
        let grid = open_floor();
        // The robot stands on the route: the walker goes round it, never nearer than GIVE_WAY_M.
        let robot = (3.0, 1.5);
        let mut pose = Pose2D::new(1.0, 1.5, 0.0);
        let mut walk = Walk::new(pose, &route(&[[5.0, 1.5]], false, 0.0));
        for _ in 0..200 {
            walk.advance(&mut pose, 0.05, &grid, robot);
            assert!((pose.x - robot.0).hypot(pose.y - robot.1) >= GIVE_WAY_M - 1e-9, "{pose:?}");
        }
        assert!(walk.finished(), "round the robot to the end: {pose:?}");

        // In a corridor only a person wide, with the robot in it, they wait.
        let corridor = grid_where(|_, y| (1.3..1.7).contains(&y));
        let mut pose = Pose2D::new(1.0, 1.5, 0.0);
        let mut walk = Walk::new(pose, &route(&[[5.0, 1.5]], false, 0.0));
        walk.advance(&mut pose, 5.0, &corridor, robot);
        assert!(pose.x < robot.0 - GIVE_WAY_M + 0.05 && pose.x > 1.5, "{pose:?}");
        assert!(walk.waited_s > 2.0, "{}", walk.waited_s);
        // The robot leaves: they walk on.
        walk.advance(&mut pose, 5.0, &corridor, (9.0, 9.0));
        assert!(walk.finished());
    }
}
