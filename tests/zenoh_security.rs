//! The secured deployment's Zenoh configuration, for real: certificates and credentials made by
//! `deploy/make-secrets.sh`, the router configured by `deploy/zenoh/router-secure.json5` (TLS
//! only, user/password authentication, access control), services connecting as their roles.
//!
//! Setup → a router and the simulated robot (role `robot`).
//! Faults → sessions without credentials, with a wrong password, over plain TCP, trusting the
//!   wrong CA; an authenticated perception session commanding the robot; a mission service
//!   forging the robot's state.
//! Expected → the bad sessions are refused at open; perception's velocity commands and E-stop
//!   never reach the robot (it stays put), while its own health still flows; search's commands
//!   move the robot; forged robot states never reach a subscriber.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use socrates_proto::{
    CommandSource, HealthState, Keys, RobotControl, RobotState, Service, ServiceHealth, Twist2D, VelocityCommand,
};
use socrates_robot::sim::{SimConfig, SimRobot};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, CommonArgs, Mode, Node, Qos, Secret};
use socrates_tests::{free_port, within};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs the deployment's own script into a fresh folder.
fn make_secrets() -> (tempfile::TempDir, HashMap<String, String>) {
    let dir = tempfile::tempdir().unwrap();
    let out =
        std::process::Command::new("bash").arg(repo().join("deploy/make-secrets.sh")).arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "make-secrets.sh: {}", String::from_utf8_lossy(&out.stderr));
    let creds = std::fs::read_to_string(dir.path().join("credentials.txt")).unwrap();
    let passwords = creds
        .lines()
        .filter_map(|l| l.split_once(':'))
        .map(|(u, p)| (u.to_owned(), p.to_owned()))
        .collect::<HashMap<_, _>>();
    assert_eq!(passwords.len(), 6, "{creds}");
    (dir, passwords)
}

async fn open_router(secrets: &Path, port: u16) -> zenoh::Session {
    let mut config = zenoh::Config::from_file(repo().join("deploy/zenoh/router-secure.json5")).unwrap();
    let path = |f: &str| serde_json::to_string(&secrets.join(f).display().to_string()).unwrap();
    for (k, v) in [
        ("listen/endpoints", format!("[\"tls/127.0.0.1:{port}\"]")),
        ("transport/link/tls/listen_certificate", path("router.pem")),
        ("transport/link/tls/listen_private_key", path("router.key")),
        ("transport/auth/usrpwd/dictionary_file", path("credentials.txt")),
    ] {
        config.insert_json5(k, &v).unwrap();
    }
    zenoh::open(config).await.unwrap()
}

