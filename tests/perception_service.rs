//! The perception service over real Zenoh: a sim frame (people drawn as photo sprites) and a
//! real photo go through the offline models and come back answered; the simulator oracle
//! answers a sim frame; a malformed request gets an error reply and the service keeps serving.
//! Needs `SOCRATES_MODELS`, `SOCRATES_DATA` and `ORT_DYLIB_PATH` (set by `.ci/run`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use socrates_perception::{OfflineBackend, PerceptionBackend};
use socrates_proto::{
    Image, ImageEncoding, Keys, PerceptionInput, PerceptionReply, PerceptionRequest, Pose2D, Service,
};
use socrates_robot::RobotBackend;
use socrates_runtime::{CancellationToken, Node, QueryError};
use socrates_sim::{OracleNoise, SimOracle};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::{session_pair, within};

const T: Duration = Duration::from_secs(10);

fn env_dir(var: &str) -> PathBuf {
    PathBuf::from(std::env::var_os(var).unwrap_or_else(|| panic!("{var} is not set: run the tests through .ci/run")))
}

async fn ask(node: &Node, keys: &Keys, req: &PerceptionRequest) -> PerceptionReply {
    within(T, "perception reply", async {
        loop {
            match node.query::<PerceptionRequest, PerceptionReply>(keys.svc_perception(), req, T).await {
                // Right after discovery a query may find no queryable yet (zenoh#2767).
                Err(QueryError::NoReply) => tokio::time::sleep(Duration::from_millis(50)).await,
                other => break other.unwrap().msg,
            }
        }
    })
    .await
}

fn sim_frame() -> PerceptionInput {
    let mut cfg = SimConfig::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps/house"));
    cfg.sprites = Some(env_dir("SOCRATES_DATA").join("sprites"));
    let cam = Pose2D::new(4.5, 2.5, -2.8); // in the kitchen, facing the dad
    cfg.start = Some(cam);
    let robot = SimRobot::new(&cfg).unwrap();
    let frame = robot.sensors().camera(cam, 1).unwrap();
    PerceptionInput { image: frame.image, sim_truth: frame.sim_truth }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sim_frames_and_real_photos_are_answered_through_zenoh() {
    env_dir("ORT_DYLIB_PATH");
    let offline: Arc<dyn PerceptionBackend> = Arc::new(OfflineBackend::load(&env_dir("SOCRATES_MODELS"), 2).unwrap());
    let (a, b) = session_pair().await;
    let keys = Keys::new("test").unwrap();
    let shutdown = CancellationToken::new();
    let service = tokio::spawn(socrates_perception::service::run(a.clone(), keys.clone(), offline, shutdown.clone()));
    let node = Node::new(b.clone(), keys.clone(), Service::Search);
    within(T, "perception liveliness", node.wait_for(Service::Perception, T)).await.unwrap();

    // A simulated frame with photo sprites: the real detector finds the dad.
    let frame = sim_frame();
    let PerceptionReply::Detect(found) =
        ask(&node, &keys, &PerceptionRequest::Detect { inputs: vec![frame.clone()] }).await
    else {
        panic!("wrong reply kind")
    };
    let people = found[0].as_ref().unwrap();
    assert!(!people.is_empty(), "no person found in the sim frame");
    let dad = frame.sim_truth.as_ref().unwrap().iter().find(|p| p.person_id == "dad").unwrap();
    assert!(
        people.iter().any(|p| socrates_perception::models::iou(&p.bbox, &dad.bbox) > 0.5),
        "{people:?} vs {:?}",
        dad.bbox
    );

    // A real photo, as JPEG/PNG bytes: the astronaut is in an orange suit.
    let photo = std::fs::read(env_dir("SOCRATES_DATA").join("people/skimage_astronaut.png")).unwrap();
    let input = PerceptionInput {
        image: Image { encoding: ImageEncoding::Png, width: 512, height: 512, data: photo },
        sim_truth: None,
    };
    let req = |text: &str| PerceptionRequest::Appearance {
        inputs: vec![input.clone()],
        person: None,
        appearance: text.into(),
    };
    let PerceptionReply::Appearance(yes) = ask(&node, &keys, &req("wearing an orange suit")).await else { panic!() };
    let yes = yes[0].as_ref().unwrap();
    assert!(yes.matches, "{yes:?}");
    assert!(yes.evidence.iter().any(|e| e.attribute == "upper_colour" && e.verifiable));
    let PerceptionReply::Appearance(no) = ask(&node, &keys, &req("wearing a green suit")).await else { panic!() };
    assert!(!no[0].as_ref().unwrap().matches);
    let PerceptionReply::Gaze(g) =
        ask(&node, &keys, &PerceptionRequest::Gaze { inputs: vec![input.clone()], person: None }).await
    else {
        panic!()
    };
    assert!(g[0].as_ref().unwrap().as_ref().unwrap().looking_at_robot, "the astronaut faces the camera");

    // Garbage: an error reply, and the service still answers afterwards.
    let replies = b.get(keys.svc_perception().key()).payload(vec![9u8; 30]).timeout(T).await.unwrap();
    let r = within(T, "error reply", replies.recv_async()).await.unwrap();
    assert!(r.result().is_err());
    let PerceptionReply::Caption(c) =
        ask(&node, &keys, &PerceptionRequest::Caption { inputs: vec![input], person: None, area: Some("lab".into()) })
            .await
    else {
        panic!()
    };
    let caption = c[0].as_ref().unwrap();
    assert!(caption.starts_with("a person") && caption.contains("in the lab"), "{caption}");
    shutdown.cancel();
    within(T, "service stop", service).await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_sim_oracle_answers_a_sim_frame_through_zenoh() {
    let (a, b) = session_pair().await;
    let keys = Keys::new("oracle").unwrap();
    let shutdown = CancellationToken::new();
    let service = tokio::spawn(socrates_perception::service::run(
        a.clone(),
        keys.clone(),
        // The service's plumbing is under test, not the noise model: no misreads.
        Arc::new(SimOracle { noise: OracleNoise { confusion: 0.0, ..Default::default() } }),
        shutdown.clone(),
    ));
    let node = Node::new(b, keys.clone(), Service::Search);
    within(T, "perception liveliness", node.wait_for(Service::Perception, T)).await.unwrap();
    let frame = sim_frame();
    let dad = frame.sim_truth.as_ref().unwrap().iter().find(|p| p.person_id == "dad").unwrap().bbox;
    let req = PerceptionRequest::Appearance {
        inputs: vec![frame],
        person: Some(dad),
        appearance: "wearing a white shirt with black hair".into(),
    };
    let PerceptionReply::Appearance(v) = ask(&node, &keys, &req).await else { panic!() };
    let a = v[0].as_ref().unwrap();
    assert!(a.matches, "{a:?}");
    shutdown.cancel();
    within(T, "service stop", service).await.unwrap().unwrap();
}
