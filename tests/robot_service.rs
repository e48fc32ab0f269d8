//! The robot service over real Zenoh: commands from another session move the simulated robot,
//! stale commands stop it (deadman), the E-stop latches until a reset, sensors publish at their
//! rates, malformed commands are refused while the service keeps running, one source drives at
//! a time (teleop outranks navigation, which drives again after the hold), and the collision
//! monitor stops a robot driven at a person before it touches them.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{
    CameraFrame, CommandSource, HealthState, Keys, LaserScan, Pose2D, RobotControl, RobotState, Service, ServiceHealth,
    Twist2D, VelocityCommand,
};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, Latest, Node, Received, Subscriber};
use socrates_sim::{SimConfig, SimRobot, SimWorld};
use socrates_tests::{eventually, session_pair, within};

const T: Duration = Duration::from_secs(5);

struct Rig {
    node: Node,
    keys: Keys,
    state: Latest<RobotState>,
    shutdown: CancellationToken,
    service: tokio::task::JoinHandle<Result<(), socrates_robot::RobotError>>,
    _robot_session: zenoh::Session,
}

/// The robot on one session in the house's corridor facing +x, a client on another.
async fn rig() -> Rig {
    rig_with(|_| {}).await
}

/// [`rig`] with the simulated world changed first (people added, say).
async fn rig_with(change: impl FnOnce(&mut SimWorld)) -> Rig {
    rig_configured(change, RobotConfig::default()).await
}

/// [`rig_with`] with a robot service configured by `config`.
async fn rig_configured(change: impl FnOnce(&mut SimWorld), config: RobotConfig) -> Rig {
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let mut cfg = SimConfig::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/house"));
    let start = Pose2D::new(4.5, 6.75, 0.0);
    cfg.start = Some(start);
    let map = socrates_map::AnnotatedMap::load(&cfg.map_dir).unwrap();
    let mut world = SimWorld::new(map, &cfg).unwrap();
    change(&mut world);
    let backend = SimRobot::with_world(Arc::new(world), start).unwrap();
    let shutdown = CancellationToken::new();
    let service = tokio::spawn(socrates_robot::run(a.clone(), keys.clone(), backend, config, shutdown.clone()));
    let node = Node::new(b, keys.clone(), Service::Cli);
    within(T, "robot liveliness", node.wait_for(Service::Robot, T)).await.unwrap();
    let mut state = node.latest::<RobotState>(keys.robot_state()).await.unwrap();
    within(T, "first robot state", state.next()).await.unwrap();
    Rig { node, keys, state, shutdown, service, _robot_session: a }
}

impl Rig {
    fn pose(&self) -> Pose2D {
        self.state.get().unwrap().msg.pose
    }
    fn now(&self) -> RobotState {
        self.state.get().unwrap().msg.clone()
    }
    async fn stop(self) {
        self.shutdown.cancel();
        within(T, "robot service to stop", self.service).await.unwrap().unwrap();
    }
}

