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
//!
//! A second test has every role try every operation (put, delete, query, answer a query,
//! liveliness token) on every key, against the access table in docs/deploy.md.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use socrates_proto::{
    CommandSource, HealthState, Keys, RobotControl, RobotState, Service, ServiceHealth, Twist2D, VelocityCommand,
};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, CommonArgs, Mode, Node, Secret};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::{free_port, within};
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::sample::SampleKind;
use zenoh::Wait;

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
    let perception_cmd = perception.publisher::<VelocityCommand>(keys.cmd_velocity()).await.unwrap();
    let perception_ctl = perception.publisher::<RobotControl>(keys.cmd_control()).await.unwrap();
    for _ in 0..30 {
        perception_cmd.put(&forward).await.unwrap();
        perception_ctl.put(&RobotControl::EStop { reason: "perception".into() }).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let s = state.get().unwrap().msg.clone();
    assert!(s.odometer_m - start < 0.01, "perception moved the robot {:.2} m", s.odometer_m - start);
    assert!(!s.estopped, "perception E-stopped the robot");

    // The search (a mission service) moves it.
    let search_cmd = search.publisher::<VelocityCommand>(keys.cmd_velocity()).await.unwrap();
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
    let forger = console.publisher::<RobotState>(keys.robot_state()).await.unwrap();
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
    let control = honest.publisher::<RobotState>(keys.robot_state()).await.unwrap();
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

/// One row of the access table in docs/deploy.md: who may do what on one key.
#[derive(Debug)]
struct AclRow {
    key: String,
    put: BTreeSet<String>,
    query: BTreeSet<String>,
    answer: BTreeSet<String>,
    token: BTreeSet<String>,
}

/// The table between the `acl-table` markers of docs/deploy.md: the test checks the documented
/// table itself, so the two cannot drift apart.
fn acl_table() -> Vec<AclRow> {
    let doc = std::fs::read_to_string(repo().join("docs/deploy.md")).unwrap();
    let start = doc.find("<!-- acl-table").expect("docs/deploy.md has no acl-table");
    let end = doc.find("<!-- /acl-table -->").expect("the acl-table is not closed");
    let roles = |cell: &str| -> BTreeSet<String> {
        if cell == "—" {
            return BTreeSet::new();
        }
        cell.split(',').map(|r| r.trim().to_owned()).collect()
    };
    doc[start..end]
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 5, "a table row needs 5 cells: {l}");
            AclRow {
                key: cells[0].trim_matches('`').to_owned(),
                put: roles(cells[1]),
                query: roles(cells[2]),
                answer: roles(cells[3]),
                token: roles(cells[4]),
            }
        })
        .collect()
}

const ROLES: [&str; 6] = ["robot", "perception", "search", "approach", "console", "cli"];

