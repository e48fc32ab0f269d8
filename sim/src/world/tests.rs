use std::path::Path;

use rand::{Rng, SeedableRng};

use super::*;

fn house() -> SimConfig {
    SimConfig::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/house"))
}

fn twist(vx: f64, vy: f64, omega: f64) -> Twist2D {
    Twist2D { vx, vy, omega }
}

#[test]
fn driving_into_a_wall_never_crosses_it() {
    // Kitchen, facing the west outer wall (x = 0.2) 1.2 m away.
    let mut cfg = house();
    cfg.start = Some(Pose2D::new(1.5, 2.5, std::f64::consts::PI));
    let mut robot = SimRobot::new(&cfg).unwrap();
    let mut bumped = false;
    for _ in 0..500 {
        // 3 m/s and 0.1 s steps: 30 cm per step, more than a wall's thickness.
        let r = robot.step(twist(3.0, 0.0, 0.0), 0.1);
        bumped |= r.bumped;
        assert!(r.pose.x > 0.2 + ROBOT_RADIUS_M - 0.06, "went into the wall: {:?}", r.pose);
    }
    assert!(bumped);
    assert!(robot.pose().x < 0.7, "should end against the wall, at {:?}", robot.pose());
}

#[test]
fn random_driving_stays_in_free_space() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut robot = SimRobot::new(&house()).unwrap();
    let world = robot.world().clone();
    for _ in 0..20_000 {
        let cmd = twist(rng.random_range(-2.0..2.0), rng.random_range(-1.0..1.0), rng.random_range(-2.0..2.0));
        let p = robot.step(cmd, rng.random_range(0.0..0.3)).pose;
        assert!(world.robot_fits(p.x, p.y), "robot disc overlaps an obstacle at {p:?}");
    }
}

#[test]
fn holonomic_motion_integrates_in_the_body_frame() {
    let mut cfg = house();
    cfg.start = Some(Pose2D::new(10.0, 3.0, std::f64::consts::FRAC_PI_2));
    let mut robot = SimRobot::new(&cfg).unwrap();
    for _ in 0..50 {
        robot.step(twist(0.5, 0.0, 0.0), 0.02); // forward = +y here
    }
    let p = robot.pose();
    assert!((p.y - 3.5).abs() < 1e-6 && (p.x - 10.0).abs() < 1e-6, "{p:?}");
    for _ in 0..50 {
        robot.step(twist(0.0, 0.5, 0.0), 0.02); // left = -x here
    }
    assert!((robot.pose().x - 9.5).abs() < 1e-6);
    let r = robot.step(twist(0.0, 0.0, 1.0), 0.5);
    assert!((r.pose.theta - (std::f64::consts::FRAC_PI_2 + 0.5)).abs() < 1e-9);
}

#[test]
fn robot_cannot_start_in_a_wall_or_on_a_person() {
    let mut cfg = house();
    cfg.start = Some(Pose2D::new(0.2, 3.0, 0.0));
    assert!(matches!(SimRobot::new(&cfg), Err(BackendError::BadStart(_))));
    cfg.start = Some(Pose2D::new(1.5, 1.5, 0.0)); // the dad stands here
    assert!(matches!(SimRobot::new(&cfg), Err(BackendError::BadStart(_))));
    cfg.start = Some(Pose2D::new(f64::NAN, 1.5, 0.0));
    assert!(matches!(SimRobot::new(&cfg), Err(BackendError::BadStart(_))));
}