fn fwd(vx: f64) -> VelocityCommand {
    VelocityCommand::new(CommandSource::Navigation, Twist2D { vx, vy: 0.0, omega: 0.0 }, 1000)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_move_the_robot_and_the_deadman_stops_it() {
    let rig = rig().await;
    let cmd = rig.node.publisher::<VelocityCommand>(rig.keys.cmd_velocity()).await.unwrap();
    let x0 = rig.pose().x;
    let mut states = rig.node.subscriber::<RobotState>(rig.keys.robot_state(), 1024).await.unwrap();
    // Drive at 0.5 m/s for about a second, sending at 10 Hz.
    let mut last_put_ns = 0;
    for _ in 0..10 {
        last_put_ns = socrates_proto::now_ns();
        cmd.put(&fwd(0.5)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let moving = rig.now();
    assert!(moving.command_fresh, "commands are being applied");
    assert!(moving.pose.x - x0 > 0.3, "moved {:.2} m", moving.pose.x - x0);
    // Stop sending: the 300 ms deadman (not the 1000 ms ttl) must stop the robot. Timed by the
    // stamp of the first state that shows the stop, not by when this process reads it: allow the
    // deadman plus a control tick and a state period.
    let stopped = within(T, "deadman stop", async {
        loop {
            let s = states.recv().await.unwrap().msg;
            if s.stamp_ns > last_put_ns && !s.command_fresh {
                return s;
            }
        }
    })
    .await;
    let reaction = Duration::from_nanos(stopped.stamp_ns - last_put_ns);
    println!("deadman stop stamped {reaction:?} after the last command");
    assert!(reaction >= Duration::from_millis(250), "stopped {reaction:?} after the last command: before the deadman");
    assert!(reaction < Duration::from_millis(500), "stopped {reaction:?} after the last command");
    let x_stop = rig.pose().x;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!((rig.pose().x - x_stop).abs() < 1e-9, "robot still moving after the deadman");
    assert_eq!(rig.now().velocity, Twist2D::ZERO);
    // Odometry agrees with the distance covered.
    assert!((rig.now().odometer_m - (x_stop - x0)).abs() < 0.01);
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn estop_latches_until_reset() {
    let rig = rig().await;
    let cmd = rig.node.publisher::<VelocityCommand>(rig.keys.cmd_velocity()).await.unwrap();
    let control = rig.node.publisher::<RobotControl>(rig.keys.cmd_control()).await.unwrap();
    control.put(&RobotControl::EStop { reason: "test".into() }).await.unwrap();
    eventually(T, "E-stop to latch", || rig.now().estopped).await;
    let x0 = rig.pose().x;
    for _ in 0..5 {
        cmd.put(&fwd(0.5)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(rig.pose().x, x0, "moved while E-stopped");
    assert!(rig.now().estopped);
    control.put(&RobotControl::Reset).await.unwrap();
    eventually(T, "reset", || !rig.now().estopped).await;
    tokio::time::sleep(Duration::from_millis(150)).await;
    assert_eq!(rig.pose().x, x0, "a reset alone must not revive the old command");
    for _ in 0..5 {
        cmd.put(&fwd(0.5)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(rig.pose().x > x0 + 0.1, "new commands move it again");
    rig.stop().await;
}

/// Messages per second of stamp time over the first 2 s of stamps, and the last message.
async fn rate<M>(sub: &mut Subscriber<M>, stamp: fn(&M) -> u64) -> (f64, Received<M>) {
    within(Duration::from_secs(20), "2 s of stamped messages", async {
        let first = sub.recv().await.unwrap();
        let t0 = stamp(&first.msg);
        let mut n = 0u32;
        loop {
            let m = sub.recv().await.unwrap();
            n += 1;
            let span = stamp(&m.msg).saturating_sub(t0) as f64 * 1e-9;
            if span >= 2.0 {
                return (f64::from(n) / span, m);
            }
        }
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn state_camera_and_scan_publish_at_their_rates() {
    let rig = rig().await;
    let mut states = rig.node.subscriber::<RobotState>(rig.keys.robot_state(), 256).await.unwrap();
    let mut frames = rig.node.subscriber::<CameraFrame>(rig.keys.camera(), 64).await.unwrap();
    let mut scans = rig.node.subscriber::<LaserScan>(rig.keys.scan(), 64).await.unwrap();
    // Rates from the messages' own stamps over 2 s of them, so a loaded test process that reads
    // late does not change the number.
    let (state_hz, _) = rate(&mut states, |m| m.stamp_ns).await;
    let (frame_hz, last_frame) = rate(&mut frames, |m| m.stamp_ns).await;
    let (scan_hz, _) = rate(&mut scans, |m| m.stamp_ns).await;
    assert!(state_hz >= 18.0, "states at {state_hz:.1} Hz (want ≥ 20 Hz)");
    assert!(frame_hz >= 3.0, "frames at {frame_hz:.1} Hz (want ~5 Hz)");
    assert!(scan_hz >= 7.0, "scans at {scan_hz:.1} Hz (want ~10 Hz)");
    let frame = last_frame.msg;
    assert_eq!((frame.image.width, frame.image.height), (640, 480));
    assert!(frame.sim_truth.is_some(), "sim frames carry ground truth");
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_commands_are_refused_counted_and_the_service_keeps_running() {
    let rig = rig().await;
    let mut health = rig.node.latest::<ServiceHealth>(rig.keys.health(Service::Robot)).await.unwrap();
    let session = rig.node.session().clone();
    let good = socrates_proto::encode(&fwd(0.5), &socrates_proto::Meta::new::<VelocityCommand>("raw/1", 0)).unwrap();
    // A NaN command built by hand (a peer that skips validation).
    let nan = socrates_proto::VelocityCommand::new(
        CommandSource::Navigation,
        Twist2D { vx: f64::NAN, vy: 0.0, omega: 0.0 },
        200,
    );
    let nan_payload = bincode::serde::encode_to_vec(nan, bincode::config::standard()).unwrap();
    let x0 = rig.pose().x;
    for _ in 0..20 {
        session.put(rig.keys.cmd_velocity().key(), vec![0xff; 40]).await.unwrap();
        session
            .put(rig.keys.cmd_velocity().key(), nan_payload.clone())
            .attachment(good.attachment.clone())
            .await
            .unwrap();
        session.put(rig.keys.cmd_control().key(), vec![7u8; 3]).attachment(good.attachment.clone()).await.unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(rig.pose().x, x0, "garbage must not move the robot");
    let h = within(Duration::from_secs(6), "a health report counting the rejections", async {
        loop {
            let h = health.next().await.unwrap();
            if h.msg.rejected_messages >= 40 {
                break h.msg.clone();
            }
        }
    })
    .await;
    assert_eq!(h.state, HealthState::Ready);
    // Still serving: a good command moves it.
    let cmd = rig.node.publisher::<VelocityCommand>(rig.keys.cmd_velocity()).await.unwrap();
    for _ in 0..5 {
        cmd.put(&fwd(0.5)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(rig.pose().x > x0 + 0.1);
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn goto_drives_around_walls_to_a_goal_in_another_room() {
    let rig = rig().await;
    let map = Arc::new(
        socrates_map::AnnotatedMap::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/house")).unwrap(),
    );
    let mut nav = socrates_nav::Navigator::new(&rig.node, &rig.keys, map.clone()).await.unwrap();
    let shutdown = CancellationToken::new();
    let grid = map.grid.clone();
    let mut crossed_wall = false;
    let mut last: Option<Pose2D> = None;
    let outcome = nav
        .go_to((3.0, 4.5), Duration::from_secs(60), &shutdown, |s| {
            if let Some(p) = last {
                crossed_wall |= !grid.line_of_sight((p.x, p.y), (s.pose.x, s.pose.y));
            }
            last = Some(s.pose);
        })
        .await
        .unwrap();
    assert!((outcome.final_pose.x - 3.0).hypot(outcome.final_pose.y - 4.5) < 0.3);
    assert_eq!(map.area_at(outcome.final_pose.x, outcome.final_pose.y).unwrap().label, "kitchen");
    assert!(!crossed_wall, "trajectory passed through a wall");
    rig.stop().await;
}

/// A command stream from one source at 20 Hz until cancelled; returns the stamp of its last put.
fn drive(rig: &Rig, source: CommandSource, twist: Twist2D, stop: CancellationToken) -> tokio::task::JoinHandle<u64> {
    let node = rig.node.clone();
    let key = rig.keys.cmd_velocity();
    tokio::spawn(async move {
        let cmd = node.publisher::<VelocityCommand>(key).await.unwrap();
        let mut last = 0;
        while !stop.is_cancelled() {
            last = socrates_proto::now_ns();
            cmd.put(&VelocityCommand::new(source, twist, 300)).await.unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        last
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn teleop_outranks_navigation_which_drives_again_after_the_hold() {
    let rig = rig().await;
    let hold = RobotConfig::default().mux_hold;
    // Navigation creeps forward.
    let nav_stop = CancellationToken::new();
    let nav = drive(&rig, CommandSource::Navigation, Twist2D { vx: 0.2, vy: 0.0, omega: 0.0 }, nav_stop.clone());
    eventually(T, "navigation to drive", || rig.now().driver == Some(CommandSource::Navigation)).await;
    let refused_before = rig.now().refused_commands;
    // An operator turns the robot on the spot while navigation keeps sending.
    let teleop_stop = CancellationToken::new();
    let teleop = drive(&rig, CommandSource::Teleop, Twist2D { vx: 0.0, vy: 0.0, omega: 0.5 }, teleop_stop.clone());
    eventually(T, "teleop to take over", || rig.now().driver == Some(CommandSource::Teleop)).await;
    let taken = rig.now();
    tokio::time::sleep(Duration::from_millis(600)).await;
    let held = rig.now();
    assert_eq!(held.driver, Some(CommandSource::Teleop));
    assert!(held.pose.distance(&taken.pose) < 0.03, "navigation moved the robot while teleop held it");
    assert!(held.pose.theta != taken.pose.theta, "teleop's turn is what the robot does");
    assert!(held.refused_commands > refused_before + 5, "navigation's commands are refused and counted: {held:?}");
    // Teleop stops: the robot stays still for the hold, then navigation drives again.
    let mut states = rig.node.subscriber::<RobotState>(rig.keys.robot_state(), 1024).await.unwrap();
    teleop_stop.cancel();
    let last_teleop_ns = teleop.await.unwrap();
    let resumed = within(T, "navigation to drive again", async {
        loop {
            let s = states.recv().await.unwrap().msg;
            if s.stamp_ns > last_teleop_ns && s.driver == Some(CommandSource::Navigation) {
                return s;
            }
        }
    })
    .await;
    let after = Duration::from_nanos(resumed.stamp_ns - last_teleop_ns);
    println!("navigation drove again {after:?} after the last teleop command (hold {hold:?})");
    assert!(after >= hold, "navigation took over {after:?} after teleop's last command, inside the {hold:?} hold");
    assert!(after < hold + Duration::from_millis(500), "navigation took over only {after:?} after teleop stopped");
    eventually(T, "navigation to move the robot", || rig.pose().distance(&resumed.pose) > 0.1).await;
    assert_eq!(rig.now().driver, Some(CommandSource::Navigation), "{:?}", rig.now());
    nav_stop.cancel();
    nav.await.unwrap();
    rig.stop().await;
}

/// Drives straight at a person standing in the corridor at `speed` and returns the robot's
/// closest gap to the person's disc and the state when it came to rest.
async fn drive_at_a_person(speed: f64, config: RobotConfig) -> (f64, RobotState) {
    let person_at = Pose2D::new(7.5, 6.75, std::f64::consts::PI);
    let rig = rig_configured(
        |world| {
            let people = world.people.get_mut().unwrap();
            let mut person = people[0].clone();
            person.id = "in-the-way".into();
            person.pose = person_at;
            people.push(person);
        },
        config,
    )
    .await;
    let radius = socrates_map::ROBOT_RADIUS_M + socrates_sim::PERSON_RADIUS_M;
    let mut states = rig.node.subscriber::<RobotState>(rig.keys.robot_state(), 4096).await.unwrap();
    let stop = CancellationToken::new();
    let driving = drive(&rig, CommandSource::Navigation, Twist2D { vx: speed, vy: 0.0, omega: 0.0 }, stop.clone());
    let mut closest = f64::INFINITY;
    let rest = within(Duration::from_secs(15), "the robot to come to rest, blocked", async {
        let mut still = 0;
        loop {
            let s = states.recv().await.unwrap().msg;
            closest = closest.min(s.pose.distance(&person_at) - radius);
            assert!(!s.bumped, "the robot touched the person: {s:?}");
            still = if s.blocked_m.is_some() && s.velocity.vx.abs() < 1e-9 { still + 1 } else { 0 };
            if still >= 10 {
                return s;
            }
        }
    })
    .await;
    stop.cancel();
    driving.await.unwrap();
    rig.stop().await;
    (closest, rest)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn driven_at_a_person_the_robot_stops_short_at_walking_and_running_speed() {
    for speed in [0.5, 1.0] {
        let (closest, rest) = drive_at_a_person(speed, RobotConfig::default()).await;
        println!("at {speed} m/s: closest gap {closest:.3} m, blocked {:?} m ahead", rest.blocked_m);
        let margin = socrates_robot::collision::CollisionConfig::default().stop_margin_m;
        assert!(closest > 0.0, "at {speed} m/s the robot touched the person (gap {closest:.3} m)");
        assert!(closest >= margin - 0.02, "at {speed} m/s it entered the stop zone (gap {closest:.3} m)");
        assert!(closest < 0.2, "at {speed} m/s it stopped {closest:.3} m short: further than the monitor needs");
        let ahead = rest.blocked_m.unwrap();
        assert!(
            (ahead - (closest + socrates_map::ROBOT_RADIUS_M)).abs() < 0.05,
            "reported {ahead:.3} m ahead, gap {closest:.3}"
        );
        assert!(rest.driver == Some(CommandSource::Navigation), "{rest:?}");
    }
}

/// A robot without a laser scanner: the collision monitor works from the camera's depth image
/// (5 Hz), and the robot still stops short of the person at walking and running speed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_laser_the_camera_depth_stops_the_robot_short_of_a_person() {
    for speed in [0.5, 1.0] {
        let config = RobotConfig { scan_hz: 0.0, ..RobotConfig::default() };
        let (closest, rest) = drive_at_a_person(speed, config).await;
        println!("depth only, at {speed} m/s: closest gap {closest:.3} m, blocked {:?} m ahead", rest.blocked_m);
        let margin = socrates_robot::collision::CollisionConfig::default().stop_margin_m;
        assert!(closest >= margin - 0.03, "at {speed} m/s it entered the stop zone (gap {closest:.3} m)");
        assert!(closest < 0.25, "at {speed} m/s it stopped {closest:.3} m short: further than the monitor needs");
        assert!(rest.blocked_m.is_some(), "{rest:?}");
    }
}
