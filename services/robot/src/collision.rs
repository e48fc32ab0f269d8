//! The collision monitor: the last word on every velocity command, after the mux and the
//! gate's clamps, from the robot's own laser scan (Nav2's collision monitor, in its
//! "approach" mode).
//!
//! The footprint is a disc, so turning in place never hits anything; only translation is
//! checked. For the commanded body-frame velocity v (speed s, direction u), each scan point p
//! ahead of the robot (p·u > 0) that the disc's sweep would touch (|p × u| < r) is reached
//! after a travel of g = p·u − √(r² − |p × u|²), the gap. With g_min the smallest gap:
//! - **stop zone**: g_min ≤ `stop_margin_m`: the translation is cut to zero (turning stays
//!   allowed) and the command reported as blocked, with the obstacle's distance from the centre;
//! - **slow-down zone**: otherwise the speed is capped so that the time to contact
//!   (g_min − stop_margin) / s is at least `time_to_collision_s`; a robot driven straight at a
//!   wall slows down as it closes in and stops at the stop zone's edge, never inside it (a cap
//!   below `min_speed_mps` is a stop too, so the robot does not creep forever).
//!
//! Points are kept in the map frame (each scan carries the pose it was taken from) and seen
//! from the robot's current pose, so a 10 Hz scan serves a 50 Hz control loop. A scan older
//! than `max_scan_age` counts as no scan.
//!
//! **Depth where there is no scanner**: a robot without a laser (or whose laser went quiet)
//! is checked against its camera's depth image instead. Each depth pixel is lifted to 3-D with
//! the frame's intrinsics and the camera's mount height; pixels on the floor or above the
//! robot (`DepthConfig`) are dropped, and each image column keeps its nearest remaining point,
//! so a 640-column frame is 640 points, checked exactly as scan returns are. A camera sees only
//! ahead: a translation outside its field of view is not checked. The laser wins whenever a
//! fresh scan is there; with neither, nothing is checked, and the state says the monitor is off
//! (a Spot has its own obstacle avoidance; the simulator always scans).
//!
//! Pure and clock-injected, tested without a network like the gate.

use std::time::Duration;

use socrates_proto::{CameraFrame, LaserScan, Pose2D, Twist2D};

/// Monitor settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionConfig {
    /// The footprint disc's radius, metres (the simulator's robot: 0.3).
    pub footprint_radius_m: f64,
    /// A command whose path has less than this gap to an obstacle is cut to zero, metres. The
    /// approach ends 0.6 m from a person's centre, 0.05 m from their 0.25 m disc: smaller.
    pub stop_margin_m: f64,
    /// The slow-down zone: the speed is capped so that contact is at least this far ahead, s.
    pub time_to_collision_s: f64,
    /// A cap below this is a stop (blocked), m/s.
    pub min_speed_mps: f64,
    /// Only returns this near count, metres (far returns cannot matter within the horizon).
    pub range_m: f64,
    /// A scan (or depth frame) older than this is no scan.
    pub max_scan_age: Duration,
    /// How depth images become obstacle points when there is no scan.
    pub depth: DepthConfig,
}

/// The camera geometry the depth fallback needs, and what counts as an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthConfig {
    /// Height of the camera's optical centre above the floor, metres (the simulator's: 1.0).
    pub mount_height_m: f64,
    /// Points lower than this are the floor, metres.
    pub min_obstacle_height_m: f64,
    /// Points higher than this pass over the robot, metres.
    pub max_obstacle_height_m: f64,
}

impl Default for DepthConfig {
    fn default() -> Self {
        Self { mount_height_m: 1.0, min_obstacle_height_m: 0.1, max_obstacle_height_m: 1.2 }
    }
}

/// What the monitor checks against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Laser,
    /// The camera's depth image (no fresh scan).
    Depth,
}

impl Default for CollisionConfig {
    fn default() -> Self {
        Self {
            footprint_radius_m: 0.3,
            stop_margin_m: 0.03,
            time_to_collision_s: 0.5,
            min_speed_mps: 0.02,
            range_m: 3.0,
            max_scan_age: Duration::from_millis(500),
            depth: DepthConfig::default(),
        }
    }
}

