//! The fast fault-injection suite: real Zenoh sessions in one process, faults injected by a
//! user-space link ([`ChaosLink`]) or by a raw session. Each scenario reads Setup → Fault →
//! Expected recovery → Invariant. The first proves the injector works.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use reqwest::StatusCode;
use serde_json::{json, Value};
use socrates_proto::EventKind;
use socrates_proto::{
    encode, ApproachMethod, CommandSource, Keys, Meta, MissionCommand, MissionEvent, MissionPhase, MissionReply,
    MissionRequest, MissionStatus, Pose2D, RobotControl, RobotState, SearchMethod, Service, ServiceHealth, Twist2D,
    VelocityCommand,
};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, Node};
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::{Launch, SimOracle};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::console::{login, spawn_console};
use socrates_tests::{fast_failure_detection, free_port, maps, peer_args, session_pair, within, ChaosLink};

fn robot_near_mom() -> SimRobot {
    let mut cfg = SimConfig::new(maps().join("house"));
    cfg.start = Some(Pose2D::new(3.5, 2.5, -1.5));
    SimRobot::new(&cfg).unwrap()
}

/// Robot (near the mom), perception with `oracle` and the search on `session`, launched as
/// `socrates run` launches them.
fn spawn_services(session: &zenoh::Session, keys: &Keys, oracle: SimOracle, cfg: SearchServiceConfig) -> Launch {
    let mut launch = Launch::new(session.clone(), keys.clone());
    launch
        .robot(robot_near_mom(), RobotConfig::default())
        .perception(Arc::new(oracle))
        .search(cfg, PriorEngine::default());
    launch
}

/// Stops them and checks each returned cleanly.
async fn shut_down(launch: Launch) {
    within(Duration::from_secs(20), "shutdown", launch.shutdown()).await.unwrap();
}

