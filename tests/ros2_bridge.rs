//! The ROS 2 bridge, read by an implementation that shares no code with it: `tests/ros2/check.py`
//! (rosbags for CDR and type hashes, the eclipse-zenoh Python bindings for the wire).
//!
//! - every type hash and `.msg` definition socrates ships equals what rosbags computes;
//! - a Python client that joins after the bridge started gets the map (TRANSIENT_LOCAL, through
//!   an advanced subscriber as RViz2 has), TF, scan and camera, decodes each with rosbags and
//!   finds the same map, poses, scan and image the robot has; every sample has a valid rmw_zenoh
//!   attachment with increasing sequence numbers;
//! - the graph's liveliness tokens are exactly the node and its seven endpoints;
//! - `/cmd_vel` twists without an rmw_zenoh attachment are refused; proper ones drive the robot
//!   (as teleop, through the robot's mux and safety gate), which stops when they cease.
//!
//! Python with `rosbags`, `eclipse-zenoh` and `mcap` comes from `SOCRATES_ROS_PYTHON` (`.ci/run`
//! makes a venv). Without it the tests say so and pass, unless `SOCRATES_REQUIRE_ROS_PYTHON=1`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use socrates_map::AnnotatedMap;
use socrates_proto::{CameraFrame, Keys, LaserScan, Pose2D, RobotState, Service};
use socrates_ros2::rmw::{EndpointKind, NodeIdentity, QosProfile};
use socrates_ros2::types::{self, Distro};
use socrates_ros2_bridge::{BridgeConfig, BridgeStats};
use socrates_runtime::{CancellationToken, Node};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::{free_port, peer_args, ros2, within};

const T: Duration = Duration::from_secs(10);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn type_hashes_and_definitions_match_rosbags() {
    let Some(py) = ros2::python() else { return };
    let names: Vec<&str> = types::ALL.iter().map(|t| t.name).collect();
    let mut args = vec!["types"];
    args.extend(&names);
    let report = ros2::check(&py, &args);
    for t in types::ALL {
        let row = &report[t.name];
        for distro in ["ros2_jazzy", "ros2_kilted"] {
            assert_eq!(row[distro].as_str(), Some(t.hash), "{} in {distro}", t.name);
        }
        assert_eq!(row["definition"].as_str(), Some(t.definition), "{}'s definition", t.name);
    }
}