/// What the monitor did to a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Nothing in the way (or nothing to check).
    Clear,
    /// Capped to reach the nearest obstacle no sooner than the time to collision.
    Slowed { gap_m: f64 },
    /// Translation cut to zero: an obstacle `ahead_m` from the robot's centre.
    Blocked { ahead_m: f64 },
}

/// The filtered command and what happened to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered {
    pub twist: Twist2D,
    pub verdict: Verdict,
}

/// The monitor's state: the latest scan's returns and the latest depth frame's points, in
/// the map frame.
#[derive(Debug, Clone)]
pub struct CollisionMonitor {
    config: CollisionConfig,
    points: Vec<(f64, f64)>,
    scanned_at: Option<Duration>,
    depth_points: Vec<(f64, f64)>,
    depth_at: Option<Duration>,
}

impl CollisionMonitor {
    pub fn new(config: CollisionConfig) -> Self {
        Self { config, points: Vec::new(), scanned_at: None, depth_points: Vec::new(), depth_at: None }
    }

    pub fn config(&self) -> &CollisionConfig {
        &self.config
    }

    /// Takes a scan received at `now`. A scan with a non-finite pose is ignored.
    pub fn scan(&mut self, scan: &LaserScan, now: Duration) {
        if !scan.pose.is_finite() {
            return;
        }
        let p = scan.pose;
        self.points.clear();
        for (i, &r) in scan.ranges.iter().enumerate() {
            let r = f64::from(r);
            if !r.is_finite() || r <= 0.0 || r >= scan.range_max || r > self.config.range_m {
                continue;
            }
            let a = p.theta + scan.angle_min + i as f64 * scan.angle_increment;
            self.points.push((p.x + r * a.cos(), p.y + r * a.sin()));
        }
        self.scanned_at = Some(now);
    }

    /// Takes a camera frame's depth image received at `now` (a frame without depth, with a
    /// non-finite pose or with bad intrinsics is ignored).
    pub fn depth(&mut self, frame: &CameraFrame, now: Duration) {
        let Some(points) = depth_columns(frame, &self.config.depth, self.config.range_m) else { return };
        let p = frame.pose;
        let (sin, cos) = p.theta.sin_cos();
        self.depth_points.clear();
        self.depth_points.extend(points.iter().map(|&(_, x, y)| (p.x + cos * x - sin * y, p.y + sin * x + cos * y)));
        self.depth_at = Some(now);
    }

    /// What is checked at `now`: a fresh scan, else a fresh depth frame, else nothing.
    pub fn source(&self, now: Duration) -> Option<Source> {
        let fresh = |t: Option<Duration>| t.is_some_and(|t| now.saturating_sub(t) <= self.config.max_scan_age);
        if fresh(self.scanned_at) {
            Some(Source::Laser)
        } else if fresh(self.depth_at) {
            Some(Source::Depth)
        } else {
            None
        }
    }

    /// Whether a fresh scan or depth frame is there to check against at `now`.
    pub fn active(&self, now: Duration) -> bool {
        self.source(now).is_some()
    }

    /// Filters `twist` (body frame) for a robot at `pose` at `now`.
    pub fn filter(&self, twist: Twist2D, pose: Pose2D, now: Duration) -> Filtered {
        let speed = twist.vx.hypot(twist.vy);
        if speed < 1e-9 || !pose.is_finite() {
            return Filtered { twist, verdict: Verdict::Clear };
        }
        let points = match self.source(now) {
            Some(Source::Laser) => &self.points,
            Some(Source::Depth) => &self.depth_points,
            None => return Filtered { twist, verdict: Verdict::Clear },
        };
        let Some(gap) = self.gap(points, twist, pose) else { return Filtered { twist, verdict: Verdict::Clear } };
        let c = &self.config;
        let allowed = (gap - c.stop_margin_m) / c.time_to_collision_s.max(1e-3);
        if gap <= c.stop_margin_m || allowed < c.min_speed_mps {
            let stopped = Twist2D { vx: 0.0, vy: 0.0, omega: twist.omega };
            return Filtered { twist: stopped, verdict: Verdict::Blocked { ahead_m: gap + c.footprint_radius_m } };
        }
        if speed <= allowed {
            return Filtered { twist, verdict: Verdict::Clear };
        }
        let k = allowed / speed;
        Filtered {
            twist: Twist2D { vx: twist.vx * k, vy: twist.vy * k, omega: twist.omega },
            verdict: Verdict::Slowed { gap_m: gap },
        }
    }

