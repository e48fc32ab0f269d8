//! The robot service over real Zenoh: commands from another session move the simulated robot,
//! stale commands stop it (deadman), the E-stop latches until a reset, sensors publish at their
//! rates, and malformed commands are refused while the service keeps running.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use socrates_proto::{
    CameraFrame, HealthState, Keys, LaserScan, Pose2D, RobotControl, RobotState, Service, ServiceHealth, Twist2D,
    VelocityCommand,
};
use socrates_robot::sim::{SimConfig, SimRobot};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, Latest, Node, Qos};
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
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let mut cfg = SimConfig::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/house"));
    cfg.start = Some(Pose2D::new(4.5, 6.75, 0.0));
    let backend = SimRobot::new(&cfg).unwrap();
    let shutdown = CancellationToken::new();
    let service =
        tokio::spawn(socrates_robot::run(a.clone(), keys.clone(), backend, RobotConfig::default(), shutdown.clone()));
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
    VelocityCommand { twist: Twist2D { vx, vy: 0.0, omega: 0.0 }, ttl_ms: 1000 }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_move_the_robot_and_the_deadman_stops_it() {
    let rig = rig().await;
    let cmd = rig.node.publisher::<VelocityCommand>(rig.keys.cmd_velocity(), Qos::Command).await.unwrap();
    let x0 = rig.pose().x;
    // Drive at 0.5 m/s for about a second, sending at 10 Hz.
    let mut last_put = Instant::now();
    for _ in 0..10 {
        cmd.put(&fwd(0.5)).await.unwrap();
        last_put = Instant::now();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let moving = rig.now();
    assert!(moving.command_fresh, "commands are being applied");
    assert!(moving.pose.x - x0 > 0.3, "moved {:.2} m", moving.pose.x - x0);
    // Stop sending: the 300 ms deadman (not the 1000 ms ttl) must stop the robot. The stop is
    // seen through the 25 Hz state, so allow the deadman plus a control tick and a state period.
    eventually(T, "deadman stop", || !rig.now().command_fresh).await;
    let reaction = last_put.elapsed();
    println!("deadman stop seen {reaction:?} after the last command");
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
    let cmd = rig.node.publisher::<VelocityCommand>(rig.keys.cmd_velocity(), Qos::Command).await.unwrap();
    let control = rig.node.publisher::<RobotControl>(rig.keys.cmd_control(), Qos::Safety).await.unwrap();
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn state_camera_and_scan_publish_at_their_rates() {
    let rig = rig().await;
    let mut states = rig.node.subscriber::<RobotState>(rig.keys.robot_state(), 256).await.unwrap();
    let mut frames = rig.node.subscriber::<CameraFrame>(rig.keys.camera(), 64).await.unwrap();
    let mut scans = rig.node.subscriber::<LaserScan>(rig.keys.scan(), 64).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await; // let the subscriptions settle
    while states.try_recv().is_some() {}
    while frames.try_recv().is_some() {}
    while scans.try_recv().is_some() {}
    tokio::time::sleep(Duration::from_secs(2)).await;
    let count = |mut f: Box<dyn FnMut() -> bool>| {
        let mut n = 0;
        while f() {
            n += 1;
        }
        n
    };
    let n_states = count(Box::new(|| states.try_recv().is_some()));
    let mut last_frame = None;
    let n_frames = count(Box::new(|| match frames.try_recv() {
        Some(f) => {
            last_frame = Some(f);
            true
        }
        None => false,
    }));
    let n_scans = count(Box::new(|| scans.try_recv().is_some()));
    assert!(n_states >= 36, "{n_states} states in 2 s (want ≥ 20 Hz)");
    assert!(n_frames >= 6, "{n_frames} frames in 2 s (want ~5 Hz)");
    assert!(n_scans >= 14, "{n_scans} scans in 2 s (want ~10 Hz)");
    let frame = last_frame.unwrap().msg;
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
    let nan = socrates_proto::VelocityCommand { twist: Twist2D { vx: f64::NAN, vy: 0.0, omega: 0.0 }, ttl_ms: 200 };
    let nan_payload = bincode::serde::encode_to_vec(nan, bincode::config::standard()).unwrap();
    let x0 = rig.pose().x;
    for _ in 0..20 {
        session.put(rig.keys.cmd_velocity(), vec![0xff; 40]).await.unwrap();
        session.put(rig.keys.cmd_velocity(), nan_payload.clone()).attachment(good.attachment.clone()).await.unwrap();
        session.put(rig.keys.cmd_control(), vec![7u8; 3]).attachment(good.attachment.clone()).await.unwrap();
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
    let cmd = rig.node.publisher::<VelocityCommand>(rig.keys.cmd_velocity(), Qos::Command).await.unwrap();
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
