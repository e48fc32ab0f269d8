//! The search service over real Zenoh, in real time: robot (simulator), perception (sim
//! oracle), search and a sim operator as separate services on two sessions. A mission finds
//! its person; bad starts are refused with reasons; a mission survives a perception service
//! that is down (waits for its liveliness, then resumes) and an operator who never answers
//! (the candidate is skipped), and can be paused, resumed and cancelled.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use socrates_map::AnnotatedMap;
use socrates_proto::EventKind;
use socrates_proto::{
    ApproachMethod, Keys, MissionCommand, MissionEvent, MissionPhase, MissionReply, MissionRequest, MissionStatus,
    Pose2D, SearchMethod, Service, VelocityCommand,
};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, Node, QueryError, Subscriber};
use socrates_search::operator::SimOperator;
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::{mom_request, session_pair, within};

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps")
}

/// The robot in the kitchen, 2.8 m from the mom, facing away from her.
fn robot_near_mom() -> SimRobot {
    let mut cfg = SimConfig::new(maps().join("house"));
    cfg.start = Some(Pose2D::new(3.5, 2.5, -1.5));
    SimRobot::new(&cfg).unwrap()
}

fn exact_oracle() -> Arc<dyn socrates_perception::PerceptionBackend> {
    Arc::new(socrates_tests::exact_oracle())
}

type Task = tokio::task::JoinHandle<Result<(), socrates_runtime::RuntimeError>>;

/// The robot service on `session` with the default rates.
fn spawn_robot(
    session: &zenoh::Session,
    keys: &Keys,
    backend: SimRobot,
    stop: &CancellationToken,
) -> tokio::task::JoinHandle<Result<(), socrates_robot::RobotError>> {
    tokio::spawn(socrates_robot::run(session.clone(), keys.clone(), backend, RobotConfig::default(), stop.clone()))
}

fn spawn_perception(
    session: &zenoh::Session,
    keys: &Keys,
    backend: Arc<dyn socrates_perception::PerceptionBackend>,
    stop: &CancellationToken,
) -> Task {
    tokio::spawn(socrates_perception::service::run(session.clone(), keys.clone(), backend, stop.clone()))
}

fn spawn_search(
    session: &zenoh::Session,
    keys: &Keys,
    cfg: SearchServiceConfig,
    priors: PriorEngine,
    stop: &CancellationToken,
) -> Task {
    tokio::spawn(socrates_search::service::run(session.clone(), keys.clone(), cfg, priors, stop.clone()))
}

fn spawn_sim_operator(
    session: &zenoh::Session,
    keys: &Keys,
    map: &str,
    target: &str,
    stop: &CancellationToken,
) -> Task {
    let map = AnnotatedMap::load(maps().join(map)).unwrap();
    let operator = Arc::new(SimOperator::new(&map, Some(target.into())));
    tokio::spawn(socrates_search::operator::serve(session.clone(), keys.clone(), operator, stop.clone()))
}

/// Stops everything and checks every service returned cleanly.
async fn shut_down(
    stop: &CancellationToken,
    robot: tokio::task::JoinHandle<Result<(), socrates_robot::RobotError>>,
    tasks: Vec<Task>,
) {
    stop.cancel();
    within(Duration::from_secs(5), "robot shutdown", robot).await.unwrap().unwrap();
    for t in tasks {
        within(Duration::from_secs(5), "shutdown", t).await.unwrap().unwrap();
    }
}

async fn command(node: &Node, keys: &Keys, c: MissionCommand) -> MissionReply {
    within(Duration::from_secs(15), "mission reply", async {
        loop {
            match node.query::<MissionCommand, MissionReply>(keys.svc_mission(), &c, Duration::from_secs(10)).await {
                // Right after discovery a query may find no queryable yet (zenoh#2767).
                Err(QueryError::NoReply) => tokio::time::sleep(Duration::from_millis(50)).await,
                other => break other.unwrap().msg,
            }
        }
    })
    .await
}

async fn wait_event(events: &mut Subscriber<MissionEvent>, kind: EventKind, limit: Duration) -> MissionEvent {
    within(limit, kind.name(), async {
        loop {
            let e = events.recv().await.unwrap();
            if e.msg.kind == kind {
                break e.msg.clone();
            }
        }
    })
    .await
}

