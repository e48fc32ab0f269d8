//! The approach service over real Zenoh, in real time, against the simulated robot: it walks
//! up to a person and stops within reach facing them; bad requests are refused with reasons;
//! a second start while busy is refused; a running approach can be cancelled. With an LLM
//! stand-in, its advice shapes the hybrid reward; a failing LLM is named in the result.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use socrates_approach::kdmrl;
use socrates_approach::service::ApproachServiceConfig;
use socrates_map::AnnotatedMap;
use socrates_proto::{
    ApproachCommand, ApproachMethod, ApproachReply, ApproachRequest, Keys, Pose2D, RobotState, Service,
};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, Node, QueryError};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::{session_pair, within};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn learned() -> Arc<kdmrl::LearnedReward> {
    Arc::new(socrates_tests::shipped_learned_reward())
}

fn mom() -> Pose2D {
    let map = AnnotatedMap::load(root().join("maps/house")).unwrap();
    map.scenario.person("mom").unwrap().pose()
}

fn request(id: &str, method: ApproachMethod) -> ApproachRequest {
    ApproachRequest {
        mission_id: id.into(),
        map: "house".into(),
        person: mom(),
        gaze: true,
        captions: vec!["a person with white hair in a blue shirt, standing in the kitchen".into()],
        method,
    }
}

struct Rig {
    node: Node,
    keys: Keys,
    stop: CancellationToken,
    robot: tokio::task::JoinHandle<Result<(), socrates_robot::RobotError>>,
    approach: tokio::task::JoinHandle<Result<(), socrates_runtime::RuntimeError>>,
}

/// Robot (3 m from the mom, who faces it) and approach service (no LLM) on one session, the
/// asker on the other.
async fn rig() -> Rig {
    rig_with(None).await
}

async fn rig_with(llm: Option<socrates_llm::ChatClient>) -> Rig {
    let (a, b) = session_pair().await;
    let keys = Keys::new("spot1").unwrap();
    let stop = CancellationToken::new();
    let mut cfg = SimConfig::new(root().join("maps/house"));
    cfg.start = Some(Pose2D::new(3.5, 2.5, 1.0));
    let backend = SimRobot::new(&cfg).unwrap();
    let robot =
        tokio::spawn(socrates_robot::run(a.clone(), keys.clone(), backend, RobotConfig::default(), stop.clone()));
    let approach = tokio::spawn(socrates_approach::service::run(
        a.clone(),
        keys.clone(),
        ApproachServiceConfig::new(root().join("maps")),
        learned(),
        llm,
        stop.clone(),
    ));
    let node = Node::new(b, keys.clone(), Service::Cli);
    within(Duration::from_secs(10), "services", async {
        node.wait_for(Service::Robot, Duration::from_secs(10)).await.unwrap();
        node.wait_for(Service::Approach, Duration::from_secs(10)).await.unwrap();
    })
    .await;
    Rig { node, keys, stop, robot, approach }
}

async fn ask(node: &Node, keys: &Keys, c: &ApproachCommand, timeout: Duration) -> Result<ApproachReply, QueryError> {
    // Right after discovery a query may find no queryable yet (zenoh#2767): retry that, for a
    // bounded time only.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        match node.query::<ApproachCommand, ApproachReply>(keys.svc_approach(), c, timeout).await {
            Err(QueryError::NoReply) if std::time::Instant::now() < deadline => {
                tokio::time::sleep(Duration::from_millis(50)).await
            }
            other => return other.map(|r| r.msg),
        }
    }
}