#[test]
fn camera_sees_a_person_in_front_and_not_one_behind_a_wall() {
    let mut cfg = house();
    // In the kitchen, 3 m north-east of the dad (1.5, 1.5), looking at him.
    let cam = Pose2D::new(4.0, 3.0, (1.5f64 - 3.0).atan2(1.5 - 4.0));
    cfg.start = Some(cam);
    let robot = SimRobot::new(&cfg).unwrap();
    let frame = robot.sensors().camera(cam, 1).unwrap();
    assert_eq!((frame.image.width, frame.image.height), (640, 480));
    let truth = frame.sim_truth.as_ref().unwrap();
    let dad = truth.iter().find(|p| p.person_id == "dad").expect("dad in view");
    assert!(dad.visible_fraction > 0.9);
    assert!((dad.distance_m - 1.5f64.hypot(2.5)).abs() < 0.01);
    assert!(dad.bearing_rad.abs() < 0.05, "centred");
    // His torso is painted in his shirt colour: sample the box centre-ish (torso height).
    let b = dad.bbox;
    let (u, v) = (((b.x1 + b.x2) / 2.0) as usize, (b.y1 + (b.y2 - b.y1) * 0.35) as usize);
    let i = (v * 640 + u) * 3;
    let white = socrates_map::palette::rgb("white").unwrap();
    assert_eq!(&frame.image.data[i..i + 3], &white, "torso pixel");
    // Depth at that pixel is his front surface along the optical axis: a radius before his
    // centre.
    let d = frame.depth.as_ref().unwrap().millimetres[v * 640 + u];
    assert!((f64::from(d) / 1000.0 - (dad.distance_m - PERSON_RADIUS_M)).abs() < 0.02, "depth {d}");
    // Nobody in the bedrooms behind the kitchen's north wall is reported.
    assert!(truth.iter().all(|p| p.person_id != "kid" && p.person_id != "aunt"), "{truth:?}");
}

#[test]
fn people_beyond_range_or_behind_the_camera_are_not_reported() {
    let mut cfg = house();
    let cam = Pose2D::new(4.0, 3.0, (3.0f64 - 1.5).atan2(4.0 - 1.5)); // facing away from the dad
    cfg.start = Some(cam);
    let robot = SimRobot::new(&cfg).unwrap();
    let frame = robot.sensors().camera(cam, 1).unwrap();
    assert!(frame.sim_truth.unwrap().iter().all(|p| p.person_id != "dad"));
}

#[test]
fn laser_sees_walls_and_people() {
    let mut cfg = house();
    cfg.start = Some(Pose2D::new(1.5, 3.0, -std::f64::consts::FRAC_PI_2)); // facing the dad, 1.5 m south
    let robot = SimRobot::new(&cfg).unwrap();
    let scan = robot.sensors().scan(robot.pose(), 1).unwrap();
    assert_eq!(scan.ranges.len(), 360);
    // Beam at angle 0 (straight ahead) hits the dad's 0.25 m disc: 1.5 - 0.25.
    let ahead = scan.ranges[180];
    assert!((f64::from(ahead) - 1.25).abs() < 0.02, "ahead {ahead}");
    // Beams run counter-clockwise from -180°: index 90 is our right (west when facing south),
    // where the outer wall's cells end at x = 0.3; index 270 is our left (east), where the
    // dining table's corner (x = 2.0) is half a metre away.
    let west = scan.ranges[90];
    assert!((f64::from(west) - 1.2).abs() < 0.03, "west {west}");
    let east = scan.ranges[270];
    assert!((f64::from(east) - 0.5).abs() < 0.03, "east {east}");
}

/// Render speed is a benchmark's business, not a test's: this checks the encoding only.
#[test]
fn jpeg_frames_decode_at_the_camera_resolution_and_are_compressed() {
    let mut cfg = house();
    cfg.camera.encoding = socrates_proto::ImageEncoding::Jpeg;
    let robot = SimRobot::new(&cfg).unwrap();
    let frame = robot.sensors().camera(robot.pose(), 1).unwrap();
    assert_eq!(frame.image.encoding, socrates_proto::ImageEncoding::Jpeg);
    let img = image::load_from_memory(&frame.image.data).unwrap();
    assert_eq!((img.width(), img.height()), (640, 480));
    assert!(frame.image.data.len() < 640 * 480 * 3 / 4, "{} bytes", frame.image.data.len());
}

/// An empty 8 x 6 m room with `areas` (YAML list items), the robot's start at `start`, and one
/// person at (2, 3) given `walk` (a YAML line: `route: …` or `wander: …`).
fn room(dir: &Path, areas: &str, start: [f64; 2], walk: &str) -> SimConfig {
    socrates_map::OccupancyGrid::from_predicate(160, 120, 0.05, (0.0, 0.0), |x, y| {
        (0.2..7.8).contains(&x) && (0.2..5.8).contains(&y)
    })
    .unwrap()
    .save(dir)
    .unwrap();
    std::fs::write(dir.join("areas.yaml"), format!("areas:\n{areas}")).unwrap();
    std::fs::write(
        dir.join("scenarios.yaml"),
        format!(
            "default_start: [{}, {}, 0.0]\ndistractors:\n  - id: walker\n    pose: [2.0, 3.0, 0.0]\n    {walk}\n    attributes: {{upper_colour: red, upper_garment: shirt, pattern: plain, hair_colour: black, hat: null}}\n",
            start[0], start[1]
        ),
    )
    .unwrap();
    SimConfig::new(dir)
}