async fn wait_phase(
    status: &mut Subscriber<MissionStatus>,
    what: &str,
    limit: Duration,
    f: impl Fn(&MissionPhase) -> bool,
) -> MissionStatus {
    within(limit, what, async {
        loop {
            let s = status.recv().await.unwrap();
            if f(&s.msg.phase) {
                break s.msg.clone();
            }
        }
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_over_zenoh_finds_the_person_and_bad_starts_are_refused() {
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let stop = CancellationToken::new();
    let robot = spawn_robot(&a, &keys, robot_near_mom(), &stop);
    let perception = spawn_perception(&a, &keys, exact_oracle(), &stop);
    // No embedding model: the mission must still run, on a uniform prior.
    let search = spawn_search(&a, &keys, SearchServiceConfig::new(maps()), PriorEngine::default(), &stop);
    let operator = spawn_sim_operator(&b, &keys, "house", "mom", &stop);
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    within(Duration::from_secs(10), "search liveliness", node.wait_for(Service::Search, Duration::from_secs(10)))
        .await
        .unwrap();
    let mut events = node.subscriber::<MissionEvent>(keys.mission_events(), 512).await.unwrap();
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 512).await.unwrap();

    let mut unknown = mom_request("bad-1");
    unknown.map = "atlantis".into();
    match command(&node, &keys, MissionCommand::Start(unknown)).await {
        MissionReply::Rejected { reason } => assert!(reason.contains("atlantis"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let mut escape = mom_request("bad-2");
    escape.map = "../maps/house".into();
    assert!(matches!(command(&node, &keys, MissionCommand::Start(escape)).await, MissionReply::Rejected { .. }));
    // Empty text never reaches the service: the query fails to encode.
    let mut empty = mom_request("bad-3");
    empty.appearance = " ".into();
    let r = node
        .query::<MissionCommand, MissionReply>(
            keys.svc_mission(),
            &MissionCommand::Start(empty),
            Duration::from_secs(5),
        )
        .await;
    assert!(matches!(r, Err(QueryError::Encode(_))), "{r:?}");

    assert!(matches!(
        command(&node, &keys, MissionCommand::Start(mom_request("m1"))).await,
        MissionReply::Accepted { .. }
    ));
    match command(&node, &keys, MissionCommand::Start(mom_request("m2"))).await {
        MissionReply::Rejected { reason } => assert!(reason.contains("m1 is running"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let fallback = wait_event(&mut events, EventKind::PriorFallback, Duration::from_secs(10)).await;
    assert!(fallback.message.contains("uniform"), "{}", fallback.message);
    let done = wait_phase(&mut status, "mission end", Duration::from_secs(120), |p| {
        matches!(p, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled)
    })
    .await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}");
    assert!(done.path_length_m < 20.0, "{}", done.path_length_m);
    assert_eq!(done.false_detections, 0);
    // A finished mission frees the service for the next one as soon as its final status is
    // out (its task winds down a moment later): a start right away is accepted.
    match command(&node, &keys, MissionCommand::Start(mom_request("m3"))).await {
        MissionReply::Accepted { mission_id } => assert_eq!(mission_id, "m3"),
        other => panic!("a start right after the end: {other:?}"),
    }
    assert!(matches!(
        command(&node, &keys, MissionCommand::Cancel { mission_id: "m3".into() }).await,
        MissionReply::Accepted { .. }
    ));

    shut_down(&stop, robot, vec![perception, search, operator]).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_waits_for_perception_skips_a_silent_operator_and_obeys_pause_and_cancel() {
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let stop = CancellationToken::new();
    let robot = spawn_robot(&a, &keys, robot_near_mom(), &stop);
    let mut cfg = SearchServiceConfig::new(maps());
    cfg.operator_timeout = Duration::from_secs(1);
    let search = spawn_search(&a, &keys, cfg, PriorEngine::default(), &stop);
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    within(Duration::from_secs(10), "search liveliness", node.wait_for(Service::Search, Duration::from_secs(10)))
        .await
        .unwrap();
    let mut events = node.subscriber::<MissionEvent>(keys.mission_events(), 512).await.unwrap();
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 512).await.unwrap();

    assert!(matches!(
        command(&node, &keys, MissionCommand::Start(mom_request("w1"))).await,
        MissionReply::Accepted { .. }
    ));
    // No perception service yet: the mission says so and waits.
    wait_event(&mut events, EventKind::PerceptionDown, Duration::from_secs(20)).await;
    let perception_stop = CancellationToken::new();
    let perception = spawn_perception(&b, &keys, exact_oracle(), &perception_stop);
    // It resumes, finds the mom, and nobody answers the question: the candidate is skipped.
    wait_event(&mut events, EventKind::OperatorQuestion, Duration::from_secs(60)).await;
    let skipped = wait_event(&mut events, EventKind::OperatorTimeout, Duration::from_secs(10)).await;
    assert!(skipped.message.contains("skipped"), "{}", skipped.message);

    assert!(matches!(
        command(&node, &keys, MissionCommand::Pause { mission_id: "w1".into() }).await,
        MissionReply::Accepted { .. }
    ));
    wait_phase(&mut status, "paused", Duration::from_secs(30), |p| *p == MissionPhase::Paused).await;
    assert!(matches!(
        command(&node, &keys, MissionCommand::Resume { mission_id: "w1".into() }).await,
        MissionReply::Accepted { .. }
    ));
    // Resumed means searching again, not only acknowledged.
    wait_phase(&mut status, "searching after the resume", Duration::from_secs(30), |p| {
        !matches!(
            p,
            MissionPhase::Paused | MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled
        )
    })
    .await;
    assert!(matches!(
        command(&node, &keys, MissionCommand::Pause { mission_id: "nope".into() }).await,
        MissionReply::Rejected { .. }
    ));
    assert!(matches!(
        command(&node, &keys, MissionCommand::Cancel { mission_id: "w1".into() }).await,
        MissionReply::Accepted { .. }
    ));
    wait_phase(&mut status, "cancelled", Duration::from_secs(10), |p| *p == MissionPhase::Cancelled).await;

    perception_stop.cancel();
    shut_down(&stop, robot, vec![search, perception]).await;
}

/// Issue 3's end-to-end check: the real ONNX models in the loop. People are drawn as photo
/// sprites, the offline backend (YOLOX-Nano, face models, measured colours) answers, the prior
/// comes from the sentence embeddings, and the mission finds the student in the robot workspace. Needs
/// `SOCRATES_MODELS`, `SOCRATES_DATA`, `SOCRATES_EMBEDDINGS` and `ORT_DYLIB_PATH` (`.ci/run`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_with_the_real_models_in_the_loop_finds_the_student() {
    socrates_tests::init_tracing();
    let env =
        |v: &str| PathBuf::from(std::env::var_os(v).unwrap_or_else(|| panic!("{v} is not set: run through .ci/run")));
    let offline = socrates_perception::OfflineBackend::load(&env("SOCRATES_MODELS"), 2).unwrap();
    let mut cfg = SimConfig::new(maps().join("lab"));
    cfg.start = Some(Pose2D::new(16.5, 9.0, 3.1));
    cfg.sprites = Some(env("SOCRATES_DATA").join("sprites"));
    let robot_backend = SimRobot::new(&cfg).unwrap();
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let stop = CancellationToken::new();
    let robot = spawn_robot(&a, &keys, robot_backend, &stop);
    let perception = spawn_perception(&b, &keys, Arc::new(offline), &stop);
    let priors = PriorEngine::from_env();
    assert!(priors.embedder.is_some(), "SOCRATES_EMBEDDINGS must point at the sentence-embedding model");
    let search = spawn_search(&a, &keys, SearchServiceConfig::new(maps()), priors, &stop);
    let operator = spawn_sim_operator(&b, &keys, "lab", "s1", &stop);
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    for s in [Service::Search, Service::Perception, Service::Robot] {
        within(Duration::from_secs(20), "liveliness", node.wait_for(s, Duration::from_secs(20))).await.unwrap();
    }
    let mut events = node.subscriber::<MissionEvent>(keys.mission_events(), 1024).await.unwrap();
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 1024).await.unwrap();
    let request = MissionRequest {
        mission_id: "real".into(),
        appearance: "wearing a white shirt with black hair".into(),
        clue: "student that works with robots".into(),
        map: "lab".into(),
        search: SearchMethod::Socrates,
        approach: ApproachMethod::Baseline,
    };
    assert!(matches!(command(&node, &keys, MissionCommand::Start(request)).await, MissionReply::Accepted { .. }));
    let prior = wait_event(&mut events, EventKind::AreaSelected, Duration::from_secs(20)).await;
    assert!(prior.message.starts_with("workspace with robots"), "{}", prior.message);
    let done = wait_phase(&mut status, "mission end", Duration::from_secs(330), |p| {
        matches!(p, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled)
    })
    .await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}");
    shut_down(&stop, robot, vec![perception, search, operator]).await;
}

/// One trace from the operator's start command through the mission to perception: a stand-in
/// perception queryable (it sees nobody) records the traceparent of the requests it gets.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_start_command_trace_reaches_the_perception_queries() {
    use socrates_proto::{PerceptionReply, PerceptionRequest};
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let stop = CancellationToken::new();
    let robot = spawn_robot(&a, &keys, robot_near_mom(), &stop);
    let search = spawn_search(&a, &keys, SearchServiceConfig::new(maps()), PriorEngine::default(), &stop);
    let fake = Node::new(b.clone(), keys.clone(), Service::Perception);
    let _alive = fake.declare_alive().await.unwrap();
    let mut queries = fake.queryable::<PerceptionRequest, PerceptionReply>(keys.svc_perception(), 8).await.unwrap();
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    within(Duration::from_secs(10), "search liveliness", node.wait_for(Service::Search, Duration::from_secs(10)))
        .await
        .unwrap();
    let sent = {
        let span = tracing::info_span!("operator_start");
        let _g = span.enter();
        let tp = socrates_runtime::telemetry::current_traceparent().expect("a span has a traceparent");
        assert!(matches!(
            command(&node, &keys, MissionCommand::Start(mom_request("t1"))).await,
            MissionReply::Accepted { .. }
        ));
        tp
    };
    let q = within(Duration::from_secs(20), "a perception query", queries.recv()).await.unwrap();
    let got = q.meta.traceparent.clone().expect("the query carries a traceparent");
    let trace_id = |tp: &str| tp.split('-').nth(1).unwrap().to_owned();
    assert_eq!(trace_id(&got), trace_id(&sent), "one trace from the start command to perception");
    q.reply(&PerceptionReply::Detect(vec![Ok(Vec::new())])).await.unwrap();
    assert!(matches!(
        command(&node, &keys, MissionCommand::Cancel { mission_id: "t1".into() }).await,
        MissionReply::Accepted { .. }
    ));
    drop(queries);
    shut_down(&stop, robot, vec![search]).await;
}

/// The E-stop beats the mission: a latched stop ends it as failed, with the robot's reason,
/// and it never drives on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_e_stop_ends_the_mission_with_the_robots_reason() {
    use socrates_proto::RobotControl;
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let stop = CancellationToken::new();
    // Far from everyone, so the mission has driving to do.
    let mut cfg = SimConfig::new(maps().join("house"));
    cfg.start = Some(Pose2D::new(14.0, 9.0, 0.0));
    let robot = spawn_robot(&a, &keys, SimRobot::new(&cfg).unwrap(), &stop);
    let perception = spawn_perception(&a, &keys, exact_oracle(), &stop);
    let search = spawn_search(&a, &keys, SearchServiceConfig::new(maps()), PriorEngine::default(), &stop);
    let node = Node::new(b.clone(), keys.clone(), Service::Console);
    within(Duration::from_secs(10), "search liveliness", node.wait_for(Service::Search, Duration::from_secs(10)))
        .await
        .unwrap();
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 512).await.unwrap();
    let control = node.publisher::<RobotControl>(keys.cmd_control()).await.unwrap();
    assert!(matches!(
        command(&node, &keys, MissionCommand::Start(mom_request("e1"))).await,
        MissionReply::Accepted { .. }
    ));
    wait_phase(&mut status, "driving", Duration::from_secs(20), |p| {
        matches!(p, MissionPhase::GlobalSearch { .. } | MissionPhase::LocalSearch { .. })
    })
    .await;
    control.put(&RobotControl::EStop { reason: "test".into() }).await.unwrap();
    let done = wait_phase(&mut status, "mission end", Duration::from_secs(20), |p| {
        matches!(p, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled)
    })
    .await;
    match done.phase {
        MissionPhase::Failed { reason } => assert!(reason.contains("E-stopped"), "{reason}"),
        other => panic!("{other:?}"),
    }
    // It never drives on: no velocity command from the search after the end.
    let mut commands = node.subscriber::<VelocityCommand>(keys.cmd_velocity(), 512).await.unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let mut moving = 0;
    while let Some(c) = commands.try_recv() {
        moving += usize::from(c.msg.twist.vx != 0.0 || c.msg.twist.vy != 0.0 || c.msg.twist.omega != 0.0);
    }
    assert_eq!(moving, 0, "the search sent {moving} moving velocity commands after the E-stop ended the mission");
    shut_down(&stop, robot, vec![perception, search]).await;
}