    /// The travel before the footprint, moving along the twist's translation, touches a
    /// return; `None` when nothing is in the way.
    fn gap(&self, points: &[(f64, f64)], twist: Twist2D, pose: Pose2D) -> Option<f64> {
        let speed = twist.vx.hypot(twist.vy);
        // Direction of travel in the map frame.
        let (s, c) = pose.theta.sin_cos();
        let (ux, uy) = ((c * twist.vx - s * twist.vy) / speed, (s * twist.vx + c * twist.vy) / speed);
        let r = self.config.footprint_radius_m;
        points
            .iter()
            .filter_map(|&(x, y)| {
                let (dx, dy) = (x - pose.x, y - pose.y);
                let along = dx * ux + dy * uy;
                let across = dx * uy - dy * ux;
                (along > 0.0 && across.abs() < r).then(|| (along - (r * r - across * across).sqrt()).max(0.0))
            })
            .min_by(f64::total_cmp)
    }
}

/// The nearest obstacle of each depth-image column, in the camera's body frame: `(column, x
/// forward, y left)` metres, counting only points between the obstacle heights and within
/// `range_m`. `None` for a frame without depth or with bad intrinsics.
pub fn depth_columns(frame: &CameraFrame, d: &DepthConfig, range_m: f64) -> Option<Vec<(usize, f64, f64)>> {
    let (Some(depth), k) = (&frame.depth, frame.intrinsics) else { return None };
    let (w, h) = (depth.width as usize, depth.height as usize);
    let good = |v: f64| v.is_finite() && v > 0.0;
    if !frame.pose.is_finite() || !good(k.fx) || !good(k.fy) || depth.millimetres.len() != w * h {
        return None;
    }
    Some(
        (0..w)
            .filter_map(|u| {
                // Body frame: x forward (the optical axis), y left (image u grows to the right).
                let nearest = (0..h)
                    .filter_map(|v| {
                        let z = f64::from(depth.millimetres[v * w + u]) / 1000.0;
                        if z <= 0.0 || z > range_m {
                            return None;
                        }
                        let height = d.mount_height_m - (v as f64 + 0.5 - k.cy) / k.fy * z;
                        (height >= d.min_obstacle_height_m && height <= d.max_obstacle_height_m).then_some(z)
                    })
                    .min_by(f64::total_cmp)?;
                Some((u, nearest, -(u as f64 + 0.5 - k.cx) / k.fx * nearest))
            })
            .collect(),
    )
}