/// The room as one area, the person walking `route` (a YAML flow mapping).
fn room_with_walker(dir: &Path, start: [f64; 2], route: &str) -> SimConfig {
    room(
        dir,
        "  - label: hall\n    polygon: [[0.2, 0.2], [7.8, 0.2], [7.8, 5.8], [0.2, 5.8]]\n",
        start,
        &format!("route: {route}"),
    )
}

fn walker(world: &SimWorld) -> Pose2D {
    world.people().iter().find(|p| p.id == "walker").unwrap().pose
}

#[test]
fn a_walking_person_moves_in_the_physics_the_laser_and_the_camera() {
    let dir = tempfile::tempdir().unwrap();
    let mut robot =
        SimRobot::new(&room_with_walker(dir.path(), [1.0, 1.0], "{waypoints: [[6.0, 3.0]], speed_mps: 1.0}")).unwrap();
    let world = robot.world().clone();
    let towards = (3.0f64 - 1.0).atan2(4.0 - 1.0); // from the robot to (4, 3)
    let before = world.ray(1.0, 1.0, towards, 10.0);
    for _ in 0..20 {
        robot.step(Twist2D::ZERO, 0.1);
    }
    // 2 s at 1 m/s from (2, 3) towards (6, 3), facing the way they walk.
    let p = walker(&world);
    assert!((p.x - 4.0).abs() < 1e-6 && (p.y - 3.0).abs() < 1e-9 && p.theta.abs() < 1e-9, "{p:?}");
    // The laser meets them where they are now (their disc's near side), not the wall beyond.
    let expected = 3.0f64.hypot(2.0) - PERSON_RADIUS_M;
    let now = world.ray(1.0, 1.0, towards, 10.0);
    assert!((now - expected).abs() < 0.01 && before > expected + 1.0, "before {before}, now {now}");
    let scan = world.scan(Pose2D::new(1.0, 1.0, towards), 0).unwrap();
    let ahead = scan.ranges[scan.ranges.len() / 2];
    assert!((f64::from(ahead) - expected).abs() < 0.05, "{ahead}");
    // The camera (and with it the oracle, which reads the frame's truth) sees them there.
    let frame = world.observe(Pose2D::new(1.0, 1.0, towards), 0);
    let seen = frame.sim_truth.unwrap().into_iter().find(|t| t.person_id == "walker").unwrap();
    assert!((seen.distance_m - 3.0f64.hypot(2.0)).abs() < 0.05 && seen.bearing_rad.abs() < 0.02, "{seen:?}");
    // And the robot cannot be driven into them.
    assert!(!world.robot_fits(4.3, 3.0) && world.robot_fits(2.0, 3.0));
    // At the end of a route that does not repeat they stay.
    for _ in 0..40 {
        robot.step(Twist2D::ZERO, 0.1);
    }
    let p = walker(&world);
    assert!((p.x - 6.0).abs() < 1e-6, "{p:?}");
}

#[test]
fn a_walker_goes_round_the_robot_standing_on_their_route() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        room_with_walker(dir.path(), [4.0, 3.0], "{waypoints: [[6.5, 3.0], [2.0, 3.0]], speed_mps: 1.2, repeat: true}");
    let mut robot = SimRobot::new(&cfg).unwrap();
    let world = robot.world().clone();
    let mut passes = 0;
    let mut last_side = walker(&world).x < 4.0;
    for _ in 0..300 {
        robot.step(Twist2D::ZERO, 0.05);
        let p = walker(&world);
        assert!((p.x - 4.0).hypot(p.y - 3.0) >= walk::GIVE_WAY_M - 1e-9, "walked into the robot: {p:?}");
        assert!(world.map.grid.disc_is_free(p.x, p.y, socrates_map::WALK_RADIUS_M), "in a wall: {p:?}");
        let side = p.x < 4.0;
        passes += usize::from(side != last_side);
        last_side = side;
    }
    // 15 s at 1.2 m/s on a 4.5 m route walked out and back: past the robot several times.
    assert!(passes >= 3, "{passes} passes");
}

