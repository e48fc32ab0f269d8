//! A whole mission in real time over Zenoh where the target walks away as the robot starts to
//! walk up to them (4 m at 0.25 m/s, set off when the mission hands off to the approach): the search keeps looking during the approach and sends where they went
//! (`UpdatePerson`), the approach re-plans, and the robot ends within reach of where they
//! stopped.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{
    EventKind, Keys, MissionCommand, MissionEvent, MissionPhase, MissionReply, MissionStatus, Service,
};
use socrates_robot::RobotConfig;
use socrates_runtime::Node;
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::{Launch, SimConfig, SimRobot};
use socrates_tests::{exact_oracle, within};

/// A 10 x 6 m hall; the target stands at (4, 3), the robot starts at (1, 1).
fn hall(maps_dir: &Path) -> std::path::PathBuf {
    let dir = maps_dir.join("hall");
    std::fs::create_dir_all(&dir).unwrap();
    socrates_map::OccupancyGrid::from_predicate(200, 120, 0.05, (0.0, 0.0), |x, y| {
        (0.2..9.8).contains(&x) && (0.2..5.8).contains(&y)
    })
    .unwrap()
    .save(&dir)
    .unwrap();
    std::fs::write(
        dir.join("areas.yaml"),
        "areas:\n  - label: hall\n    polygon: [[0.2, 0.2], [9.8, 0.2], [9.8, 5.8], [0.2, 5.8]]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("scenarios.yaml"),
        "default_start: [1.0, 1.0, 0.6]\npeople:\n  - id: walker\n    appearance: \"wearing a red shirt with black hair\"\n    clue: \"someone crossing the hall\"\n    pose: [4.0, 3.0, 0.0]\n    attributes: {upper_colour: red, upper_garment: shirt, pattern: plain, hair_colour: black, hat: null}\ndistractors: []\n",
    )
    .unwrap();
    dir
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_approach_to_a_walking_target_ends_within_reach_of_where_they_stopped() {
    let maps_dir = tempfile::tempdir().unwrap();
    let map_dir = hall(maps_dir.path());
    let map = socrates_map::AnnotatedMap::load(&map_dir).unwrap();
    let robot = SimRobot::new(&SimConfig::new(&map_dir)).unwrap();
    let world = robot.world().clone();

    let (session, _peer) = socrates_tests::session_pair().await;
    let keys = Keys::new("walking-target").unwrap();
    let learned = socrates_tests::shipped_learned_reward();
    let operator =
        socrates_search::operator::SimOperator::new(&map, Some("walker".into())).live(world.where_everyone_is());
    let approach_maps = maps_dir.path().to_path_buf();
    let mut launch = Launch::new(session.clone(), keys.clone());
    launch
        .robot(robot, RobotConfig::default())
        .perception(Arc::new(exact_oracle()))
        .search(SearchServiceConfig::new(maps_dir.path().to_path_buf()), PriorEngine::default())
        .operator(Arc::new(operator))
        .spawn(Service::Approach, move |s, k, stop| {
            socrates_approach::service::run(
                s,
                k,
                socrates_approach::service::ApproachServiceConfig::new(approach_maps),
                Arc::new(learned),
                None,
                stop,
            )
        });

    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 4096).await.unwrap();
    let mut events = node.subscriber::<MissionEvent>(keys.mission_events(), 4096).await.unwrap();
    let state = node.latest::<socrates_proto::RobotState>(keys.robot_state()).await.unwrap();
    for s in [Service::Robot, Service::Perception, Service::Search, Service::Approach] {
        node.wait_for(s, Duration::from_secs(20)).await.unwrap();
    }
    let request = socrates_proto::MissionRequest {
        mission_id: "walking-target".into(),
        appearance: "wearing a red shirt with black hair".into(),
        clue: "someone crossing the hall".into(),
        map: "hall".into(),
        search: socrates_proto::SearchMethod::Socrates,
        approach: socrates_proto::ApproachMethod::Hybrid,
    };
    let reply = node
        .query::<MissionCommand, MissionReply>(
            keys.svc_mission(),
            &MissionCommand::Start(request),
            Duration::from_secs(10),
        )
        .await
        .unwrap();
    assert!(matches!(reply.msg, MissionReply::Accepted { .. }), "{:?}", reply.msg);
    let mut log = Vec::new();
    let away = socrates_map::Route { waypoints: vec![[8.0, 3.0]], speed_mps: 0.25, pause_s: 0.0, repeat: false };
    let mut walking = false;
    let done = within(Duration::from_secs(120), "the mission to end", async {
        loop {
            tokio::select! {
                s = status.recv() => {
                    let s = s.unwrap().msg;
                    if s.phase == MissionPhase::Approaching && !walking {
                        walking = true;
                        world.send_on_route("walker", &away).unwrap();
                    }
                    if matches!(s.phase, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled) {
                        return s;
                    }
                }
                e = events.recv() => {
                    let e = e.unwrap().msg;
                    log.push((e.kind, e.message));
                }
            }
        }
    })
    .await;
    while let Ok(Some(e)) = tokio::time::timeout(Duration::from_millis(200), events.recv()).await {
        log.push((e.msg.kind, e.msg.message));
    }
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}\n{log:#?}");
    assert!(walking, "the mission never handed off to the approach");

    // The approach was told they moved and followed them.
    let followed = log.iter().filter(|(k, m)| *k == EventKind::ApproachReplan && m.contains("moved")).count();
    assert!(followed >= 1, "the approach never heard the person moved: {log:#?}");
    // They stopped at the end of their route, and the robot stands within reach of them there.
    let person = world.people().iter().find(|p| p.id == "walker").unwrap().pose;
    let robot = state.get().unwrap().msg.pose;
    let reach = (robot.x - person.x).hypot(robot.y - person.y);
    eprintln!("walker at {person:?}, robot at {robot:?}: {reach:.2} m; {followed} re-plans for moves");
    assert!((person.x - 8.0).abs() < 0.05 && (person.y - 3.0).abs() < 0.05, "still walking? {person:?}");
    assert!(reach <= 0.65, "ended {reach:.2} m from where they stopped: {log:#?}");
    within(Duration::from_secs(20), "shutdown", launch.shutdown()).await.unwrap();
}
