//! A whole mission recorded to MCAP (`socrates run --record`, with the ROS 2 bridge on), then
//! read three ways: `socrates replay`, and the `mcap` Python package with mcap-ros2-support's
//! decoder (independent of socrates: it parses the schemas in the file itself). Every channel
//! has a schema, every ROS 2 channel decodes, and the counts match what the mission printed.
//! Needs `SOCRATES_ROS_PYTHON` (see tests/ros2_bridge.rs); the mission needs the embeddings
//! `.ci/run` sets up.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// `N` from the first line that ends with `suffix` after a number.
fn number_before(stdout: &str, suffix: &str) -> Option<u64> {
    stdout.lines().find_map(|l| l.strip_suffix(suffix)?.trim().rsplit(' ').next()?.parse().ok())
}

#[test]
fn a_recorded_mission_opens_in_mcap_readers_with_every_message() {
    let Some(py) = socrates_tests::ros2::python() else { return };
    let out = tempfile::tempdir().unwrap();
    let file = out.path().join("mission.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_socrates"))
        .current_dir(repo())
        .env("RUST_LOG", "warn")
        .args(["run", "--map", "maps/house", "--sim-confusion", "0", "--approach", "none", "--ros2", "--out"])
        .arg(out.path())
        .arg("--record")
        .arg(&file)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stdout:\n{stdout}\nstderr:\n{}", String::from_utf8_lossy(&o.stderr));
    let events = number_before(&stdout, " mission events").expect("the mission's event count");
    assert!(events >= 5, "{stdout}");
    let recorded_line = stdout.lines().find(|l| l.starts_with("recorded ")).expect("the recorder's summary");
    assert!(recorded_line.contains(&format!("({events} mission events)")), "{recorded_line} vs {events} events");

    // socrates's own reader.
    let r = Command::new(env!("CARGO_BIN_EXE_socrates")).args(["replay"]).arg(&file).output().unwrap();
    let replay = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{replay}{}", String::from_utf8_lossy(&r.stderr));
    assert!(replay.contains(" found "), "the timeline has the confirmation:\n{replay}");
    let event_lines = replay
        .lines()
        .filter(|l| l.trim_start().chars().next().is_some_and(|c| c.is_ascii_digit()) && l.contains(" s  "))
        .count();
    assert_eq!(event_lines as u64, events, "replay prints every event:\n{replay}");

    // An independent reader.
    let file_arg = file.display().to_string();
    let report = socrates_tests::ros2::check(&py, &["mcap", &file_arg]);
    let channels = report["channels"].as_object().unwrap();
    for (topic, ch) in channels {
        assert!(ch["schema"].is_string(), "{topic} has no schema: {ch}");
        let encoding = ch["encoding"].as_str().unwrap();
        let schema_encoding = ch["schema_encoding"].as_str().unwrap();
        assert!(
            (encoding, schema_encoding) == ("cdr", "ros2msg") || (encoding, schema_encoding) == ("json", "jsonschema"),
            "{topic}: {encoding} / {schema_encoding}"
        );
        assert!(
            report["decoded"][topic.as_str()].is_array() || report["decoded"][topic.as_str()].is_string(),
            "{topic} did not decode"
        );
    }
    let count = |t: &str| channels.get(t).and_then(|c| c["count"].as_u64()).unwrap_or(0);
    assert_eq!(count("/socrates/mission_events"), events, "events in the file");
    assert_eq!(count("/tf"), count("/socrates/robot_state"), "a TF message per robot state");
    assert!(count("/socrates/robot_state") > 100, "a mission's states at 20 Hz");
    assert!(count("/scan") > 10 && count("/camera/image/compressed") > 10);
    assert_eq!(count("/map"), 1);
    // One prior per status, and one more each time an event tells of a person.
    assert!(count("/socrates/search_prior") > count("/socrates/mission_status"), "{report}");
    assert_eq!(report["decoded"]["/tf"], serde_json::json!(["odom", "base_link"]));
    // The last prior shows the areas, the plan's candidates and the confirmed person, who is a
    // TF frame by the end.
    let namespaces = &report["last_prior_namespaces"];
    assert!(namespaces.as_array().unwrap().iter().any(|n| n == "areas"), "{namespaces}");
    assert!(namespaces.as_array().unwrap().iter().any(|n| n == "candidates"), "{namespaces}");
    assert_eq!(report["confirmed_candidates"], 1, "{report}");
    assert_eq!(report["last_tf_children"], serde_json::json!(["odom", "base_link", "person_1"]));
    let image = &report["decoded"]["/camera/image/compressed"];
    assert_eq!(image[0], "jpeg");
    assert!(image[1][0].as_u64().unwrap() > 0);
}