/// A service's arguments: client of the router as `role`, trusting `ca`.
fn client(port: u16, scheme: &str, role: Option<(&str, &str)>, ca: Option<PathBuf>) -> CommonArgs {
    CommonArgs {
        config: Some(repo().join("deploy/zenoh/client-secure.json5")),
        mode: Some(Mode::Client),
        connect: vec![format!("{scheme}/localhost:{port}")],
        // Fail the open instead of retrying for ever.
        cfg: vec!["connect/timeout_ms:1500".into(), "connect/exit_on_failure:true".into()],
        zenoh_user: role.map(|r| r.0.to_owned()),
        zenoh_password: role.map(|r| Secret(r.1.to_owned())),
        tls_ca: ca,
        robot: "secure".into(),
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unauthenticated_sessions_are_refused_and_perception_cannot_move_the_robot() {
    socrates_tests::init_tracing();
    let (secrets, passwords) = make_secrets();
    let ca = Some(secrets.path().join("ca.pem"));
    let port = free_port();
    let router = open_router(secrets.path(), port).await;
    let keys = Keys::new("secure").unwrap();
    let role = |r: &'static str| Some((r, passwords[r].as_str()));

    // Refused at open: no credentials, a wrong password, plain TCP, a CA that did not sign the
    // router's certificate (the system roots).
    for (what, args) in [
        ("no credentials", client(port, "tls", None, ca.clone())),
        ("wrong password", client(port, "tls", Some(("search", "not-the-password")), ca.clone())),
        ("unknown user", client(port, "tls", Some(("intruder", "x")), ca.clone())),
        ("plain tcp", client(port, "tcp", role("search"), ca.clone())),
        ("untrusted router certificate", client(port, "tls", role("search"), None)),
    ] {
        let opened = within(Duration::from_secs(20), what, args.open_session()).await;
        assert!(opened.is_err(), "{what}: the session opened");
    }

    // The robot, as itself.
    let robot_session = client(port, "tls", role("robot"), ca.clone()).open_session().await.unwrap();
    let stop = CancellationToken::new();
    let mut sim = SimConfig::new(repo().join("maps/house"));
    sim.start = Some(socrates_proto::Pose2D::new(3.5, 2.5, -1.5));
    let robot = tokio::spawn(socrates_robot::run(
        robot_session.clone(),
        keys.clone(),
        SimRobot::new(&sim).unwrap(),
        RobotConfig::default(),
        stop.clone(),
    ));

    let search = Node::new(
        client(port, "tls", role("search"), ca.clone()).open_session().await.unwrap(),
        keys.clone(),
        Service::Search,
    );
    let perception_session = client(port, "tls", role("perception"), ca.clone()).open_session().await.unwrap();
    let perception = Node::new(perception_session, keys.clone(), Service::Perception);
    let state = search.latest::<RobotState>(keys.robot_state()).await.unwrap();
    within(Duration::from_secs(10), "the robot's state through the router", async {
        while state.get().is_none() {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    let odometer = || state.get().unwrap().msg.odometer_m;

    // Perception is authenticated and may publish its own topics...
    let mut health = search.subscriber::<ServiceHealth>(keys.health(Service::Perception), 8).await.unwrap();
    let reporter = perception.spawn_health(Duration::from_millis(100), stop.clone()).await.unwrap();
    reporter.set(HealthState::Ready, "secured");
    // The reporter may publish its first `Starting` before `set` lands; wait for the `Ready`.
    within(Duration::from_secs(10), "perception's Ready health", async {
        loop {
            let h = health.recv().await.expect("the health subscription ended");
            if h.msg.state == HealthState::Ready {
                assert_eq!(h.msg.detail, "secured");
                break;
            }
            assert_eq!(h.msg.state, HealthState::Starting, "unexpected health {:?}", h.msg);
        }
    })
    .await;

    // ...but its velocity commands and E-stops never reach the robot.
    let forward = VelocityCommand::new(CommandSource::Navigation, Twist2D { vx: 0.5, vy: 0.0, omega: 0.0 }, 300);
    let start = odometer();
    let perception_cmd = perception.publisher::<VelocityCommand>(keys.cmd_velocity(), Qos::Command).await.unwrap();
    let perception_ctl = perception.publisher::<RobotControl>(keys.cmd_control(), Qos::Safety).await.unwrap();
    for _ in 0..30 {
        perception_cmd.put(&forward).await.unwrap();
        perception_ctl.put(&RobotControl::EStop { reason: "perception".into() }).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let s = state.get().unwrap().msg.clone();
    assert!(s.odometer_m - start < 0.01, "perception moved the robot {:.2} m", s.odometer_m - start);
    assert!(!s.estopped, "perception E-stopped the robot");

    // The search (a mission service) moves it.
    let search_cmd = search.publisher::<VelocityCommand>(keys.cmd_velocity(), Qos::Command).await.unwrap();
    for _ in 0..30 {
        search_cmd.put(&forward).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let moved = odometer() - start;
    assert!(moved > 0.3, "the search's commands moved the robot only {moved:.2} m");

    // Nobody but the robot speaks for the robot: forged states are dropped at the router.
    let mut states = search.subscriber::<RobotState>(keys.robot_state(), 256).await.unwrap();
    let console = Node::new(
        client(port, "tls", role("console"), ca.clone()).open_session().await.unwrap(),
        keys.clone(),
        Service::Console,
    );
    let forger = console.publisher::<RobotState>(keys.robot_state(), Qos::Reliable).await.unwrap();
    let mut forged = s.clone();
    forged.backend = "forged".into();
    for _ in 0..10 {
        forger.put(&forged).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut seen = 0;
    while let Some(s) = states.try_recv() {
        assert_ne!(s.msg.backend, "forged", "a forged robot state got through");
        seen += 1;
    }
    assert!(seen > 5, "only {seen} real robot states in 0.5 s");

    // Positive control: the same publication from a session with the robot's role is delivered,
    // so what dropped the forgery was the router's rule, not a publisher that reached no one.
    let honest = Node::new(
        client(port, "tls", role("robot"), ca.clone()).open_session().await.unwrap(),
        keys.clone(),
        Service::Robot,
    );
    let control = honest.publisher::<RobotState>(keys.robot_state(), Qos::Reliable).await.unwrap();
    let mut marked = s.clone();
    marked.backend = "control".into();
    within(Duration::from_secs(10), "a robot-role publication through the router", async {
        loop {
            control.put(&marked).await.unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
            let mut delivered = false;
            while let Some(s) = states.try_recv() {
                assert_ne!(s.msg.backend, "forged", "a forged robot state got through");
                delivered |= s.msg.backend == "control";
            }
            if delivered {
                break;
            }
        }
    })
    .await;

    stop.cancel();
    within(Duration::from_secs(10), "robot shutdown", robot).await.unwrap().unwrap();
    router.close().await.unwrap();
}