#[test]
fn routes_through_walls_too_fast_or_empty_are_refused_and_old_maps_have_none() {
    for (route, why) in [
        ("{waypoints: [[9.0, 3.0]]}", "runs into a wall"),
        ("{waypoints: [[6.0, 3.0]], speed_mps: 0}", "speed"),
        ("{waypoints: [[6.0, 3.0]], speed_mps: 9}", "speed"),
        ("{waypoints: []}", "waypoints"),
        ("{waypoints: [[6.0, 3.0]], pause_s: -1}", "pause"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let err = SimRobot::new(&room_with_walker(dir.path(), [1.0, 1.0], route)).unwrap_err().to_string();
        assert!(err.contains("walker") && err.contains(why), "{route}: {err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let err =
        SimRobot::new(&room_with_walker(dir.path(), [1.0, 1.0], "{waypoints: [[6.0, 3.0]], sped: 1}")).unwrap_err();
    assert!(err.to_string().contains("sped"), "{err}");
    let robot = SimRobot::new(&house()).unwrap();
    assert!(robot.world().people().iter().all(|p| p.walk.is_none()));
}

/// The room split into two areas, `left` and `right`, the robot at (7, 1).
fn room_with_wanderer(dir: &Path, walk: &str) -> SimConfig {
    room(
        dir,
        "  - label: left\n    polygon: [[0.2, 0.2], [4.0, 0.2], [4.0, 5.8], [0.2, 5.8]]\n  - label: right\n    polygon: [[4.0, 0.2], [7.8, 0.2], [7.8, 5.8], [4.0, 5.8]]\n",
        [7.0, 1.0],
        walk,
    )
}

#[test]
fn a_wanderer_walks_about_their_area_and_stays_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut robot = SimRobot::new(&room_with_wanderer(dir.path(), "wander: left")).unwrap();
    let world = robot.world().clone();
    let map = &world.map;
    let person = map.scenario.everyone().next().unwrap();
    // The same walk on every load, drawn inside the area.
    let route = map.route_of(person).unwrap();
    assert_eq!(Some(route.clone()), map.route_of(person));
    assert_eq!(route.waypoints.len(), socrates_map::WANDER_WAYPOINTS);
    assert!(route.waypoints.iter().all(|&[x, y]| map.area("left").unwrap().contains(x, y)), "{route:?}");
    let mut last = walker(&world);
    let mut walked = 0.0;
    for _ in 0..(120 * 20) {
        robot.step(Twist2D::ZERO, 0.05);
        let now = walker(&world);
        walked += last.distance(&now);
        last = now;
        assert!(
            now.x < 4.0 + 0.3 && map.grid.disc_is_free(now.x, now.y, socrates_map::WALK_RADIUS_M),
            "left the area: {now:?}"
        );
    }
    assert!(walked > 10.0, "walked only {walked:.1} m in two minutes");
}

#[test]
fn a_wander_area_the_map_lacks_or_a_route_and_a_wander_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let err = SimRobot::new(&room_with_wanderer(dir.path(), "wander: kitchen")).unwrap_err().to_string();
    assert!(err.contains("walker") && err.contains("\"kitchen\"") && err.contains("left, right"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let err = SimRobot::new(&room_with_wanderer(dir.path(), "wander: left\n    route: {waypoints: [[3.0, 3.0]]}"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("not both"), "{err}");
}

#[test]
fn someone_standing_can_be_sent_off_on_a_route_checked_as_a_maps_are() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = room(
        dir.path(),
        "  - label: hall\n    polygon: [[0.2, 0.2], [7.8, 0.2], [7.8, 5.8], [0.2, 5.8]]\n",
        [1.0, 1.0],
        "",
    );
    let mut robot = SimRobot::new(&cfg).unwrap();
    let world = robot.world().clone();
    let route = |to: [f64; 2]| socrates_map::Route { waypoints: vec![to], speed_mps: 1.0, pause_s: 0.0, repeat: false };
    assert!(world.send_on_route("nobody", &route([5.0, 3.0])).is_err());
    assert!(world.send_on_route("walker", &route([9.0, 3.0])).is_err(), "through the wall");
    robot.step(Twist2D::ZERO, 1.0);
    assert_eq!(walker(&world).x, 2.0, "standing until sent");
    world.send_on_route("walker", &route([5.0, 3.0])).unwrap();
    for _ in 0..10 {
        robot.step(Twist2D::ZERO, 0.1);
    }
    assert!((walker(&world).x - 3.0).abs() < 1e-6, "{:?}", walker(&world));
}