/// A planar scan from a depth image, for a robot with no laser: `beams` rays over 360°, each the
/// nearest obstacle point of the columns it covers, `range_max` (no return) outside the camera's
/// view.
pub fn scan_from_depth(frame: &CameraFrame, d: &DepthConfig, range_m: f64, beams: usize) -> Option<LaserScan> {
    let columns = depth_columns(frame, d, range_m)?;
    let n = beams.max(8);
    let inc = std::f64::consts::TAU / n as f64;
    let angle_min = -std::f64::consts::PI;
    let mut ranges = vec![range_m as f32; n];
    for (_, x, y) in columns {
        let i = (((y.atan2(x) - angle_min) / inc).floor() as usize).min(n - 1);
        ranges[i] = ranges[i].min(x.hypot(y) as f32);
    }
    Some(LaserScan {
        pose: frame.pose,
        angle_min,
        angle_increment: inc,
        range_max: range_m,
        ranges,
        stamp_ns: frame.stamp_ns,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const MS: fn(u64) -> Duration = Duration::from_millis;

    fn fwd(v: f64) -> Twist2D {
        Twist2D { vx: v, vy: 0.0, omega: 0.0 }
    }

    /// A 360-beam scan from `pose` with one return at `range` straight ahead (body +x) and
    /// nothing else.
    fn scan_with_return_ahead(pose: Pose2D, range: f32) -> LaserScan {
        let n = 360;
        let inc = std::f64::consts::TAU / n as f64;
        let mut ranges = vec![10.0f32; n];
        ranges[n / 2] = range; // angle_min = -π: beam n/2 points straight ahead
        LaserScan { pose, angle_min: -std::f64::consts::PI, angle_increment: inc, range_max: 10.0, ranges, stamp_ns: 0 }
    }

    fn monitor_with(scan: &LaserScan) -> CollisionMonitor {
        let mut m = CollisionMonitor::new(CollisionConfig::default());
        m.scan(scan, MS(0));
        m
    }

    #[test]
    fn nothing_ahead_passes_unchanged_and_turning_is_never_cut() {
        let pose = Pose2D::new(0.0, 0.0, 0.0);
        let m = monitor_with(&scan_with_return_ahead(pose, 0.31));
        // Sideways and backwards: the return is not in the way.
        for t in [Twist2D { vx: 0.0, vy: 0.5, omega: 0.0 }, fwd(-0.5), Twist2D { vx: 0.0, vy: 0.0, omega: 1.0 }] {
            assert_eq!(m.filter(t, pose, MS(10)), Filtered { twist: t, verdict: Verdict::Clear }, "{t:?}");
        }
        // Straight at it: translation cut, turning kept.
        let f = m.filter(Twist2D { vx: 0.5, vy: 0.0, omega: 0.4 }, pose, MS(10));
        assert_eq!(f.twist, Twist2D { vx: 0.0, vy: 0.0, omega: 0.4 });
        assert!(matches!(f.verdict, Verdict::Blocked { ahead_m } if (ahead_m - 0.31).abs() < 1e-6), "{f:?}");
    }

    #[test]
    fn the_slow_down_zone_caps_speed_by_time_to_contact() {
        let pose = Pose2D::new(2.0, 1.0, std::f64::consts::FRAC_PI_2);
        // 0.8 m ahead of the centre: a gap of 0.5 m; contact no sooner than 0.5 s away means
        // at most (0.5 - 0.03) / 0.5 = 0.94 m/s.
        let m = monitor_with(&scan_with_return_ahead(pose, 0.8));
        let f = m.filter(fwd(1.0), pose, MS(0));
        assert!((f.twist.vx - 0.94).abs() < 1e-6 && matches!(f.verdict, Verdict::Slowed { .. }), "{f:?}");
        assert_eq!(m.filter(fwd(0.5), pose, MS(0)).verdict, Verdict::Clear);
    }

    #[test]
    fn a_return_beside_the_path_is_checked_against_the_footprint_not_the_centre_line() {
        let pose = Pose2D::new(0.0, 0.0, 0.0);
        let mut scan = scan_with_return_ahead(pose, 10.0);
        // A return 0.5 m ahead and 0.25 m to the left: inside the 0.3 m disc's sweep, which
        // touches it after 0.5 - √(0.3² - 0.25²) = 0.334 m (a centre-line check would miss it).
        let (x, y) = (0.5f64, 0.25f64);
        let beam = ((y.atan2(x) + std::f64::consts::PI) / scan.angle_increment).round() as usize;
        scan.ranges[beam] = x.hypot(y) as f32;
        let m = monitor_with(&scan);
        let f = m.filter(fwd(1.0), pose, MS(0));
        // Capped to (0.334 - 0.03) / 0.5 ≈ 0.61 m/s (the beam's 1° quantisation moves it a little).
        assert!(matches!(f.verdict, Verdict::Slowed { gap_m } if (gap_m - 0.334).abs() < 0.03), "{f:?}");
        assert!((f.twist.vx - 0.61).abs() < 0.06, "{f:?}");
        // The same return seen while driving sideways to the right is not in the way.
        assert_eq!(m.filter(Twist2D { vx: 0.0, vy: -0.5, omega: 0.0 }, pose, MS(0)).verdict, Verdict::Clear);
    }

    /// A person steps in 1 m ahead of a moving robot (0.45 m from its footprint): the robot
    /// stops before its stop zone is entered, at 0.5 and at 1.0 m/s, and never touches them
    /// (the monitor applied every 20 ms to a robot whose velocity follows the filtered
    /// command, a fresh scan every tick).
    #[test]
    fn a_person_stepping_in_front_stops_the_robot_before_the_stop_zone_at_half_and_full_speed() {
        for speed in [0.5, 1.0] {
            let mut x = 0.0;
            let mut person = None;
            let mut m = CollisionMonitor::new(CollisionConfig::default());
            let cfg = *m.config();
            let mut blocked_gap = None;
            for tick in 0..500u64 {
                let now = MS(tick * 20);
                let pose = Pose2D::new(x, 0.0, 0.0);
                if tick == 10 {
                    person = Some(x + 1.0);
                }
                // The scan sees the nearest point of the person's 0.25 m disc, or nothing.
                let range = person.map_or(10.0, |p| p - x - 0.25);
                m.scan(&scan_with_return_ahead(pose, range as f32), now);
                let f = m.filter(fwd(speed), pose, now);
                if person.is_none() {
                    assert_eq!(f.twist.vx, speed, "slowed with nobody there");
                }
                x += f.twist.vx * 0.02;
                if let Some(p) = person {
                    let gap = p - 0.25 - x - cfg.footprint_radius_m;
                    assert!(gap >= cfg.stop_margin_m, "entered the stop zone at {speed} m/s: gap {gap:.3} m");
                    if matches!(f.verdict, Verdict::Blocked { .. }) {
                        blocked_gap.get_or_insert(gap);
                    }
                }
            }
            let gap = blocked_gap.expect("the robot was stopped");
            assert!(gap <= cfg.stop_margin_m + cfg.min_speed_mps * cfg.time_to_collision_s + 1e-9, "{gap}");
            let moved = x;
            assert!(moved > 0.2 * speed, "it drove before the person stepped in: {moved}");
        }
    }

    #[test]
    fn no_scan_or_a_stale_scan_checks_nothing_and_says_so() {
        let pose = Pose2D::new(0.0, 0.0, 0.0);
        let fresh = monitor_with(&scan_with_return_ahead(pose, 0.31));
        assert!(fresh.active(MS(500)) && !fresh.active(MS(501)));
        assert_eq!(fresh.filter(fwd(0.5), pose, MS(501)).verdict, Verdict::Clear, "a stale scan is no scan");
        let none = CollisionMonitor::new(CollisionConfig::default());
        assert!(!none.active(MS(0)));
        let mut bad = scan_with_return_ahead(Pose2D::new(f64::NAN, 0.0, 0.0), 0.31);
        let mut m = CollisionMonitor::new(CollisionConfig::default());
        m.scan(&bad, MS(0));
        assert!(!m.active(MS(0)), "a scan with a NaN pose is ignored");
        bad.pose = pose;
        bad.ranges[180] = f32::NAN;
        m.scan(&bad, MS(0));
        assert_eq!(m.filter(fwd(0.5), pose, MS(0)).verdict, Verdict::Clear, "NaN ranges are no returns");
    }

    #[test]
    fn returns_are_seen_from_where_the_robot_is_now_not_where_it_scanned() {
        // Scanned at x = 0 with a wall 1.5 m ahead; the robot has since moved 1 m forward.
        let m = monitor_with(&scan_with_return_ahead(Pose2D::new(0.0, 0.0, 0.0), 1.5));
        let f = m.filter(fwd(0.5), Pose2D::new(1.0, 0.0, 0.0), MS(100));
        // 0.5 m from the centre: gap 0.2 m, at most (0.2 - 0.03) / 0.5 = 0.34 m/s.
        assert!((f.twist.vx - 0.34).abs() < 1e-6, "{f:?}");
    }

    /// A 64 × 48 depth frame (90° field of view) from a camera 1 m up at `pose`: the floor
    /// below the horizon, and, when given, an upright box `z` metres ahead, `half_width`
    /// either side of the optical axis, from `bottom` to `top` metres above the floor.
    #[test]
    fn a_scan_from_depth_sees_the_obstacle_ahead_and_nothing_outside_the_view() {
        let pose = Pose2D::new(2.0, 1.0, 0.5);
        let frame = depth_frame(pose, Some((1.5, 0.25, 0.0, 1.7)));
        let d = DepthConfig::default();
        let scan = scan_from_depth(&frame, &d, 3.0, 360).unwrap();
        assert_eq!(scan.ranges.len(), 360);
        assert_eq!(scan.pose, pose);
        let ahead = (-scan.angle_min / scan.angle_increment) as usize;
        let nearest = scan.ranges[ahead - 3..=ahead + 3].iter().copied().fold(f32::INFINITY, f32::min);
        assert!((nearest - 1.5).abs() < 0.05, "ahead: {nearest}");
        // Behind the robot the camera sees nothing: no return.
        assert_eq!(scan.ranges[0], 3.0);
        assert_eq!(scan.ranges[180 + 90], 3.0);
        // The floor (all there is without the obstacle) is no obstacle.
        let floor = scan_from_depth(&depth_frame(pose, None), &d, 3.0, 360).unwrap();
        assert!(floor.ranges.iter().all(|&r| r == 3.0));
        // A frame without depth makes no scan.
        assert!(scan_from_depth(&CameraFrame { depth: None, ..frame }, &d, 3.0, 360).is_none());
    }

    fn depth_frame(pose: Pose2D, obstacle: Option<(f64, f64, f64, f64)>) -> CameraFrame {
        use socrates_proto::{CameraIntrinsics, DepthImage, Image, ImageEncoding};
        let (w, h) = (64usize, 48usize);
        let k = CameraIntrinsics { fx: 32.0, fy: 32.0, cx: 32.0, cy: 24.0 };
        let mut mm = vec![0u16; w * h];
        for v in 0..h {
            for u in 0..w {
                let (du, dv) = ((u as f64 + 0.5 - k.cx) / k.fx, (v as f64 + 0.5 - k.cy) / k.fy);
                let mut z = if dv > 0.0 { 1.0 / dv } else { f64::INFINITY };
                if let Some((oz, half, bottom, top)) = obstacle {
                    let height = 1.0 - dv * oz;
                    if (du * oz).abs() < half && height >= bottom && height <= top && oz < z {
                        z = oz;
                    }
                }
                if z.is_finite() && z < 60.0 {
                    mm[v * w + u] = (z * 1000.0) as u16;
                }
            }
        }
        CameraFrame {
            image: Image { encoding: ImageEncoding::Rgb8, width: 1, height: 1, data: vec![0; 3] },
            depth: Some(DepthImage { width: w as u32, height: h as u32, millimetres: mm }),
            intrinsics: k,
            pose,
            stamp_ns: 0,
            sim_truth: None,
        }
    }

    #[test]
    fn without_a_scanner_the_depth_image_stops_the_robot_and_the_floor_and_overhangs_do_not() {
        let pose = Pose2D::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        // A person-sized box 0.32 m ahead: blocked, as a scan return there would be.
        let mut m = CollisionMonitor::new(CollisionConfig::default());
        m.depth(&depth_frame(pose, Some((0.32, 0.25, 0.0, 1.7))), MS(0));
        assert_eq!(m.source(MS(0)), Some(Source::Depth));
        let f = m.filter(fwd(0.5), pose, MS(10));
        assert!(matches!(f.verdict, Verdict::Blocked { ahead_m } if (ahead_m - 0.32).abs() < 0.01), "{f:?}");
        // 0.8 m ahead: slowed exactly as by a scan return at 0.8 m.
        m.depth(&depth_frame(pose, Some((0.8, 0.25, 0.0, 1.7))), MS(0));
        let by_depth = m.filter(fwd(1.0), pose, MS(0));
        let by_scan = monitor_with(&scan_with_return_ahead(pose, 0.8)).filter(fwd(1.0), pose, MS(0));
        assert!((by_depth.twist.vx - by_scan.twist.vx).abs() < 0.01, "{by_depth:?} vs {by_scan:?}");
        // The floor alone, a shelf above the robot, a kerb below the obstacle height: clear.
        for (what, obstacle) in
            [("floor", None), ("overhang", Some((0.5, 1.0, 1.4, 2.0))), ("kerb", Some((0.5, 1.0, 0.0, 0.05)))]
        {
            m.depth(&depth_frame(pose, obstacle), MS(0));
            assert_eq!(m.filter(fwd(1.0), pose, MS(0)).verdict, Verdict::Clear, "{what}");
        }
        // Sideways, out of the camera's view: not checked.
        m.depth(&depth_frame(pose, Some((0.32, 0.25, 0.0, 1.7))), MS(0));
        assert_eq!(m.filter(Twist2D { vx: 0.0, vy: 0.5, omega: 0.0 }, pose, MS(0)).verdict, Verdict::Clear);
        // Stale depth is no depth; a frame without depth or with NaN intrinsics is ignored.
        assert_eq!(m.source(MS(501)), None);
        let mut bad = depth_frame(pose, Some((0.32, 0.25, 0.0, 1.7)));
        bad.intrinsics.fx = f64::NAN;
        m.depth(&bad, MS(1000));
        bad.intrinsics.fx = 32.0;
        bad.depth = None;
        m.depth(&bad, MS(1000));
        assert_eq!(m.source(MS(1000)), None);
    }

    #[test]
    fn a_fresh_scan_wins_over_depth_and_depth_takes_over_when_the_scan_goes_quiet() {
        let pose = Pose2D::new(0.0, 0.0, 0.0);
        let mut m = monitor_with(&scan_with_return_ahead(pose, 10.0));
        m.depth(&depth_frame(pose, Some((0.32, 0.25, 0.0, 1.7))), MS(400));
        assert_eq!(m.source(MS(450)), Some(Source::Laser));
        assert_eq!(m.filter(fwd(0.5), pose, MS(450)).verdict, Verdict::Clear, "the laser sees nothing there");
        assert_eq!(m.source(MS(600)), Some(Source::Depth));
        assert!(matches!(m.filter(fwd(0.5), pose, MS(600)).verdict, Verdict::Blocked { .. }));
    }

    /// The person steps in 1 m ahead, seen only by a 5 Hz depth camera: the robot still stops
    /// before its stop zone at 0.5 and 1.0 m/s.
    #[test]
    fn a_person_stepping_in_front_of_a_robot_with_only_a_depth_camera_stops_it_before_the_stop_zone() {
        for speed in [0.5, 1.0] {
            let mut x = 0.0;
            let mut person = None;
            let mut m = CollisionMonitor::new(CollisionConfig::default());
            let cfg = *m.config();
            let mut stopped = false;
            for tick in 0..500u64 {
                let now = MS(tick * 20);
                let pose = Pose2D::new(x, 0.0, 0.0);
                // Between two frames: the camera sees them up to 100 ms late.
                if tick == 15 {
                    person = Some(x + 1.0);
                }
                if tick % 10 == 0 {
                    let obstacle = person.map(|p| (p - x - 0.25, 0.25, 0.0, 1.7));
                    m.depth(&depth_frame(pose, obstacle), now);
                }
                let f = m.filter(fwd(speed), pose, now);
                x += f.twist.vx * 0.02;
                if let Some(p) = person {
                    let gap = p - 0.25 - x - cfg.footprint_radius_m;
                    assert!(gap >= cfg.stop_margin_m, "entered the stop zone at {speed} m/s: gap {gap:.3} m");
                    stopped |= matches!(f.verdict, Verdict::Blocked { .. });
                }
            }
            assert!(stopped, "the robot was never stopped at {speed} m/s");
        }
    }
}