/// The same digest `check.py` computes: counts per value and a position-weighted checksum.
fn digest(data: &[i8]) -> (u64, u64, u64, u64) {
    let mut checksum: u64 = 0;
    for (i, &v) in data.iter().enumerate() {
        checksum = (checksum + (i as u64 + 1) * (i64::from(v) + 2) as u64) % 1_000_000_007;
    }
    let count = |x: i8| data.iter().filter(|&&v| v == x).count() as u64;
    (count(0), count(100), count(-1), checksum)
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos() as u64
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn ros2_tools_see_the_robot_and_drive_it_through_the_safety_gate() {
    let Some(py) = ros2::python() else { return };
    let port = free_port();
    let session = peer_args(Some(port), None).open_session().await.unwrap();
    let keys = Keys::new("test").unwrap();
    let mut cfg = SimConfig::new(repo().join("maps/house"));
    // In the corridor facing +x, with room ahead.
    cfg.start = Some(Pose2D::new(4.5, 6.75, 0.0));
    let map = Arc::new(AnnotatedMap::load(&cfg.map_dir).unwrap());
    let backend = SimRobot::new(&cfg).unwrap();
    let shutdown = CancellationToken::new();
    let robot = tokio::spawn(socrates_robot::run(
        session.clone(),
        keys.clone(),
        backend,
        socrates_robot::RobotConfig::default(),
        shutdown.clone(),
    ));
    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    within(T, "robot liveliness", node.wait_for(Service::Robot, T)).await.unwrap();

    let mut bridge_cfg = BridgeConfig::new(0);
    bridge_cfg.map = Some(map.clone());
    let stats = Arc::new(BridgeStats::default());
    let bridge = tokio::spawn(socrates_ros2_bridge::run(
        session.clone(),
        keys.clone(),
        bridge_cfg,
        stats.clone(),
        shutdown.clone(),
    ));

    // What the robot publishes, with the wall time it arrived, to compare with what Python saw.
    let states: Arc<Mutex<Vec<(u64, RobotState)>>> = Arc::default();
    let mut state_sub = node.subscriber::<RobotState>(keys.robot_state(), 4096).await.unwrap();
    let recorder = {
        let states = states.clone();
        tokio::spawn(async move {
            while let Some(s) = state_sub.recv().await {
                states.lock().unwrap().push((now_ns(), s.msg));
            }
        })
    };
    let mut scan = node.latest::<LaserScan>(keys.scan()).await.unwrap();
    let mut frame = node.latest::<CameraFrame>(keys.camera()).await.unwrap();
    let scan = within(T, "a scan", scan.next()).await.unwrap().msg.clone();
    let frame = within(T, "a camera frame", frame.next()).await.unwrap().msg.clone();
    // The map was published before the reader starts: it must come from the publisher's cache.
    tokio::time::sleep(Duration::from_millis(500)).await;

    let endpoint = format!("tcp/127.0.0.1:{port}");
    let py_task = tokio::task::spawn_blocking(move || ros2::check(&py, &["listen", &endpoint, "0", "6"]));
    let report = within(Duration::from_secs(60), "the Python reader", py_task).await.unwrap();
    shutdown.cancel();
    within(T, "bridge stop", bridge).await.unwrap().unwrap();
    within(T, "robot stop", robot).await.unwrap().unwrap();
    recorder.abort();

    // The map, decoded by rosbags, is the map.
    let expected = socrates_ros2_bridge::map_message(&map);
    let m = &report["map"];
    assert!(m.is_object(), "no /map from the bridge's cache: {report}");
    assert_eq!(m["frame_id"], "map");
    assert_eq!(m["width"].as_u64(), Some(u64::from(expected.info.width)));
    assert_eq!(m["height"].as_u64(), Some(u64::from(expected.info.height)));
    assert!((m["resolution"].as_f64().unwrap() - f64::from(expected.info.resolution)).abs() < 1e-6);
    let (ox, oy) = map.grid.origin();
    assert!(
        (m["origin"][0].as_f64().unwrap() - ox).abs() < 1e-9 && (m["origin"][1].as_f64().unwrap() - oy).abs() < 1e-9
    );
    let (free, occupied, unknown, checksum) = digest(&expected.data);
    assert_eq!(
        (m["free"].as_u64(), m["occupied"].as_u64(), m["unknown"].as_u64(), m["checksum"].as_u64()),
        (Some(free), Some(occupied), Some(unknown), Some(checksum)),
        "the map's cells"
    );
    assert!(free > 0 && occupied > 0, "a real map has both");

    // TF: the robot's pose at the stamp Python last saw is one the robot published.
    let base = &report["tf"]["odom->base_link"];
    assert!(report["tf"]["map->odom"].is_object() && base.is_object(), "{}", report["tf"]);
    let stamp = base["stamp_ns"].as_u64().unwrap();
    let states = states.lock().unwrap().clone();
    let published = states.iter().find(|(_, s)| s.stamp_ns == stamp).expect("a TF stamp the robot published");
    assert!((base["x"].as_f64().unwrap() - published.1.pose.x).abs() < 1e-9);
    assert!((base["y"].as_f64().unwrap() - published.1.pose.y).abs() < 1e-9);
    assert!((base["yaw"].as_f64().unwrap() - published.1.pose.theta).abs() < 1e-9);

    // Scan and image.
    let s = &report["scan"];
    assert_eq!(s["frame_id"], "laser");
    assert_eq!(s["ranges"].as_u64(), Some(scan.ranges.len() as u64));
    assert!((s["angle_min"].as_f64().unwrap() - scan.angle_min).abs() < 1e-6);
    assert!((s["range_max"].as_f64().unwrap() - scan.range_max).abs() < 1e-6);
    let img = &report["image"];
    assert_eq!(img["format"], "jpeg");
    assert_eq!(img["size"], serde_json::json!([frame.image.width, frame.image.height]));

    // Every sample had an rmw_zenoh attachment, sequence numbers rising per publisher.
    assert_eq!(report["bad_attachments"].as_u64(), Some(0));
    assert_eq!(report["sequences_increase"], true);
    for topic in ["map", "tf", "scan", "camera"] {
        assert!(report["counts"][topic].as_u64().unwrap_or(0) >= 1, "no {topic} samples: {}", report["counts"]);
    }
    assert_eq!(
        report["keys"]["tf"],
        "0/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    );

    // The graph: the node and its endpoints, exactly.
    let me = NodeIdentity::new(0, session.zid().to_string(), 0, "/", "socrates").unwrap();
    let pubs = [
        ("/map", types::OCCUPANCY_GRID, QosProfile::LATCHED),
        ("/tf_static", types::TF_MESSAGE, QosProfile::LATCHED),
        ("/tf", types::TF_MESSAGE, QosProfile { depth: 100, ..QosProfile::DEFAULT }),
        ("/scan", types::LASER_SCAN, QosProfile::SENSOR_DATA),
        ("/camera/image/compressed", types::COMPRESSED_IMAGE, QosProfile::SENSOR_DATA),
        ("/socrates/search_prior", types::MARKER_ARRAY, QosProfile::DEFAULT),
    ];
    let mut expected_tokens: Vec<String> = vec![me.node_token()];
    for (i, (topic, ty, qos)) in pubs.iter().enumerate() {
        expected_tokens
            .push(me.endpoint_token(i as u32 + 1, EndpointKind::Publisher, topic, ty, Distro::Jazzy, *qos).unwrap());
    }
    expected_tokens.push(
        me.endpoint_token(7, EndpointKind::Subscription, "/cmd_vel", &types::TWIST, Distro::Jazzy, QosProfile::DEFAULT)
            .unwrap(),
    );
    expected_tokens.sort();
    let seen: Vec<String> =
        report["liveliness"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_owned()).collect();
    // The advanced publishers add their own tokens under other prefixes; the ROS graph is @ros2_lv.
    assert_eq!(seen, expected_tokens, "the ROS 2 graph");

    // /cmd_vel: bare twists are refused and do not move the robot; rmw_zenoh twists drive it as
    // teleop, and it stops once they cease.
    let marks = &report["marks"];
    let at = |k: &str| marks[k].as_u64().unwrap();
    assert!(stats.teleop_refused.load(Ordering::Relaxed) >= 10, "bare twists refused");
    assert!(stats.teleop_accepted.load(Ordering::Relaxed) >= 10, "rmw_zenoh twists accepted");
    let pose_at = |t: u64| states.iter().rev().find(|(when, _)| *when <= t).map(|(_, s)| s.clone()).unwrap();
    let moved = |a: u64, b: u64| pose_at(a).pose.distance(&pose_at(b).pose);
    assert!(moved(at("bare_start"), at("bare_end") + 300_000_000) < 0.01, "a bare twist moved the robot");
    let driven = pose_at(at("drive_end"));
    assert!(moved(at("drive_start"), at("drive_end")) > 0.2, "twists did not drive the robot");
    assert!(driven.driver.is_some_and(|d| d == socrates_proto::CommandSource::Teleop), "{:?}", driven.driver);
    let after = pose_at(at("drive_end") + 1_000_000_000);
    assert_eq!(after.velocity.vx, 0.0, "the robot stops when twists cease");
    assert!(!after.command_fresh);
}