/// Two peers joined through a [`ChaosLink`]: (robot side, far side, link).
async fn linked_pair() -> (zenoh::Session, zenoh::Session, ChaosLink) {
    let port = free_port();
    let mut near = peer_args(Some(port), None);
    fast_failure_detection(&mut near);
    let a = near.open_session().await.unwrap();
    let link = ChaosLink::start(port).await;
    let mut far = peer_args(None, Some(link.port));
    fast_failure_detection(&mut far);
    let b = far.open_session().await.unwrap();
    let zid = a.zid();
    within(Duration::from_secs(10), "the peers to connect through the link", async {
        while !b.info().peers_zid().await.any(|z| z == zid) {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
    (a, b, link)
}

/// Publishes `cmd` every 100 ms until one reaches `sub`.
async fn until_one_crosses(
    publisher: &socrates_runtime::Publisher<VelocityCommand>,
    sub: &mut socrates_runtime::Subscriber<VelocityCommand>,
    cmd: &VelocityCommand,
) {
    loop {
        publisher.put(cmd).await.unwrap();
        if tokio::time::timeout(Duration::from_millis(100), sub.recv()).await.is_ok() {
            return;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_injector_cuts_and_heals_a_link() {
    // Setup: a publisher and a subscriber on two peers joined by the link.
    let (a, b, link) = linked_pair().await;
    let keys = Keys::new("faults").unwrap();
    let sub_node = Node::new(a, keys.clone(), Service::Cli);
    let pub_node = Node::new(b, keys.clone(), Service::Cli);
    let mut sub = sub_node.subscriber::<VelocityCommand>(keys.cmd_velocity(), 1024).await.unwrap();
    let publisher = pub_node.publisher::<VelocityCommand>(keys.cmd_velocity()).await.unwrap();
    let cmd = VelocityCommand::new(CommandSource::Navigation, Twist2D::ZERO, 300);
    within(Duration::from_secs(10), "a sample through the link", until_one_crosses(&publisher, &mut sub, &cmd)).await;
    // Fault: cut. Expected: nothing arrives while cut.
    link.cut();
    let cut_at = Instant::now();
    tokio::time::sleep(Duration::from_millis(100)).await;
    while sub.try_recv().is_some() {}
    for _ in 0..10 {
        publisher.put(&cmd).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(sub.try_recv().is_none(), "a sample crossed a cut link");
    // Past the lease, the peers drop each other.
    let zid = sub_node.session().zid();
    within(Duration::from_secs(10), "the session to expire", async {
        while pub_node.session().info().peers_zid().await.any(|z| z == zid) {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    eprintln!("cut noticed after {:.2} s (lease 3 s)", cut_at.elapsed().as_secs_f64());
    // Heal. Expected: samples flow again.
    link.heal();
    let healed = Instant::now();
    within(Duration::from_secs(15), "samples after the heal", until_one_crosses(&publisher, &mut sub, &cmd)).await;
    eprintln!("link healed: samples again after {:.2} s", healed.elapsed().as_secs_f64());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_partition_stops_the_robot_within_half_a_second_and_it_drives_again_after_the_heal() {
    // Setup: the robot on one side; a commander driving it at 10 Hz on the other.
    let (a, b, link) = linked_pair().await;
    let keys = Keys::new("faults").unwrap();
    let stop = CancellationToken::new();
    let robot = tokio::spawn(socrates_robot::run(
        a.clone(),
        keys.clone(),
        robot_near_mom(),
        RobotConfig::default(),
        stop.clone(),
    ));
    let local = Node::new(a, keys.clone(), Service::Cli);
    let mut states = local.subscriber::<RobotState>(keys.robot_state(), 4096).await.unwrap();
    let commander = Node::new(b, keys.clone(), Service::Search);
    let publisher = commander.publisher::<VelocityCommand>(keys.cmd_velocity()).await.unwrap();
    let drive = {
        let stop = stop.clone();
        tokio::spawn(async move {
            let slow = VelocityCommand::new(CommandSource::Navigation, Twist2D { vx: 0.0, vy: 0.0, omega: 0.3 }, 300);
            while !stop.is_cancelled() {
                let _ = publisher.put(&slow).await;
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        })
    };
    let fresh = |s: &RobotState| s.command_fresh && s.velocity.omega.abs() > 0.01;
    within(Duration::from_secs(10), "the robot turning under command", async {
        while !fresh(&states.recv().await.unwrap().msg) {}
    })
    .await;

    // Fault: partition.
    link.cut();
    let cut = Instant::now();
    let cut_ns = socrates_proto::now_ns();
    // Expected: the robot stops within 0.5 s of the cut (nothing crosses after it, so its last
    // command arrived before; the 300 ms deadman ends it), timed by the states' own stamps (a
    // loaded test process reads them late, the robot stamps them when it publishes; both clocks
    // are this machine's). Not from the robot's last "fresh" state: that is the gate's own view,
    // and a gate that kept a command too long would move it along.
    let (last_fresh_ns, stopped_ns) = within(Duration::from_secs(5), "the robot to stop", async {
        let mut last_fresh_ns = None;
        loop {
            let s = states.recv().await.unwrap();
            if fresh(&s.msg) {
                last_fresh_ns = Some(s.msg.stamp_ns);
            } else if s.msg.velocity.omega.abs() < 1e-9 && !s.msg.command_fresh {
                return (last_fresh_ns, s.msg.stamp_ns);
            }
        }
    })
    .await;
    let stopped = Instant::now();
    let last_fresh_ns = last_fresh_ns.expect("a fresh state after the cut: commands queued before it");
    let stop_after = Duration::from_nanos(stopped_ns.saturating_sub(last_fresh_ns));
    let stop_after_cut = Duration::from_nanos(stopped_ns.saturating_sub(cut_ns));
    assert!(stop_after_cut <= Duration::from_millis(500), "stopped {stop_after_cut:?} after the cut");
    // Invariant: it stays stopped while cut, past the 3 s lease (the peers drop the session
    // and must reconnect after the heal).
    tokio::time::sleep(Duration::from_secs(4)).await;
    while let Some(s) = states.try_recv() {
        assert!(!fresh(&s.msg), "the robot moved during the partition");
    }

    // Heal. Expected: commands reach it again.
    link.heal();
    let healed = Instant::now();
    within(Duration::from_secs(15), "commands after the heal", async {
        while !fresh(&states.recv().await.unwrap().msg) {}
    })
    .await;
    eprintln!(
        "partition: stopped {:.0} ms after the cut by the stamps ({:.0} ms after the last fresh state; the test read it {:.0} ms after the cut); driving again {:.2} s after the heal",
        stop_after_cut.as_secs_f64() * 1e3,
        stop_after.as_secs_f64() * 1e3,
        (stopped - cut).as_secs_f64() * 1e3,
        healed.elapsed().as_secs_f64()
    );
    stop.cancel();
    drive.await.unwrap();
    within(Duration::from_secs(5), "robot shutdown", robot).await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_and_wrong_version_messages_on_every_key_are_rejected_and_counted() {
    // Setup: robot, perception and search services; a raw Zenoh session as the attacker.
    let (a, b) = session_pair().await;
    let keys = Keys::new("faults").unwrap();
    let services = spawn_services(&a, &keys, SimOracle::default(), SearchServiceConfig::new(maps()));
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    for s in [Service::Robot, Service::Perception, Service::Search] {
        node.wait_for(s, Duration::from_secs(10)).await.unwrap();
    }
    let mut robot_health = node.subscriber::<ServiceHealth>(keys.health(Service::Robot), 64).await.unwrap();

    // Fault: on every key, garbage without an attachment, a valid message from a future wire
    // version, a message of the wrong kind, and truncated bytes.
    let pubsub = [
        keys.robot_state().to_string(),
        keys.camera().to_string(),
        keys.scan().to_string(),
        keys.cmd_velocity().to_string(),
        keys.cmd_control().to_string(),
        keys.cmd_nav_goal().to_string(),
        keys.mission_status().to_string(),
        keys.mission_events().to_string(),
        keys.health(Service::Robot).to_string(),
    ];
    let estop = RobotControl::EStop { reason: "attack".into() };
    let wire = encode(&estop, &Meta::new::<RobotControl>("attacker/1", 0)).unwrap();
    let mut future = wire.attachment.clone();
    future[0] = 0xFF;
    future[1] = 0xFF;
    let vel = encode(
        &VelocityCommand::new(CommandSource::Navigation, Twist2D { vx: 1.0, vy: 0.0, omega: 0.0 }, 300),
        &Meta::new::<VelocityCommand>("attacker/1", 0),
    )
    .unwrap();
    for _ in 0..3 {
        for key in &pubsub {
            b.put(key.as_str(), vec![0xde, 0xad, 0xbe, 0xef]).await.unwrap();
            b.put(key.as_str(), wire.payload.clone()).attachment(future.clone()).await.unwrap();
            // A velocity command where an E-stop is expected, and the other way round.
            b.put(key.as_str(), vel.payload.clone()).attachment(wire.attachment.clone()).await.unwrap();
            b.put(key.as_str(), wire.payload[..1].to_vec()).attachment(wire.attachment.clone()).await.unwrap();
        }
        // The search and perception serve these two; nobody here serves the operator's or the
        // approach's, so those get no reply at all.
        for (key, served) in [
            (keys.svc_mission().to_string(), 1),
            (keys.svc_perception().to_string(), 1),
            (keys.svc_operator().to_string(), 0),
            (keys.svc_approach().to_string(), 0),
        ] {
            let replies = b.get(key.as_str()).payload(vec![1u8, 2, 3]).timeout(Duration::from_secs(2)).await.unwrap();
            let mut errors = 0;
            while let Ok(r) = replies.recv_async().await {
                // Whoever answers, answers with an error, never a value.
                assert!(r.result().is_err(), "{key}: a garbage query got a value");
                errors += 1;
            }
            // Silence would pass the check above: the queryable must say why it refused.
            assert_eq!(errors, served, "{key}: expected {served} error replies to a garbage query, got {errors}");
        }
    }

    // Expected: counted as rejected in the robot's health...
    let counted = within(Duration::from_secs(10), "the robot's rejection count", async {
        loop {
            let h = robot_health.recv().await.unwrap();
            if h.msg.rejected_messages >= 12 {
                return h.msg.rejected_messages;
            }
        }
    })
    .await;
    eprintln!("robot rejected {counted} messages");
    // ...and the robot was neither stopped nor moved by any of it.
    let state = node.latest::<RobotState>(keys.robot_state()).await.unwrap();
    let s = within(Duration::from_secs(5), "a robot state", async {
        loop {
            if let Some(s) = state.get() {
                return s.msg.clone();
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    assert!(!s.estopped && s.odometer_m < 0.01, "{s:?}");

    // Invariant: every service still serves valid requests.
    let bad_map = MissionRequest {
        mission_id: "after-attack".into(),
        appearance: "a blue shirt".into(),
        clue: "cooking".into(),
        map: "atlantis".into(),
        search: SearchMethod::Socrates,
        approach: ApproachMethod::Baseline,
    };
    let r = node
        .query::<MissionCommand, MissionReply>(
            keys.svc_mission(),
            &MissionCommand::Start(bad_map),
            Duration::from_secs(5),
        )
        .await;
    assert!(matches!(r, Ok(ref m) if matches!(m.msg, MissionReply::Rejected { .. })), "{r:?}");
    let control = node.publisher::<RobotControl>(keys.cmd_control()).await.unwrap();
    let mut state = state;
    within(Duration::from_secs(5), "a real E-stop after the attack", async {
        loop {
            control.put(&RobotControl::EStop { reason: "real".into() }).await.unwrap();
            if let Ok(Some(s)) = tokio::time::timeout(Duration::from_millis(100), state.next()).await {
                if s.msg.estopped {
                    return;
                }
            }
        }
    })
    .await;
    for s in [Service::Robot, Service::Perception, Service::Search] {
        assert!(node.is_alive(s, Duration::from_secs(1)).await, "{s} died");
    }
    shut_down(services).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_question_pending_when_the_console_is_lost_is_asked_again_when_a_console_returns() {
    // Setup: the robot near the mom, perception, search; a console on the other session.
    let (a, b) = session_pair().await;
    let keys = Keys::new("faults").unwrap();
    let oracle = socrates_tests::exact_oracle();
    let mut cfg = SearchServiceConfig::new(maps());
    cfg.operator_timeout = Duration::from_secs(60);
    let services = spawn_services(&a, &keys, oracle, cfg);
    let hash = socrates_console::hash_password(socrates_tests::console::PASSWORD).unwrap();
    let first_stop = CancellationToken::new();
    let (url1, first) = spawn_console(&b, &keys, &hash, &first_stop).await;
    let page = login(&url1, "ada").await;
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    let mut events = node.subscriber::<MissionEvent>(keys.mission_events(), 1024).await.unwrap();
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 1024).await.unwrap();
    node.wait_for(Service::Search, Duration::from_secs(10)).await.unwrap();
    let (code, body) = page
        .post(
            "/api/mission/start",
            json!({ "appearance": "wearing a blue shirt with white hair", "clue": "mom and cooking for dinner", "map": "house", "approach": "baseline" }),
        )
        .await;
    assert_eq!(code, StatusCode::OK, "{body}");
    let pending = |page: socrates_tests::console::Page| async move {
        loop {
            let s: Value = page.get("/api/state").await.json().await.unwrap();
            if let Some(q) = s["questions"].as_array().and_then(|q| q.first()) {
                return q["question_id"].as_str().unwrap().to_owned();
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    };
    let asked = within(Duration::from_secs(60), "the question on the first console", pending(page.clone())).await;

    // Fault: the console goes away with the question pending.
    first_stop.cancel();
    within(Duration::from_secs(10), "the first console stopping", first).await.unwrap().unwrap();
    let lost = Instant::now();
    within(Duration::from_secs(10), "the search noticing", async {
        loop {
            if events.recv().await.unwrap().msg.kind == EventKind::OperatorLost {
                return;
            }
        }
    })
    .await;
    // Expected: a console that comes back gets the same question, and its answer counts.
    let second_stop = CancellationToken::new();
    let (url2, second) = spawn_console(&b, &keys, &hash, &second_stop).await;
    let page2 = login(&url2, "bob").await;
    let again = within(Duration::from_secs(20), "the question again on the new console", pending(page2.clone())).await;
    assert_eq!(again, asked, "a different question was asked");
    eprintln!("console lost: the question was asked again {:.2} s after the loss", lost.elapsed().as_secs_f64());
    let (code, body) = page2.post(&format!("/api/questions/{again}/answer"), json!({ "is_target": true })).await;
    assert_eq!(code, StatusCode::OK, "{body}");
    // Invariant: the mission goes on from where it was and succeeds, nothing counted twice.
    let done = within(Duration::from_secs(30), "the mission's end", async {
        loop {
            let s = status.recv().await.unwrap().msg;
            if matches!(s.phase, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled) {
                return s;
            }
        }
    })
    .await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}");
    assert_eq!(done.false_detections, 0);
    second_stop.cancel();
    within(Duration::from_secs(10), "console shutdown", second).await.unwrap().unwrap();
    shut_down(services).await;
}

// ------------------------------------------------------------------ whole missions under faults

/// A mission's observer: starts it and follows its status and events.
struct Observer {
    node: Node,
    status: socrates_runtime::Subscriber<MissionStatus>,
    events: socrates_runtime::Subscriber<MissionEvent>,
    /// Every event seen, in order, with when it arrived.
    seen: Vec<(Instant, MissionEvent)>,
}

impl Observer {
    async fn new(session: &zenoh::Session, keys: &Keys) -> Self {
        let node = Node::new(session.clone(), keys.clone(), Service::Cli);
        let status = node.subscriber::<MissionStatus>(keys.mission_status(), 4096).await.unwrap();
        let events = node.subscriber::<MissionEvent>(keys.mission_events(), 4096).await.unwrap();
        Self { node, status, events, seen: Vec::new() }
    }

    /// Starts the mom's mission (no approach service: it ends when she is confirmed).
    async fn start(&self, id: &str) {
        self.node.wait_for(Service::Search, Duration::from_secs(20)).await.unwrap();
        let req = socrates_tests::mom_request(id);
        let reply = self
            .node
            .query::<MissionCommand, MissionReply>(
                self.node.keys().svc_mission(),
                &MissionCommand::Start(req),
                Duration::from_secs(10),
            )
            .await
            .unwrap();
        assert!(matches!(reply.msg, MissionReply::Accepted { .. }), "{:?}", reply.msg);
    }

    /// Waits for an event of `kind` (recording every event on the way).
    async fn event(&mut self, kind: EventKind, limit: Duration) -> MissionEvent {
        within(limit, kind.name(), async {
            loop {
                let e = self.events.recv().await.unwrap().msg;
                self.seen.push((Instant::now(), e.clone()));
                if e.kind == kind {
                    return e;
                }
            }
        })
        .await
    }

    /// Waits for the mission's end; returns the final status.
    async fn end(&mut self, limit: Duration) -> MissionStatus {
        let deadline = tokio::time::Instant::now() + limit;
        let mut last = None;
        loop {
            tokio::select! {
                _ = tokio::time::sleep_until(deadline) => {
                    let log: Vec<String> = self.seen.iter().map(|(_, e)| format!("{} {}", e.kind, e.message)).collect();
                    panic!("the mission did not end within {limit:?}; last status {last:?}; events:\n{}", log.join("\n"));
                }
                e = self.events.recv() => {
                    if let Some(e) = e { self.seen.push((Instant::now(), e.msg)); }
                }
                s = self.status.recv() => {
                    let s = s.unwrap().msg;
                    if matches!(s.phase, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled) {
                        while let Some(e) = self.events.try_recv() {
                            self.seen.push((Instant::now(), e.msg));
                        }
                        return s;
                    }
                    last = Some((s.phase, s.path_length_m));
                }
            }
        }
    }

    /// Starts mission `id` (the search takes it) and cancels it at once (accepted).
    async fn start_and_cancel(&self, id: &str) {
        self.start(id).await;
        let cancel = MissionCommand::Cancel { mission_id: id.into() };
        let reply = self
            .node
            .query::<MissionCommand, MissionReply>(self.node.keys().svc_mission(), &cancel, Duration::from_secs(10))
            .await
            .unwrap();
        assert!(matches!(reply.msg, MissionReply::Accepted { .. }), "{:?}", reply.msg);
    }

    fn kinds_since(&self, since: Instant) -> Vec<EventKind> {
        self.seen.iter().filter(|(t, _)| *t >= since).map(|(_, e)| e.kind).collect()
    }
}

/// The first state stamped after `since_ns` that shows the robot still with no command applied
/// (within 5 s).
async fn stopped_since(states: &mut socrates_runtime::Subscriber<RobotState>, since_ns: u64) -> RobotState {
    within(Duration::from_secs(5), "the robot to stop", async {
        loop {
            let s = states.recv().await.unwrap().msg;
            let still = s.velocity.vx.abs() < 1e-9 && s.velocity.omega.abs() < 1e-9;
            if s.stamp_ns > since_ns && !s.command_fresh && still {
                break s;
            }
        }
    })
    .await
}

fn house() -> socrates_map::AnnotatedMap {
    socrates_map::AnnotatedMap::load(maps().join("house")).unwrap()
}

/// Where the mission tests start: the living room, facing away from the kitchen, so the search
/// drives (and the faults land mid-search) before it can see the mom.
fn robot_in_the_living_room() -> SimRobot {
    let mut cfg = SimConfig::new(maps().join("house"));
    cfg.start = Some(Pose2D::new(12.0, 3.0, 0.0));
    SimRobot::new(&cfg).unwrap()
}

/// The laptop's services on `session`: the robot in the living room, the search with `priors`,
/// and a simulated operator who confirms only the mom.
fn spawn_laptop(
    session: &zenoh::Session,
    keys: &Keys,
    priors: PriorEngine,
    stop: &CancellationToken,
) -> Vec<tokio::task::JoinHandle<()>> {
    let mut tasks = spawn_search_and_operator(session, keys, priors, stop);
    tasks.push(spawn_robot(session, keys, stop));
    tasks
}

/// The robot in the living room.
fn spawn_robot(session: &zenoh::Session, keys: &Keys, stop: &CancellationToken) -> tokio::task::JoinHandle<()> {
    let robot = tokio::spawn(socrates_robot::run(
        session.clone(),
        keys.clone(),
        robot_in_the_living_room(),
        RobotConfig::default(),
        stop.clone(),
    ));
    tokio::spawn(async move { robot.await.unwrap().unwrap() })
}

/// The search with `priors`, and a simulated operator who confirms only the mom.
fn spawn_search_and_operator(
    session: &zenoh::Session,
    keys: &Keys,
    priors: PriorEngine,
    stop: &CancellationToken,
) -> Vec<tokio::task::JoinHandle<()>> {
    let search = tokio::spawn(socrates_search::service::run(
        session.clone(),
        keys.clone(),
        SearchServiceConfig::new(maps()),
        priors,
        stop.clone(),
    ));
    let operator = tokio::spawn(socrates_search::operator::serve(
        session.clone(),
        keys.clone(),
        Arc::new(socrates_search::operator::SimOperator::new(&house(), Some("mom".into()))),
        stop.clone(),
    ));
    vec![
        tokio::spawn(async move { search.await.unwrap().unwrap() }),
        tokio::spawn(async move { operator.await.unwrap().unwrap() }),
    ]
}

/// Perception with an exact oracle (no misreads: these tests are about the network).
fn spawn_perception(session: &zenoh::Session, keys: &Keys, stop: &CancellationToken) -> tokio::task::JoinHandle<()> {
    let oracle = socrates_tests::exact_oracle();
    let t =
        tokio::spawn(socrates_perception::service::run(session.clone(), keys.clone(), Arc::new(oracle), stop.clone()));
    tokio::spawn(async move { t.await.unwrap().unwrap() })
}

async fn join_all(stop: &CancellationToken, tasks: Vec<tokio::task::JoinHandle<()>>) {
    stop.cancel();
    for t in tasks {
        within(Duration::from_secs(10), "service shutdown", t).await.unwrap();
    }
}

/// Events that need perception's answers: none may appear while it is down.
const PERCEIVED: [EventKind; 4] =
    [EventKind::PersonSeen, EventKind::Appearance, EventKind::OperatorAnswer, EventKind::Found];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn perception_killed_mid_search_is_waited_for_and_the_mission_still_succeeds() {
    // Setup: robot, search and operator on the laptop; perception on the workstation.
    let (laptop, workstation) = session_pair().await;
    let keys = Keys::new("faults-perception").unwrap();
    let stop = CancellationToken::new();
    let tasks = spawn_laptop(&laptop, &keys, PriorEngine::default(), &stop);
    let perception_stop = CancellationToken::new();
    let perception = spawn_perception(&workstation, &keys, &perception_stop);
    let mut obs = Observer::new(&laptop, &keys).await;
    obs.node.wait_for(Service::Perception, Duration::from_secs(10)).await.unwrap();
    obs.start("perception-killed").await;
    obs.event(EventKind::AreaSelected, Duration::from_secs(30)).await;

    // Fault: perception dies mid-search.
    perception_stop.cancel();
    within(Duration::from_secs(10), "perception stopping", perception).await.unwrap();
    let killed = Instant::now();
    // Expected: the search notices and waits, and invents nothing meanwhile.
    obs.event(EventKind::PerceptionDown, Duration::from_secs(30)).await;
    let noticed = killed.elapsed();
    tokio::time::sleep(Duration::from_secs(3)).await;
    while let Some(e) = obs.events.try_recv() {
        obs.seen.push((Instant::now(), e.msg));
    }
    let during: Vec<EventKind> = obs.kinds_since(killed);
    assert!(during.iter().all(|k| !PERCEIVED.contains(k)), "events while perception was down: {during:?}");
    // Every status published since the start, not only the oldest queued one: none may be an end.
    let mut statuses = Vec::new();
    while let Some(s) = obs.status.try_recv() {
        statuses.push(s.msg.phase);
    }
    assert!(!statuses.is_empty(), "no mission status arrived while perception was down");
    assert!(
        statuses.iter().all(|p| !matches!(p, MissionPhase::Succeeded | MissionPhase::Failed { .. })),
        "the mission ended while perception was down: {statuses:?}"
    );

    // Recovery: perception returns; the mission carries on and succeeds.
    let perception_stop = CancellationToken::new();
    let perception = spawn_perception(&workstation, &keys, &perception_stop);
    let back = Instant::now();
    let seen = obs.event(EventKind::PersonSeen, Duration::from_secs(60)).await;
    let resumed = back.elapsed();
    let done = obs.end(Duration::from_secs(90)).await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}");
    // Invariant: nothing lost or counted twice.
    assert_eq!(done.false_detections, 0, "{done:?}");
    assert!(done.path_length_m > 0.0);
    eprintln!(
        "perception killed: noticed {:.2} s after the kill; a person seen again {:.2} s after it returned ({}); mission Succeeded, {:.1} m, 0 false detections",
        noticed.as_secs_f64(),
        resumed.as_secs_f64(),
        seen.message,
        done.path_length_m
    );
    join_all(&perception_stop, vec![perception]).await;
    join_all(&stop, tasks).await;
}

/// Setup: a mission under way → Fault: the robot service dies mid-drive → Expected: the
/// mission fails within seconds with a reason that names the robot, instead of waiting forever
/// for a robot that is gone → Invariant: the search is free again, and once a robot is back a
/// new mission is accepted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_killed_mid_search_fails_the_mission_with_the_reason_and_the_search_takes_the_next() {
    let (laptop, workstation) = session_pair().await;
    let keys = Keys::new("faults-robot").unwrap();
    let stop = CancellationToken::new();
    let mut tasks = spawn_search_and_operator(&laptop, &keys, PriorEngine::default(), &stop);
    tasks.push(spawn_perception(&workstation, &keys, &stop));
    let robot_stop = CancellationToken::new();
    let robot = spawn_robot(&laptop, &keys, &robot_stop);
    let mut obs = Observer::new(&workstation, &keys).await;
    obs.node.wait_for(Service::Robot, Duration::from_secs(10)).await.unwrap();
    obs.start("robot-killed").await;
    obs.event(EventKind::AreaSelected, Duration::from_secs(30)).await;

    robot_stop.cancel();
    within(Duration::from_secs(10), "the robot stopping", robot).await.unwrap();
    let killed = Instant::now();
    let done = obs.end(Duration::from_secs(30)).await;
    let noticed = killed.elapsed();
    let MissionPhase::Failed { reason } = &done.phase else { panic!("{done:?}") };
    assert!(reason.contains("robot"), "the reason does not name the robot: {reason}");
    let after: Vec<EventKind> = obs.kinds_since(killed);
    assert!(after.iter().all(|k| !PERCEIVED.contains(k)), "events after the robot died: {after:?}");

    // A robot again: the search takes a new mission (and is cancelled here; finding is tested elsewhere).
    tasks.push(spawn_robot(&laptop, &keys, &stop));
    obs.node.wait_for(Service::Robot, Duration::from_secs(10)).await.unwrap();
    obs.start_and_cancel("robot-back").await;
    eprintln!("robot killed: the mission failed {:.2} s later: {reason}", noticed.as_secs_f64());
    join_all(&stop, tasks).await;
}

/// Setup: a mission driving the robot → Fault: the search service dies (its operator with
/// it) → Expected: the robot stops within 0.5 s of the death (the 300 ms deadman ends the last
/// command), and nothing drives it after → Invariant: a search service started again takes a
/// new mission.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_search_killed_mid_drive_leaves_the_robot_stopped_and_a_new_search_takes_missions() {
    let (laptop, workstation) = session_pair().await;
    let keys = Keys::new("faults-search").unwrap();
    let stop = CancellationToken::new();
    let mut tasks = vec![spawn_robot(&laptop, &keys, &stop), spawn_perception(&workstation, &keys, &stop)];
    let search_stop = CancellationToken::new();
    let search = spawn_search_and_operator(&laptop, &keys, PriorEngine::default(), &search_stop);
    let mut obs = Observer::new(&workstation, &keys).await;
    let mut states = obs.node.subscriber::<RobotState>(keys.robot_state(), 4096).await.unwrap();
    obs.node.wait_for(Service::Perception, Duration::from_secs(10)).await.unwrap();
    obs.start("search-killed").await;
    obs.event(EventKind::AreaSelected, Duration::from_secs(30)).await;
    let moving = |s: &RobotState| s.command_fresh && (s.velocity.vx.abs() > 0.01 || s.velocity.omega.abs() > 0.01);
    within(Duration::from_secs(20), "the search driving the robot", async {
        while !moving(&states.recv().await.unwrap().msg) {}
    })
    .await;

    // Timed from before the kill: an upper bound on the robot's reaction.
    let killed_ns = socrates_proto::now_ns();
    search_stop.cancel();
    for t in search {
        within(Duration::from_secs(10), "the search stopping", t).await.unwrap();
    }
    let stopped = stopped_since(&mut states, killed_ns).await;
    let stop_after = Duration::from_nanos(stopped.stamp_ns - killed_ns);
    assert!(stop_after <= Duration::from_millis(500), "stopped {stop_after:?} after the search died");
    // Nobody drives it afterwards: every later state is still.
    tokio::time::sleep(Duration::from_secs(2)).await;
    while let Some(s) = states.try_recv() {
        assert!(!moving(&s.msg), "moved after the search died: {:?}", s.msg);
    }

    tasks.extend(spawn_search_and_operator(&laptop, &keys, PriorEngine::default(), &stop));
    obs.start_and_cancel("search-back").await;
    eprintln!("search killed: the robot stopped {:.0} ms after it, by the stamps", stop_after.as_secs_f64() * 1e3);
    join_all(&stop, tasks).await;
}

/// Setup: a mission whose approach is driving the robot → Fault: the approach service dies →
/// Expected: the robot stops within 0.5 s of the death, and the mission fails at once with
/// `approach_failed` naming the approach service, not after the approach's two-minute timeout.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_approach_killed_mid_approach_fails_the_mission_and_the_robot_stops() {
    let (mut rig, approach, approach_stop) = ApproachRig::driving("faults-approach", "approach-killed").await;
    let (obs, states) = (&mut rig.obs, &mut rig.states);

    let killed_ns = socrates_proto::now_ns();
    let killed = Instant::now();
    approach_stop.cancel();
    within(Duration::from_secs(10), "the approach stopping", approach).await.unwrap().unwrap();
    let stopped = stopped_since(states, killed_ns).await;
    let stop_after = Duration::from_nanos(stopped.stamp_ns - killed_ns);
    assert!(stop_after <= Duration::from_millis(500), "stopped {stop_after:?} after the approach died");
    let done = obs.end(Duration::from_secs(20)).await;
    let ended = killed.elapsed();
    let MissionPhase::Failed { reason } = &done.phase else { panic!("{done:?}") };
    assert!(reason.contains("approach"), "the reason does not name the approach: {reason}");
    assert!(obs.seen.iter().any(|(_, e)| e.kind == EventKind::ApproachFailed), "no approach_failed event");
    eprintln!(
        "approach killed: the robot stopped {:.0} ms after it; the mission failed {:.2} s after it: {reason}",
        stop_after.as_secs_f64() * 1e3,
        ended.as_secs_f64()
    );
    join_all(&rig.stop, rig.tasks).await;
}

/// The laptop (robot, search, simulated operator, approach service) and perception, with the
/// mom's mission started and the approach driving the robot towards her.
struct ApproachRig {
    obs: Observer,
    states: socrates_runtime::Subscriber<RobotState>,
    keys: Keys,
    stop: CancellationToken,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl ApproachRig {
    /// Returns the rig, the approach service's task and the token that kills it alone.
    async fn driving(
        prefix: &str,
        mission_id: &str,
    ) -> (Self, tokio::task::JoinHandle<Result<(), socrates_runtime::RuntimeError>>, CancellationToken) {
        let (laptop, workstation) = session_pair().await;
        let keys = Keys::new(prefix).unwrap();
        let stop = CancellationToken::new();
        let mut tasks = spawn_laptop(&laptop, &keys, PriorEngine::default(), &stop);
        tasks.push(spawn_perception(&workstation, &keys, &stop));
        let learned = socrates_tests::shipped_learned_reward();
        let approach_stop = CancellationToken::new();
        let approach = tokio::spawn(socrates_approach::service::run(
            laptop.clone(),
            keys.clone(),
            socrates_approach::service::ApproachServiceConfig::new(maps()),
            Arc::new(learned),
            None,
            approach_stop.clone(),
        ));
        let obs = Observer::new(&workstation, &keys).await;
        let mut states = obs.node.subscriber::<RobotState>(keys.robot_state(), 4096).await.unwrap();
        obs.node.wait_for(Service::Perception, Duration::from_secs(10)).await.unwrap();
        obs.node.wait_for(Service::Approach, Duration::from_secs(10)).await.unwrap();
        obs.start(mission_id).await;
        let driving = |s: &RobotState| s.driver == Some(CommandSource::Approach) && s.command_fresh;
        within(Duration::from_secs(120), "the approach driving the robot", async {
            while !driving(&states.recv().await.unwrap().msg) {}
        })
        .await;
        (Self { obs, states, keys, stop, tasks }, approach, approach_stop)
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_cancelled_during_the_approach_cancels_the_approach_and_the_robot_stops() {
    // Setup: the approach is driving the robot to the mom.
    let (mut rig, approach, approach_stop) = ApproachRig::driving("faults-approach-cancel", "approach-cancelled").await;
    // Fault: the operator cancels the mission.
    let cancelled_ns = socrates_proto::now_ns();
    let cancelled = Instant::now();
    let cancel = MissionCommand::Cancel { mission_id: "approach-cancelled".into() };
    let reply = rig
        .obs
        .node
        .query::<MissionCommand, MissionReply>(rig.keys.svc_mission(), &cancel, Duration::from_secs(10))
        .await
        .unwrap();
    assert!(matches!(reply.msg, MissionReply::Accepted { .. }), "{:?}", reply.msg);
    // Expected: the mission ends cancelled (not failed, not succeeded), saying it was during
    // the approach, and the robot stops.
    let done = rig.obs.end(Duration::from_secs(10)).await;
    let ended = cancelled.elapsed();
    assert_eq!(done.phase, MissionPhase::Cancelled, "{done:?}");
    let said = rig.obs.seen.iter().find(|(_, e)| e.kind == EventKind::Cancelled).map(|(_, e)| e.message.clone());
    assert!(said.as_deref().is_some_and(|m| m.contains("during the approach")), "cancel event: {said:?}");
    assert!(!rig.obs.seen.iter().any(|(_, e)| e.kind == EventKind::ApproachDone), "the approach still arrived");
    let stopped = stopped_since(&mut rig.states, cancelled_ns).await;
    let stop_after = Duration::from_nanos(stopped.stamp_ns - cancelled_ns);
    assert!(stop_after <= Duration::from_millis(1000), "stopped {stop_after:?} after the cancel");
    // Invariant: the approach service let go of the mission (a cancel of it now finds nothing
    // running) and nothing drives the robot on.
    let again = rig
        .obs
        .node
        .query::<socrates_proto::ApproachCommand, socrates_proto::ApproachReply>(
            rig.keys.svc_approach(),
            &socrates_proto::ApproachCommand::Cancel { mission_id: "approach-cancelled".into() },
            Duration::from_secs(5),
        )
        .await
        .unwrap();
    assert!(
        matches!(&again.msg, socrates_proto::ApproachReply::Rejected { reason } if reason.contains("no approach running")),
        "the approach is still running: {:?}",
        again.msg
    );
    let quiet_from = socrates_proto::now_ns();
    tokio::time::sleep(Duration::from_millis(800)).await;
    while let Some(s) = rig.states.try_recv() {
        let s = s.msg;
        if s.stamp_ns > quiet_from {
            assert!(!s.command_fresh && s.velocity == Twist2D::ZERO, "driven after the cancel: {s:?}");
        }
    }
    eprintln!(
        "cancelled during the approach: the robot stopped {:.0} ms after the cancel, the mission ended {:.2} s after it",
        stop_after.as_secs_f64() * 1e3,
        ended.as_secs_f64()
    );
    approach_stop.cancel();
    within(Duration::from_secs(10), "the approach stopping", approach).await.unwrap().unwrap();
    join_all(&rig.stop, rig.tasks).await;
}

/// An LLM endpoint that accepts connections and never answers.
async fn hanging_llm() -> (u16, tokio::task::JoinHandle<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    let task = tokio::spawn(async move {
        let mut held = Vec::new();
        while let Ok((s, _)) = listener.accept().await {
            held.push(s);
        }
    });
    (port, task)
}

/// A search whose LLM is at `port` (1 s per request, one retry), with the sentence embeddings.
fn priors_with_llm(port: u16) -> PriorEngine {
    let embedder = socrates_vision::embed::SentenceEmbedder::from_env()
        .expect("the LLM fallback needs the embedding prior: set SOCRATES_EMBEDDINGS and ORT_DYLIB_PATH (deploy/fetch-models.sh)");
    let mut cfg = socrates_llm::LlmConfig::new(format!("http://127.0.0.1:{port}/v1"), "test-model");
    cfg.timeout = Duration::from_secs(1);
    cfg.retries = 1;
    cfg.backoff = Duration::from_millis(50);
    cfg.cache_dir = None;
    PriorEngine {
        embedder: Some(Arc::new(embedder)),
        llm: Some(socrates_llm::ChatClient::new(cfg).unwrap()),
        ..Default::default()
    }
}

/// Setup → the LLM at `port` is down or hangs → Expected: the embedding prior, named in the
/// prior event, within a few seconds → Invariant: the mission succeeds.
async fn mission_with_a_broken_llm(port: u16, what: &str) {
    let (laptop, workstation) = session_pair().await;
    let keys = Keys::new(&format!("faults-llm-{what}")).unwrap();
    let stop = CancellationToken::new();
    let mut tasks = spawn_laptop(&laptop, &keys, priors_with_llm(port), &stop);
    tasks.push(spawn_perception(&workstation, &keys, &stop));
    let mut obs = Observer::new(&laptop, &keys).await;
    obs.node.wait_for(Service::Perception, Duration::from_secs(10)).await.unwrap();
    let started = Instant::now();
    obs.start(&format!("llm-{what}")).await;
    let fallback = obs.event(EventKind::PriorFallback, Duration::from_secs(20)).await;
    let decided = started.elapsed();
    assert!(
        fallback.message.contains("LLM failed") && fallback.message.contains("embedding prior instead"),
        "{what}: {}",
        fallback.message
    );
    // Two 1 s attempts and a backoff, not a stalled mission.
    assert!(decided < Duration::from_secs(8), "{what}: the prior took {decided:?}");
    let prior = obs.event(EventKind::Prior, Duration::from_secs(10)).await;
    assert!(prior.message.starts_with("Embedding prior"), "{what}: {}", prior.message);
    let area = obs.event(EventKind::AreaSelected, Duration::from_secs(10)).await;
    assert!(area.message.contains("kitchen"), "{what}: {}", area.message);
    let done = obs.end(Duration::from_secs(90)).await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{what}: {done:?}");
    assert_eq!(done.prior_source, Some(socrates_proto::PriorSource::Embedding), "{what}: {done:?}");
    eprintln!(
        "LLM {what}: embedding prior after {:.2} s ({}; {}); mission Succeeded in {:.1} s",
        decided.as_secs_f64(),
        fallback.message,
        prior.message,
        started.elapsed().as_secs_f64()
    );
    join_all(&stop, tasks).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_llm_that_is_down_falls_back_to_the_embedding_prior_and_the_mission_succeeds() {
    // Nothing listens on a port just freed.
    mission_with_a_broken_llm(free_port(), "down").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_llm_that_hangs_falls_back_to_the_embedding_prior_and_the_mission_succeeds() {
    let (port, server) = hanging_llm().await;
    mission_with_a_broken_llm(port, "hanging").await;
    server.abort();
}

fn client_of(router: u16) -> socrates_runtime::CommonArgs {
    let mut args = socrates_runtime::CommonArgs {
        mode: Some(socrates_runtime::Mode::Client),
        connect: vec![format!("tcp/127.0.0.1:{router}")],
        robot: "test".into(),
        ..Default::default()
    };
    fast_failure_detection(&mut args);
    args
}

async fn open_router(port: u16) -> zenoh::Session {
    let args = socrates_runtime::CommonArgs {
        mode: Some(socrates_runtime::Mode::Router),
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        robot: "test".into(),
        ..Default::default()
    };
    // The old router's socket may linger a moment.
    within(Duration::from_secs(10), "the router opening", async {
        loop {
            match args.open_session().await {
                Ok(s) => return s,
                Err(e) => {
                    eprintln!("router not open yet: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_router_restart_mid_mission_reconnects_every_service_and_the_mission_continues() {
    // Setup: a router; the laptop's services, perception and an observer are its clients.
    let port = free_port();
    let router = open_router(port).await;
    let keys = Keys::new("faults-router").unwrap();
    let laptop = client_of(port).open_session().await.unwrap();
    let workstation = client_of(port).open_session().await.unwrap();
    let watcher = client_of(port).open_session().await.unwrap();
    let stop = CancellationToken::new();
    let mut tasks = spawn_laptop(&laptop, &keys, PriorEngine::default(), &stop);
    tasks.push(spawn_perception(&workstation, &keys, &stop));
    let mut obs = Observer::new(&watcher, &keys).await;
    obs.node.wait_for(Service::Perception, Duration::from_secs(10)).await.unwrap();
    obs.start("router-restart").await;
    obs.event(EventKind::AreaSelected, Duration::from_secs(30)).await;

    // Fault: the router goes away for a second and comes back on the same port.
    router.close().await.unwrap();
    let down = Instant::now();
    tokio::time::sleep(Duration::from_secs(1)).await;
    let router = open_router(port).await;
    let up = Instant::now();
    // Expected: every service's token is visible again through the new router.
    within(Duration::from_secs(20), "every service back", async {
        loop {
            let mut all = true;
            for s in [Service::Robot, Service::Perception, Service::Search, Service::Operator] {
                all &= obs.node.is_alive(s, Duration::from_millis(300)).await;
            }
            if all {
                return;
            }
        }
    })
    .await;
    let reconnected = up.elapsed();
    // Invariant: the mission was not lost: it goes on and succeeds, nothing counted twice.
    let done = obs.end(Duration::from_secs(120)).await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?} after {:?}", obs.kinds_since(down));
    assert_eq!(done.false_detections, 0, "{done:?}");
    eprintln!(
        "router restart: down {:.2} s; every service visible again {:.2} s after it came back; mission Succeeded ({:.1} m, events after the restart: {:?})",
        (up - down).as_secs_f64(),
        reconnected.as_secs_f64(),
        done.path_length_m,
        obs.kinds_since(down)
    );
    join_all(&stop, tasks).await;
    router.close().await.unwrap();
}

/// The median round trip of five perception queries from `node` (a one-pixel frame the oracle
/// answers at once): what the link itself costs a query, whatever the mission does.
async fn perception_round_trip(node: &Node, keys: &Keys) -> Duration {
    use socrates_proto::{Image, ImageEncoding, PerceptionInput, PerceptionReply, PerceptionRequest};
    let image = Image { encoding: ImageEncoding::Rgb8, width: 1, height: 1, data: vec![1, 2, 3] };
    let probe = PerceptionRequest::Detect { inputs: vec![PerceptionInput { image, sim_truth: Some(Vec::new()) }] };
    let mut took = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        node.query::<PerceptionRequest, PerceptionReply>(keys.svc_perception(), &probe, Duration::from_secs(10))
            .await
            .expect("a probe reply across the link");
        took.push(t.elapsed());
    }
    took.sort();
    took[2]
}

/// One mom mission with perception across a [`ChaosLink`]; `faults` adds 150 ± 50 ms delay each
/// way and 5 % packet loss on the link. Returns the mission's duration, a perception query's
/// round trip on the link (measured just before the mission) and the final status.
async fn mission_across_the_workstation_link(faults: bool) -> (Duration, Duration, MissionStatus) {
    let (laptop, workstation, link) = linked_pair().await;
    let name = if faults { "slow" } else { "clean" };
    let keys = Keys::new(&format!("faults-link-{name}")).unwrap();
    let stop = CancellationToken::new();
    let mut tasks = spawn_laptop(&laptop, &keys, PriorEngine::default(), &stop);
    tasks.push(spawn_perception(&workstation, &keys, &stop));
    let mut obs = Observer::new(&laptop, &keys).await;
    obs.node.wait_for(Service::Perception, Duration::from_secs(10)).await.unwrap();
    let _loss = if faults {
        link.set_delay(Duration::from_millis(150), Duration::from_millis(50));
        match socrates_tests::PacketLoss::on_port(link.port, 5) {
            Ok(l) => Some(l),
            Err(e) if std::env::var_os("SOCRATES_REQUIRE_NETFAULTS").is_none() => {
                eprintln!("SKIPPED the 5 % loss (delay only): {e}");
                None
            }
            Err(e) => panic!("SOCRATES_REQUIRE_NETFAULTS is set but the loss rule failed: {e}"),
        }
    } else {
        None
    };
    let round_trip = perception_round_trip(&obs.node, &keys).await;
    let started = Instant::now();
    obs.start(&format!("link-{name}")).await;
    let done = obs.end(Duration::from_secs(150)).await;
    let took = started.elapsed();
    join_all(&stop, tasks).await;
    (took, round_trip, done)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn delay_and_loss_on_the_workstation_link_slow_a_mission_but_it_still_succeeds() {
    // Setup: the same mission on a clean link, for reference.
    let (clean, clean_rtt, reference) = mission_across_the_workstation_link(false).await;
    assert_eq!(reference.phase, MissionPhase::Succeeded, "{reference:?}");
    // Fault: 150 ± 50 ms each way and 5 % loss between the laptop and the workstation.
    let (slow, slow_rtt, done) = mission_across_the_workstation_link(true).await;
    // Expected: it still succeeds; Invariant: no false detection from a late or lost reply.
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}");
    assert_eq!(done.false_detections, 0, "{done:?}");
    eprintln!(
        "delay 150 ± 50 ms + 5 % loss: a perception query {:.0} ms (clean {:.0} ms); mission {:.1} s ({:.1} m) vs {:.1} s ({:.1} m) on a clean link: {:+.1} s",
        slow_rtt.as_secs_f64() * 1e3,
        clean_rtt.as_secs_f64() * 1e3,
        slow.as_secs_f64(),
        done.path_length_m,
        clean.as_secs_f64(),
        reference.path_length_m,
        slow.as_secs_f64() - clean.as_secs_f64()
    );
    // The faults reached the link: a query crosses it twice, each way held at least 100 ms.
    // (Comparing the two missions' times says less: a mission's route, and so its time, can
    // differ from run to run by more than the delay costs; a CI run saw the clean one drive
    // 11.8 m in 60 s and the delayed one 5.5 m in 57 s.)
    assert!(slow_rtt >= Duration::from_millis(200), "a query across the faulty link took {slow_rtt:?}");
    assert!(slow_rtt > clean_rtt, "faulty {slow_rtt:?} against clean {clean_rtt:?}");
    // Bounded: the faults cost time but not a detour: late replies must not send the robot
    // somewhere else. The clean link's own route varies from run to run (5.5, 11.8 and 16.1 m
    // seen), so the bound is the longer of this run's clean route and the longest seen, plus
    // half again and 5 m: well short of a tour of the house.
    const LONGEST_CLEAN_ROUTE_M: f64 = 16.1;
    assert!(
        done.path_length_m <= 1.5 * reference.path_length_m.max(LONGEST_CLEAN_ROUTE_M) + 5.0,
        "the delayed mission drove {:.1} m against {:.1} m on a clean link",
        done.path_length_m,
        reference.path_length_m
    );
}