/// Every role, on every key of the system, tries every operation (put, query, answer a query,
/// declare a liveliness token) through the secured router; what gets through must be exactly
/// the table in docs/deploy.md: every allowed cell delivered, every other cell refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_role_may_put_ask_answer_and_claim_exactly_what_the_documented_table_allows() {
    socrates_tests::init_tracing();
    let table = acl_table();
    let keys = Keys::new("acl").unwrap();
    let full = |suffix: &str| format!("socrates/acl/{suffix}");

    // The table names every key the system uses, once.
    let mut used = vec![
        keys.robot_state().to_string(),
        keys.camera().to_string(),
        keys.scan().to_string(),
        keys.cmd_velocity().to_string(),
        keys.cmd_control().to_string(),
        keys.cmd_nav_goal().to_string(),
        keys.mission_status().to_string(),
        keys.mission_events().to_string(),
        keys.svc_perception().to_string(),
        keys.svc_mission().to_string(),
        keys.svc_approach().to_string(),
        keys.svc_operator().to_string(),
    ];
    for s in Service::ALL {
        used.push(keys.alive(s));
        used.push(keys.health(s).to_string());
    }
    let documented: BTreeSet<String> = table.iter().map(|r| full(&r.key)).collect();
    assert_eq!(documented.len(), table.len(), "a key is in the table twice");
    assert_eq!(documented, used.into_iter().collect::<BTreeSet<_>>(), "the table and the system's keys differ");
    for r in &table {
        for who in [&r.put, &r.query, &r.answer, &r.token].into_iter().flatten() {
            assert!(ROLES.contains(&who.as_str()), "unknown role {who:?} in the row of {}", r.key);
        }
    }

    let (secrets, passwords) = make_secrets();
    let ca = Some(secrets.path().join("ca.pem"));
    let port = free_port();
    let router = open_router(secrets.path(), port).await;
    let open = |role: &'static str| {
        let args = client(port, "tls", Some((role, passwords[role].as_str())), ca.clone());
        async move { args.open_session().await.unwrap() }
    };
    // Each role speaks from one session and answers from another: a session's own queryables
    // and subscribers are reached locally, without the router.
    let mut speakers = Vec::new();
    let mut servers = Vec::new();
    for role in ROLES {
        speakers.push((role, open(role).await));
        servers.push((role, open(role).await));
    }
    let observer = open("console").await;
    let mut wrong = Vec::new();

    // ---- put: every role publishes its name on every key; one subscriber sees what got through.
    let seen = Arc::new(Mutex::new(BTreeSet::<(String, String)>::new()));
    let sink = seen.clone();
    let _sub = observer
        .declare_subscriber("socrates/acl/**")
        .callback(move |s| {
            // A put carries its sender's role in the payload, a delete in its attachment.
            let who = match s.kind() {
                SampleKind::Put => s.payload().try_to_string().map(|c| c.into_owned()).unwrap_or_default(),
                SampleKind::Delete => format!(
                    "delete by {}",
                    s.attachment().and_then(|a| a.try_to_string().ok()).map(|c| c.into_owned()).unwrap_or_default()
                ),
            };
            sink.lock().unwrap().insert((s.key_expr().as_str().to_owned(), who));
        })
        .await
        .unwrap();
    let robot_speaker = &speakers[0].1;
    within(Duration::from_secs(10), "the robot's state reaching the observer", async {
        while !seen.lock().unwrap().contains(&(keys.robot_state().to_string(), "robot".to_owned())) {
            robot_speaker.put(keys.robot_state().key(), "robot").await.unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    for _ in 0..10 {
        for (role, session) in &speakers {
            for r in &table {
                session.put(full(&r.key), *role).await.unwrap();
                session.delete(full(&r.key)).attachment(*role).await.unwrap();
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let seen = seen.lock().unwrap().clone();
    for r in &table {
        let from = |what: &str| -> BTreeSet<String> {
            seen.iter()
                .filter(|(k, _)| *k == full(&r.key))
                .filter_map(|(_, w)| match w.strip_prefix("delete by ") {
                    Some(who) => (what == "delete").then(|| who.to_owned()),
                    None => (what == "put").then(|| w.clone()),
                })
                .collect()
        };
        for what in ["put", "delete"] {
            let got = from(what);
            if got != r.put {
                wrong.push(format!("{what} on {}: delivered from {got:?}, the table says {:?}", r.key, r.put));
            }
        }
    }

    // ---- query and answer: every role answers on every key with its name, and every role
    // asks every key; a query that gets through reaches exactly the allowed answerers.
    let mut queryables = Vec::new();
    for (role, session) in &servers {
        for r in &table {
            let role = *role;
            queryables.push(
                session
                    .declare_queryable(full(&r.key))
                    .callback(move |q| {
                        let _ = q.reply(q.key_expr().clone(), role).wait();
                    })
                    .await
                    .unwrap(),
            );
        }
    }
    let ask = |session: zenoh::Session, key: String| async move {
        let replies = session
            .get(key.as_str())
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(Duration::from_millis(1500))
            .await
            .unwrap();
        let mut who = BTreeSet::new();
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                who.insert(sample.payload().try_to_string().unwrap().into_owned());
            }
        }
        who
    };
    // Positive control: the search's query reaches perception's queryable through the router.
    let search = speakers[2].1.clone();
    within(Duration::from_secs(10), "perception answering the search", async {
        while !ask(search.clone(), keys.svc_perception().to_string()).await.contains("perception") {}
    })
    .await;
    let mut asked = tokio::task::JoinSet::new();
    for (role, session) in &speakers {
        for r in &table {
            let (role, key) = (*role, r.key.clone());
            let session = session.clone();
            let full_key = full(&r.key);
            asked.spawn(async move { (role, key, ask(session, full_key).await) });
        }
    }
    while let Some(done) = asked.join_next().await {
        let (role, key, got) = done.unwrap();
        let r = table.iter().find(|r| r.key == key).unwrap();
        let expected = if r.query.contains(role) { r.answer.clone() } else { BTreeSet::new() };
        if got != expected {
            wrong.push(format!("{role} asking {key}: answered by {got:?}, the table says {expected:?}"));
        }
    }
    drop(queryables);

    // ---- liveliness: one role at a time (tokens carry no sender), on every key.
    for role in ROLES {
        let claimer = open(role).await;
        let mut tokens = Vec::new();
        for r in &table {
            tokens.push(claimer.liveliness().declare_token(full(&r.key)).await.unwrap());
        }
        let expected: BTreeSet<String> =
            table.iter().filter(|r| r.token.contains(role)).map(|r| full(&r.key)).collect();
        let alive = || async {
            let replies = observer.liveliness().get("socrates/acl/**").timeout(Duration::from_secs(1)).await.unwrap();
            let mut keys = BTreeSet::new();
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result() {
                    keys.insert(sample.key_expr().as_str().to_owned());
                }
            }
            keys
        };
        // Each role has a token of its own: wait for it, then let the rest arrive.
        let own = expected.iter().next().cloned().expect("a role with no liveliness token of its own");
        within(Duration::from_secs(10), "the role's own liveliness token", async {
            while !alive().await.contains(&own) {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        })
        .await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let got = alive().await;
        if got != expected {
            wrong.push(format!("{role}'s liveliness tokens: {got:?} seen, the table says {expected:?}"));
        }
        drop(tokens);
        claimer.close().await.unwrap();
        within(Duration::from_secs(10), "the tokens going with their session", async {
            while !alive().await.is_empty() {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        })
        .await;
    }

    assert!(wrong.is_empty(), "the router and docs/deploy.md disagree:\n{}", wrong.join("\n"));
    router.close().await.unwrap();
}

/// Rows of the ROS 2 table in docs/deploy.md: key → the roles that may put on it.
fn ros2_put_table() -> Vec<(String, BTreeSet<String>)> {
    let doc = std::fs::read_to_string(repo().join("docs/deploy.md")).unwrap();
    let start = doc.find("<!-- ros2-acl-table").expect("docs/deploy.md has no ros2-acl-table");
    let end = doc.find("<!-- /ros2-acl-table -->").expect("the ros2-acl-table is not closed");
    doc[start..end]
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 4, "a ROS 2 table row needs 4 cells: {l}");
            let key = cells[0].split('`').nth(1).unwrap().to_owned();
            let put = if cells[1] == "—" {
                BTreeSet::new()
            } else {
                cells[1].split(',').map(|r| r.trim().to_owned()).collect()
            };
            (key, put)
        })
        .collect()
}

/// The ROS 2 bridge behind the secured router, as in a deployment: the robot as `robot`, the
/// bridge as `cli`, a ROS 2 reader as `perception` (the least privileged role).
/// Expected → the reader, joining late, gets `/map` from the bridge's cache (`@adv` history
/// rules) and `/tf`, and sees the bridge on the ROS 2 graph; an rmw_zenoh `/cmd_vel` twist from
/// each role drives the robot exactly when docs/deploy.md's ROS 2 table lets the role put
/// `/cmd_vel`; a forged `/tf` from each role reaches the reader exactly when the table lets it.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn over_the_secured_router_only_drivers_drive_through_cmd_vel_and_only_the_bridge_publishes_ros2_topics() {
    use socrates_ros2::msg::{TfMessage, Twist, Vector3};
    use socrates_ros2::rmw::Attachment;
    use socrates_ros2::{types, Distro, RosMessage};
    use zenoh_ext::{AdvancedSubscriberBuilderExt, HistoryConfig};

    socrates_tests::init_tracing();
    let table = ros2_put_table();
    let allowed = |key: &str| table.iter().find(|(k, _)| k == key).map(|(_, p)| p.clone()).unwrap();
    let (secrets, passwords) = make_secrets();
    let ca = Some(secrets.path().join("ca.pem"));
    let port = free_port();
    let _router = open_router(secrets.path(), port).await;
    let open = |role: &'static str| {
        let args = client(port, "tls", Some((role, passwords[role].as_str())), ca.clone());
        async move { args.open_session().await.unwrap() }
    };
    let keys = Keys::new("secure").unwrap();
    let shutdown = CancellationToken::new();
    let mut cfg = SimConfig::new(repo().join("maps/house"));
    cfg.start = Some(socrates_proto::Pose2D::new(4.5, 6.75, 0.0));
    let map = Arc::new(socrates_map::AnnotatedMap::load(&cfg.map_dir).unwrap());
    let robot_session = open("robot").await;
    let robot = tokio::spawn(socrates_robot::run(
        robot_session.clone(),
        keys.clone(),
        SimRobot::new(&cfg).unwrap(),
        RobotConfig::default(),
        shutdown.clone(),
    ));
    let bridge_session = open("cli").await;
    let mut bridge_cfg = socrates_ros2_bridge::BridgeConfig::new(0);
    bridge_cfg.map = Some(map.clone());
    let stats = Arc::new(socrates_ros2_bridge::BridgeStats::default());
    let bridge = tokio::spawn(socrates_ros2_bridge::run(
        bridge_session.clone(),
        keys.clone(),
        bridge_cfg,
        stats.clone(),
        shutdown.clone(),
    ));
    let watcher = Node::new(open("console").await, keys.clone(), Service::Cli);
    within(Duration::from_secs(10), "the robot", watcher.wait_for(Service::Robot, Duration::from_secs(10)))
        .await
        .unwrap();
    let mut state = watcher.latest::<RobotState>(keys.robot_state()).await.unwrap();
    within(Duration::from_secs(10), "a robot state", state.next()).await.unwrap();
    // Let the bridge publish its map before the reader exists.
    tokio::time::sleep(Duration::from_millis(800)).await;

    let reader = open("perception").await;
    let map_key = socrates_ros2::rmw::topic_key(0, "/map", &types::OCCUPANCY_GRID, Distro::Jazzy).unwrap();
    let got_map = Arc::new(Mutex::new(None::<usize>));
    let sink = got_map.clone();
    let _map_sub = reader
        .declare_subscriber(map_key.as_str())
        .history(HistoryConfig::default().detect_late_publishers())
        .callback(move |s| {
            let m = socrates_ros2::msg::OccupancyGrid::from_cdr(&s.payload().to_bytes()).unwrap();
            *sink.lock().unwrap() = Some(m.data.len());
        })
        .await
        .unwrap();
    let tf_key = socrates_ros2::rmw::topic_key(0, "/tf", &types::TF_MESSAGE, Distro::Jazzy).unwrap();
    let children = Arc::new(Mutex::new(BTreeSet::<String>::new()));
    let sink = children.clone();
    let _tf_sub = reader
        .declare_subscriber(tf_key.as_str())
        .callback(move |s| {
            if let Ok(m) = TfMessage::from_cdr(&s.payload().to_bytes()) {
                sink.lock().unwrap().extend(m.transforms.into_iter().map(|t| t.child_frame_id));
            }
        })
        .await
        .unwrap();
    within(Duration::from_secs(10), "the map from the bridge's cache, through the router", async {
        while got_map.lock().unwrap().is_none() || !children.lock().unwrap().contains("base_link") {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    assert_eq!(*got_map.lock().unwrap(), Some(map.grid.width() * map.grid.height()));
    let graph: Vec<String> = reader
        .liveliness()
        .get("@ros2_lv/0/**")
        .timeout(Duration::from_secs(2))
        .await
        .unwrap()
        .into_iter()
        .filter_map(|r| r.into_result().ok().map(|s| s.key_expr().as_str().to_owned()))
        .collect();
    assert!(graph.iter().any(|k| k.ends_with("/NN/%/%/socrates")), "the bridge's node on the graph: {graph:?}");

    // /cmd_vel from every role, one after the other.
    let cmd_key = socrates_ros2::rmw::topic_key(0, "/cmd_vel", &types::TWIST, Distro::Jazzy).unwrap();
    let twist = Twist { linear: Vector3 { x: 0.3, y: 0.0, z: 0.0 }, ..Twist::default() }.to_cdr();
    let forged_tf = |role: &str| {
        let mut m = socrates_ros2_bridge::tf_message(&socrates_proto::Pose2D::new(0.0, 0.0, 0.0), 1);
        m.transforms[1].child_frame_id = format!("forged_by_{role}");
        m.to_cdr()
    };
    let mut drove = BTreeSet::new();
    for role in ROLES {
        let session = open(role).await;
        let before = stats.teleop_accepted.load(std::sync::atomic::Ordering::Relaxed);
        for seq in 1..=10i64 {
            let att = Attachment { sequence: seq, source_timestamp_ns: 0, gid: [7; 16] }.encode().to_vec();
            session.put(cmd_key.as_str(), twist.clone()).attachment(att.clone()).await.unwrap();
            session.put(tf_key.as_str(), forged_tf(role)).attachment(att).await.unwrap();
            tokio::time::sleep(Duration::from_millis(40)).await;
        }
        tokio::time::sleep(Duration::from_millis(400)).await;
        if stats.teleop_accepted.load(std::sync::atomic::Ordering::Relaxed) > before {
            drove.insert(role.to_owned());
        }
        session.close().await.unwrap();
    }
    let forged: BTreeSet<String> =
        children.lock().unwrap().iter().filter_map(|c| c.strip_prefix("forged_by_").map(str::to_owned)).collect();
    shutdown.cancel();
    within(Duration::from_secs(10), "bridge stop", bridge).await.unwrap().unwrap();
    within(Duration::from_secs(10), "robot stop", robot).await.unwrap().unwrap();
    assert_eq!(drove, allowed("*/cmd_vel/**"), "who drove through /cmd_vel");
    assert!(!drove.contains("perception") && drove.contains("console"), "{drove:?}");
    assert_eq!(forged, allowed("*/tf/**"), "whose /tf reached a reader");
}
