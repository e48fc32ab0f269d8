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