/// Waits until mission `id`'s approach is running (it accepts an update of the person).
async fn running(rig: &Rig, id: &str, person: Pose2D) {
    let update = ApproachCommand::UpdatePerson { mission_id: id.into(), person };
    within(Duration::from_secs(10), "the approach running", async {
        while ask(&rig.node, &rig.keys, &update, Duration::from_secs(5)).await.unwrap() != ApproachReply::Ok {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
}

async fn shut_down(rig: Rig) {
    rig.stop.cancel();
    within(Duration::from_secs(5), "robot shutdown", rig.robot).await.unwrap().unwrap();
    within(Duration::from_secs(5), "approach shutdown", rig.approach).await.unwrap().unwrap();
}

/// Runs mission `id`'s approach with `method` to its end and checks the robot ended within
/// reach, facing the mom, and stopped.
async fn approach_the_mom(rig: &Rig, id: &str, method: ApproachMethod) -> socrates_proto::ApproachResult {
    let state = rig.node.latest::<RobotState>(rig.keys.robot_state()).await.unwrap();
    let reply = within(Duration::from_secs(90), "approach", async {
        ask(&rig.node, &rig.keys, &ApproachCommand::Start(request(id, method)), Duration::from_secs(80)).await.unwrap()
    })
    .await;
    let ApproachReply::Arrived(r) = reply else { panic!("{reply:?}") };
    assert!(r.path_length_m > 1.5, "{r:?}");
    let end = state.get().unwrap().msg.pose;
    let mom = mom();
    let d = end.distance(&mom);
    assert!((0.54..=0.65).contains(&d), "ended {d:.2} m from her");
    let to_her = (mom.y - end.y).atan2(mom.x - end.x);
    let facing = (to_her - end.theta + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    assert!(facing.abs() < 0.5, "facing error {facing}");
    // Stopped, and it stays stopped (no late command after the reply).
    tokio::time::sleep(Duration::from_millis(600)).await;
    let s = state.get().unwrap().msg.clone();
    assert!(s.velocity.vx.abs() < 1e-6 && s.velocity.vy.abs() < 1e-6, "the robot stopped: {:?}", s.velocity);
    // It arrived by distance: the collision monitor never had to cut a command.
    assert!(!s.bumped, "{s:?}");
    r
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_robot_walks_up_to_the_person_and_stops_within_reach_facing_them() {
    let rig = rig().await;
    let r = approach_the_mom(&rig, "a1", ApproachMethod::Hybrid).await;
    assert!(r.reward.contains("no LLM configured"), "{}", r.reward);
    assert_eq!(r.side, socrates_proto::ApproachSide::Front, "she looks at the robot: {r:?}");
    shut_down(rig).await;
}

/// With an LLM (a stand-in speaking the chat-completions protocol) the hybrid approach asks it
/// about the image caption and the gaze, and plans on the learned reward combined with the
/// advice distilled from its answers; a failing LLM leaves the learned reward alone, and says why.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn llm_advice_is_distilled_into_the_hybrid_reward_and_a_failing_llm_is_named() {
    let advice = "Approach her from the front on a curved path, slowly, and do not come from behind.";
    let llm = socrates_tests::llm::start(200, advice).await;
    let rig = rig_with(Some(llm.client(5))).await;
    let r = approach_the_mom(&rig, "k1", ApproachMethod::Hybrid).await;
    assert!(r.reward.starts_with("hybrid: learned + distilled from"), "{}", r.reward);
    assert_eq!(r.side, socrates_proto::ApproachSide::Front, "{r:?}");
    let asked = llm.requests();
    assert!(!asked.is_empty());
    let prompt = asked[0]["messages"].to_string();
    assert!(prompt.contains("white hair in a blue shirt") && prompt.contains("is looking at a person"), "{prompt}");
    shut_down(rig).await;

    let down = socrates_tests::llm::start(503, "overloaded").await;
    let rig = rig_with(Some(down.client(5))).await;
    let r = approach_the_mom(&rig, "k2", ApproachMethod::Kd).await;
    assert!(r.reward.starts_with("learned reward alone: the LLM failed"), "{}", r.reward);
    assert!(!down.requests().is_empty());
    shut_down(rig).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn bad_requests_are_refused_and_a_busy_service_refuses_a_second_start_and_cancels() {
    let rig = rig().await;
    let t = Duration::from_secs(5);
    let mut unknown = request("b1", ApproachMethod::Lfd);
    unknown.map = "atlantis".into();
    let r = ask(&rig.node, &rig.keys, &ApproachCommand::Start(unknown), t).await.unwrap();
    assert!(matches!(&r, ApproachReply::Rejected { reason } if reason.contains("atlantis")), "{r:?}");
    let mut sneaky = request("b2", ApproachMethod::Lfd);
    sneaky.map = "../etc".into();
    let r = ask(&rig.node, &rig.keys, &ApproachCommand::Start(sneaky), t).await.unwrap();
    assert!(matches!(&r, ApproachReply::Rejected { reason } if reason.contains("bad map name")), "{r:?}");
    let mut nan = request("b3", ApproachMethod::Lfd);
    nan.person.x = f64::NAN;
    assert!(
        rig.node
            .query::<ApproachCommand, ApproachReply>(rig.keys.svc_approach(), &ApproachCommand::Start(nan), t)
            .await
            .is_err(),
        "a NaN pose never leaves the asker"
    );
    let r = ask(&rig.node, &rig.keys, &ApproachCommand::Cancel { mission_id: "nobody".into() }, t).await.unwrap();
    assert!(matches!(r, ApproachReply::Rejected { .. }), "{r:?}");

    // A running approach: a second start is refused, cancel ends the first as failed.
    let (node, keys) = (rig.node.clone(), rig.keys.clone());
    let first = tokio::spawn(async move {
        ask(&node, &keys, &ApproachCommand::Start(request("c1", ApproachMethod::Lfd)), Duration::from_secs(60)).await
    });
    running(&rig, "c1", mom()).await;
    let r = ask(&rig.node, &rig.keys, &ApproachCommand::Start(request("c2", ApproachMethod::Lfd)), t).await.unwrap();
    assert!(matches!(&r, ApproachReply::Rejected { reason } if reason.contains("busy with mission c1")), "{r:?}");
    let r = ask(&rig.node, &rig.keys, &ApproachCommand::Cancel { mission_id: "c1".into() }, t).await.unwrap();
    assert_eq!(r, ApproachReply::Ok);
    let ended = within(Duration::from_secs(5), "cancelled approach", first).await.unwrap().unwrap();
    assert!(matches!(&ended, ApproachReply::Failed { reason } if reason.contains("cancelled")), "{ended:?}");

    // The baseline: the straight line from here to her is blocked by the kitchen furniture, so
    // it takes the shortest collision-free path to the same pose in front of her.
    let r = ask(
        &rig.node,
        &rig.keys,
        &ApproachCommand::Start(request("b4", ApproachMethod::Baseline)),
        Duration::from_secs(60),
    )
    .await
    .unwrap();
    let ApproachReply::Arrived(r) = r else { panic!("{r:?}") };
    assert!(r.final_distance_m <= 0.65 && r.reward.contains("straight position control"), "{r:?}");

    // UpdatePerson steers a running approach: it starts toward a person reported 1.2 m in front
    // of where the mom stands, is told where she really is, and ends within reach of her, not
    // of the first report (whose ring is 1.8 m from her).
    let real = mom();
    let first_report = Pose2D::new(real.x + 1.2 * real.theta.cos(), real.y + 1.2 * real.theta.sin(), real.theta);
    let mut misreported = request("u1", ApproachMethod::Baseline);
    misreported.person = first_report;
    let (node, keys) = (rig.node.clone(), rig.keys.clone());
    let steered =
        tokio::spawn(
            async move { ask(&node, &keys, &ApproachCommand::Start(misreported), Duration::from_secs(60)).await },
        );
    // Until the start has landed there is no approach u1 to update; the first accepted update
    // is the one that steers it.
    running(&rig, "u1", real).await;
    let ended = within(Duration::from_secs(60), "the steered approach", steered).await.unwrap().unwrap();
    let ApproachReply::Arrived(r) = ended else { panic!("{ended:?}") };
    let state = rig.node.latest::<RobotState>(rig.keys.robot_state()).await.unwrap();
    let at = within(Duration::from_secs(5), "a robot state", async {
        loop {
            if let Some(s) = state.get() {
                return s.msg.pose;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    let from_her = (at.x - real.x).hypot(at.y - real.y);
    assert!(from_her <= 0.7, "ended {from_her:.2} m from the mom after the update ({r:?})");
    shut_down(rig).await;
}
