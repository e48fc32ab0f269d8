//! The `socrates` binary as a user runs it: the README's main job (a full mission), the
//! benchmark, tours, map rendering, and clear errors for bad input. The main job needs
//! `SOCRATES_EMBEDDINGS` and `ORT_DYLIB_PATH` (set by `.ci/run`) for its prior.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn socrates() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_socrates"));
    c.current_dir(repo()).env("RUST_LOG", "warn");
    c
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// The README's main job: a full search for the house's first scenario person, with the
/// simulated perception's colour misreads off (`--sim-confusion 0`) so the run cannot fail by
/// the luck of which real-time frame a misread lands on. What those misreads cost is the
/// benchmark's business (`socrates eval` runs with the noise on, and its SR counts them), not
/// this test's. No retry.
#[test]
fn run_finds_the_person_and_writes_a_trajectory_plot() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["run", "--map", "maps/house", "--sim-confusion", "0", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stdout:\n{stdout}\nstderr:\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("looking for \"wearing a white shirt with black hair\""), "{stdout}");
    // The embedding prior (the set-up's sentence model) puts the kitchen first, well ahead.
    let prior = stdout.lines().find_map(|l| l.split_once("Embedding prior: ")).map(|(_, p)| p).expect("no prior line");
    let areas: Vec<(&str, f64)> =
        prior.split(", ").filter_map(|a| a.rsplit_once(' ')).map(|(l, p)| (l, p.trim().parse().unwrap())).collect();
    let (first, p) = areas.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert!(first == "kitchen" && p > 0.5, "{prior}");
    assert!(stdout.contains("area_selected      kitchen"), "{stdout}");
    assert!(stdout.contains("operator_answer    sim: yes"), "{stdout}");
    assert!(stdout.contains("found the person:"), "{stdout}");
    // Then the approach: no LLM here, so the learned reward alone, and it says so.
    assert!(stdout.contains("approach_reward    learned reward alone: no LLM configured"), "{stdout}");
    assert!(stdout.contains("approach_done      within reach"), "{stdout}");
    let plot = image::open(out.path().join("trajectory.png")).unwrap();
    assert!(plot.width() > 600);
}

#[test]
fn run_refuses_unknown_people_methods_and_empty_descriptions() {
    let o = socrates().args(["run", "--map", "maps/house", "--person", "santa"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("no person \"santa\"") && err.contains("dad, mom"), "{err}");
    // Methods have one parser each (clap value enums): an unknown one lists the known ones.
    let o = socrates().args(["run", "--map", "maps/house", "--method", "psychic"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("invalid value 'psychic'"), "{err}");
    assert!(err.contains("cow, cow-indirect, knowledge-prior, socrates"), "{err}");
    let o = socrates().args(["run", "--map", "maps/house", "--approach", "teleport"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("baseline, lfd, kd, hybrid, none"), "{err}");
    let o = socrates().args(["eval", "--methods", "socrates,psychic"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("invalid value 'psychic'"));
    let o = socrates().args(["approach", "eval", "--methods", "none"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("needs a method other than none"), "{err}");
    let o = socrates().args(["run", "--map", "maps/house", "--appearance", " ", "--clue", "dad"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("give both --appearance and --clue"));
}

#[test]
fn approach_eval_writes_the_table_and_the_figures_and_refuses_bad_demonstrations() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates().args(["approach", "eval", "--advice", "synthetic", "--out"]).arg(out.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("| hybrid | 12/12 |") && stdout.contains("SYNTHETIC advisor"), "{stdout}");
    for f in [
        "results.md",
        "results.json",
        "runs.csv",
        "trajectories-gaze.svg",
        "reward-lfd-nogaze.svg",
        "reward-hybrid-gaze.svg",
    ] {
        assert!(out.path().join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(out.path().join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 12 * 4);
    let bad = out.path().join("bad.json");
    std::fs::write(&bad, r#"{"format": 1, "synthetic": false, "source": "x", "demonstrations": [{"id": "d", "demonstrator": "me", "gaze": 3, "dt_s": 0.2, "states": [{"x": 1, "y": 0, "theta": 0, "v": 0.2}]}]}"#).unwrap();
    let o = socrates().args(["approach", "learn", "--out", "/dev/null", "--demos"]).arg(&bad).output().unwrap();
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("gaze 3"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = socrates().args(["approach", "eval", "--methods", "lfd,teleport"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("invalid value 'teleport'") && err.contains("hybrid, none"), "{err}");
}

#[test]
fn eval_writes_the_table_the_json_the_episodes_and_the_logs() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["eval", "--maps", "maps/house", "--methods", "cow,socrates", "--no-plots", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stdout:\n{stdout}\nstderr:\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("| socrates |") && stdout.contains("16 episodes"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("results.json")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(out.path().join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 17);
    // The aggregates are the episodes' (SR the share of successes, SPL their mean), and the
    // seeded run is deterministic: a second run writes the same numbers.
    for m in ["cow", "socrates"] {
        let rows = episode_rows(&csv, m);
        assert_eq!(json["overall"][m]["episodes"], 8);
        let sr = rows.iter().filter(|r| r.success).count() as f64 / 8.0;
        let spl = rows.iter().map(|r| r.spl).sum::<f64>() / 8.0;
        assert_eq!(json["overall"][m]["sr"].as_f64().unwrap(), sr, "{m}: {json}");
        assert!((json["overall"][m]["spl"].as_f64().unwrap() - spl).abs() < 1e-3, "{m}: {json}");
        assert!(rows.iter().all(|r| r.spl >= 0.0 && r.spl <= 1.0 && (r.spl > 0.0) == r.success), "{m}: {csv}");
    }
    // On the house with seed 0 the prior-led search finds everyone, more efficiently than CoW.
    assert_eq!(json["overall"]["socrates"]["sr"], 1.0, "{json}");
    assert!(json["overall"]["socrates"]["spl"].as_f64() > json["overall"]["cow"]["spl"].as_f64(), "{json}");
    let again = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["eval", "--maps", "maps/house", "--methods", "cow,socrates", "--no-plots", "--out"])
        .arg(again.path())
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(std::fs::read_to_string(again.path().join("episodes.csv")).unwrap(), csv, "not deterministic");
    assert_eq!(std::fs::read_dir(out.path().join("logs")).unwrap().count(), 16);
    let o = socrates().args(["eval", "--maps", "maps/house", "--methods", "magic"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("invalid value 'magic'"));
}

/// One row of `episodes.csv`.
#[derive(Debug)]
struct EpisodeRow {
    person: String,
    start: usize,
    seed: u64,
    success: bool,
    spl: f64,
}

/// The rows of `method` in an `episodes.csv`.
fn episode_rows(csv: &str, method: &str) -> Vec<EpisodeRow> {
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[4] == method)
        .map(|f| EpisodeRow {
            person: f[1].to_owned(),
            start: f[2].parse().unwrap(),
            seed: f[3].parse().unwrap(),
            success: f[5] == "true",
            spl: f[9].parse().unwrap(),
        })
        .collect()
}

#[test]
fn eval_over_several_seeds_reports_the_spread_and_the_ordering_and_refuses_zero_seeds() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["eval", "--maps", "maps/house", "--methods", "cow,socrates", "--seed", "7", "--seeds", "2", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stdout:\n{stdout}\nstderr:\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("32 episodes") && stdout.contains("Noise seeds 7, 8"), "{stdout}");
    assert!(stdout.contains("| socrates > cow |"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("results.json")).unwrap()).unwrap();
    assert_eq!(json["seeds"], serde_json::json!([7, 8]));
    assert_eq!(json["overall"]["socrates"]["episodes"], 16);
    assert_eq!(json["spread"]["socrates"]["spl"].as_array().unwrap().len(), 2);
    assert!(json["spread"]["socrates"]["spl_se"].is_number(), "{json}");
    assert_eq!(json["ordering"][0]["pairs"], 16);
    let csv = std::fs::read_to_string(out.path().join("episodes.csv")).unwrap();
    // The ordering step is recomputed from the paired episodes: the mean SPL difference, its
    // standard error, and the verdict at 1.96 standard errors.
    let (better, worse) = (episode_rows(&csv, "socrates"), episode_rows(&csv, "cow"));
    let diffs: Vec<f64> = better
        .iter()
        .map(|b| {
            b.spl - worse.iter().find(|w| (&w.person, w.start, w.seed) == (&b.person, b.start, b.seed)).unwrap().spl
        })
        .collect();
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let se = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    let step = &json["ordering"][0];
    assert!((step["spl_difference"].as_f64().unwrap() - mean).abs() < 2e-3, "{step} vs {mean}");
    assert!((step["se"].as_f64().unwrap() - se).abs() < 2e-3, "{step} vs {se}");
    let verdict = if mean - 1.96 * se > 0.0 {
        "holds"
    } else if mean + 1.96 * se < 0.0 {
        "reversed"
    } else {
        "within_noise"
    };
    assert_eq!(step["verdict"], verdict, "{step}");
    assert!(csv.starts_with("map,person,start,seed,method,"), "{csv}");
    assert_eq!(csv.lines().filter(|l| l.contains(",8,socrates,")).count(), 8, "{csv}");
    assert!(out.path().join("logs/house_dad_0_socrates_s8.log").exists());
    // One trajectory figure per person and start (the first seed's paths), and the seed plot.
    assert_eq!(std::fs::read_dir(out.path().join("trajectories")).unwrap().count(), 8);
    let svg = std::fs::read_to_string(out.path().join("spl_by_seed.svg")).unwrap();
    assert!(svg.contains("2 seeds") && svg.matches("<circle").count() == 4, "{svg}");
    let o = socrates().args(["eval", "--maps", "maps/house", "--seeds", "0"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--seeds"));
}

#[test]
fn tour_visits_every_area_and_writes_a_trajectory_plot() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates().args(["tour", "--map", "maps/house", "--out"]).arg(out.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "stdout:\n{stdout}\nstderr:\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("done: 3 of 3 goals reached"), "{stdout}");
    for area in ["kitchen", "living room with TV", "bedroom"] {
        assert!(stdout.contains(&format!("reached {area}")), "{area} not reached:\n{stdout}");
    }
    // Pose log lines show the robot moving.
    assert!(stdout.matches("pose=(").count() >= 10, "{stdout}");
    let plot = image::open(out.path().join("trajectory.png")).unwrap();
    assert!(plot.width() > 600);
}

#[test]
fn goto_in_tour_reaches_a_point_and_refuses_a_wall() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["tour", "--map", "maps/house", "--camera-hz", "0", "--goto", "10,6.75", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // A goal inside furniture (the TV stand) is refused with the reason, and the exit status
    // says so. (Goals within half a metre of free space are moved there instead.)
    let o = socrates()
        .args(["tour", "--map", "maps/house", "--camera-hz", "0", "--goto", "15.25,4.25", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success());
    assert!(stdout.contains("could not reach") && stdout.contains("goal"), "{stdout}");
}

#[test]
fn map_render_checks_and_draws_every_shipped_map() {
    let out = tempfile::tempdir().unwrap();
    for map in ["house", "office", "lab"] {
        let png = out.path().join(format!("{map}.png"));
        let o = socrates().args(["map", "render", &format!("maps/{map}"), "--out"]).arg(&png).output().unwrap();
        assert!(o.status.success(), "{map}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(image::open(&png).is_ok());
    }
}

#[test]
fn bad_arguments_fail_with_a_clear_message() {
    let o = socrates().args(["map", "render", "maps/nowhere", "--out", "/tmp/x.png"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no map at \"maps/nowhere\""));

    let o = socrates().args(["run", "--start", "1,nan,0"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("finite"), "{}", String::from_utf8_lossy(&o.stderr));

    let o = socrates().args(["tour", "--start", "0.2,3,0", "--goto", "1,1"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not free for the robot"));

    let o = socrates().args(["estop", "--robot", "bad/name"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a valid name"));

    // One parser for the perception backends, in both commands: an unknown one lists the
    // known ones; one that needs a server says which option names it.
    for args in [["perception", "--backend", "magic"], ["run", "--perception", "magic"]] {
        let o = socrates().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(err.contains("invalid value 'magic'") && err.contains("offline, vlm, clip, sim"), "{err}");
    }
    let o = socrates().args(["perception", "--backend", "vlm"]).env_remove("SOCRATES_VLM_URL").output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("needs --vlm-url"), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Only commands that open a Zenoh session take (and list) the Zenoh options; an offline
/// command refuses them rather than ignoring them.
#[test]
fn only_networked_commands_take_the_zenoh_options() {
    let help = |args: &[&str]| {
        let o = socrates().args(args).arg("--help").output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    for networked in [
        &["run"][..],
        &["robot"],
        &["search"],
        &["perception"],
        &["console"],
        &["goto"],
        &["estop"],
        &["alive"],
        &["router"],
        &["mission"],
        &["approach", "serve"],
        &["approach", "record"],
        &["ros2"],
    ] {
        let text = help(networked);
        // With a space after it: `--models` is not `--mode`.
        for option in ["--connect ", "--mode ", "--zenoh-user ", "--robot ", "--otlp-endpoint "] {
            assert!(text.contains(option), "{networked:?} --help lacks {option}");
        }
    }
    for offline in [
        &["eval"][..],
        &["prior"],
        &["prior-eval"],
        &["perceive"],
        &["appearance-eval"],
        &["bench-perception"],
        &["map", "generate"],
        &["map", "render"],
        &["approach", "eval"],
        &["approach", "demos"],
        &["sim", "snapshot"],
        &["replay"],
    ] {
        let text = help(offline);
        for option in ["--connect ", "--mode ", "--zenoh-user ", "--cfg ", "--tls-ca "] {
            assert!(!text.contains(option), "{offline:?} --help lists {option}:\n{text}");
        }
    }
    let o = socrates()
        .args(["map", "render", "maps/house", "--out", "/tmp/x.png", "--connect", "tcp/1.2.3.4:7447"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("unexpected argument '--connect'"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The console's command line parses (its HTTP address must not collide with Zenoh's global
/// `--listen`), and its password hasher prints an Argon2id hash, never the password.
#[test]
fn console_hash_password_prints_a_hash() {
    use std::io::Write;
    let mut child = socrates()
        .args(["console", "--hash-password"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(b"hunter2\n").unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let hash = String::from_utf8_lossy(&o.stdout);
    assert!(hash.starts_with("$argon2id$") && !hash.contains("hunter2"), "{hash}");
    let o = socrates().args(["console", "--bind", "not-an-address"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Container health checks: a service that is not there fails, with the network class of exit
/// code when the router cannot be reached at all.
#[test]
fn alive_fails_when_nothing_is_there() {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let o = socrates()
        .args(["alive", "--any", "--timeout-s", "1", "--mode", "client", "--connect", &format!("tcp/127.0.0.1:{port}")])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let o = socrates().args(["alive", "robot", "--timeout-s", "1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn sim_snapshot_reports_who_is_in_view() {
    let out = tempfile::tempdir().unwrap();
    let png = out.path().join("frame.png");
    let o = socrates()
        .args(["sim", "snapshot", "--map", "maps/house", "--pose", "4.5,2.5,-2.8", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("dad"), "{stdout}");
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (640, 480));
}

/// The real models and the sim oracle on the same rendered frames, by distance. Needs
/// `SOCRATES_MODELS`, `SOCRATES_DATA` (the sprites) and `ORT_DYLIB_PATH` (`.ci/run`).
#[test]
fn sim_detection_range_compares_the_real_models_with_the_oracle() {
    let env = |v: &str| std::env::var_os(v).unwrap_or_else(|| panic!("{v} is not set: run through .ci/run"));
    let sprites = PathBuf::from(env("SOCRATES_DATA")).join("sprites");
    let o = socrates()
        .args(["sim", "detection-range", "--map", "maps/house", "--sprites"])
        .arg(&sprites)
        .arg("--models")
        .arg(env("SOCRATES_MODELS"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines[0].contains("own accepted (oracle)") && lines[0].contains("other accepted (oracle)"), "{stdout}");
    // One row per distance; up close every person in view is found by both.
    assert_eq!(lines.len(), 9, "{stdout}");
    let row = |line: &str| -> Vec<String> {
        line.split_whitespace().filter(|t| *t != "(").map(|t| t.trim_end_matches(')').to_owned()).collect()
    };
    // distance, m, views, detected, (oracle), target views, own accepted, (oracle), others, other accepted, (oracle)
    let near = row(lines[1]);
    assert_eq!(near.len(), 11, "{stdout}");
    assert_eq!(near[0], "1.5", "{stdout}");
    assert!(near[2].parse::<usize>().unwrap() > 0, "{stdout}");
    let rate = |s: &str| s.parse::<f64>().unwrap();
    assert!(rate(&near[3]) >= 0.9 && rate(&near[4]) >= 0.9, "{stdout}");
    for line in &lines[1..] {
        for v in row(line).iter().skip(2).filter(|v| v.contains('.')) {
            assert!((0.0..=1.0).contains(&rate(v)), "{line}");
        }
    }
}

#[test]
fn map_generate_writes_a_building_that_loads_and_renders_and_refuses_unknown_venues() {
    let dir = tempfile::tempdir().unwrap();
    let (map, png) = (dir.path().join("ward"), dir.path().join("ward.png"));
    let o = socrates()
        .args(["map", "generate", "--venue", "hospital", "--seed", "7", "--out"])
        .arg(&map)
        .arg("--render")
        .arg(&png)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.starts_with("hospital-7 (tune): 8 areas") && stdout.contains("6 targets"), "{stdout}");
    assert!(image::open(&png).unwrap().width() > 400);
    // The written folder is an ordinary map: render checks it again.
    let o =
        socrates().args(["map", "render"]).arg(&map).arg("--out").arg(dir.path().join("again.png")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = socrates()
        .args(["map", "generate", "--venue", "spaceport", "--out"])
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("no venue \"spaceport\"") && err.contains("hospital"), "{err}");
}

#[test]
fn prior_prints_each_area_and_prior_eval_reports_the_held_back_venues_as_json() {
    let o = socrates()
        .args(["prior", "--map", "maps/office", "--clue", "employee and taking a rest", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let areas = v["areas"].as_array().unwrap();
    assert_eq!(v["source"], "Embedding");
    assert_eq!(areas[0]["label"], "break room", "{v}");
    let total: f64 = areas.iter().map(|a| a["probability"].as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9 && areas.iter().all(|a| a["probability"].as_f64().unwrap() > 0.0), "{v}");
    let o = socrates().args(["prior", "--map", "maps/office", "--clue", " "]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("empty"));

    let o =
        socrates().args(["prior-eval", "--venues", "maps/venues", "--split", "holdout", "--json"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    // Three held-back venues of eight areas, eight clues each.
    assert_eq!(last["cases"], 192, "{last}");
    let top1 = last["top1"].as_f64().unwrap();
    let top3 = last["top3"].as_f64().unwrap();
    let p = last["mean_p_truth"].as_f64().unwrap();
    // Better than chance (1/8) by far, and the table says the same numbers.
    assert!(top1 > 0.4 && top3 >= top1 && p > 0.2 && p < top1 + 0.2, "{last}");
    assert_eq!(last["by_venue"].as_object().unwrap().len(), 3);
    assert!(stdout.contains(&format!("| all | 192 | {top1:.3} | {top3:.3} | {p:.3} |")), "{stdout}");
    let o = socrates().args(["prior-eval", "--cases", "no/such.csv"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("no/such.csv"));
}

#[test]
fn eval_on_generated_buildings_reports_each_split_and_venue() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args([
            "eval",
            "--generated",
            "2",
            "--venues",
            "school,museum",
            "--methods",
            "knowledge-prior,socrates",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.path().join("generated.md")).unwrap();
    assert!(
        report.contains("## tune venues (1 buildings)") && report.contains("## holdout venues (1 buildings)"),
        "{report}"
    );
    assert!(
        report.contains("| school | tune | 1 | socrates |") && report.contains("| museum | holdout | 1 | socrates |")
    );
    // Both generated maps are ordinary map folders, and every episode has a finite shortest path.
    assert!(
        out.path().join("maps/school-0/map.yaml").exists() && out.path().join("maps/museum-0/scenarios.yaml").exists()
    );
    let episodes = std::fs::read_to_string(out.path().join("episodes.csv")).unwrap();
    assert_eq!(episodes.lines().count(), 1 + 2 * 6 * 2 * 2);
    for line in episodes.lines().skip(1) {
        let shortest: f64 = line.split(',').nth(8).unwrap().parse().unwrap();
        assert!(shortest.is_finite() && shortest > 0.0, "{line}");
    }
}

/// The dev photos (never the held-back ones): `SOCRATES_DATA`, set by `.ci/run`.
fn dev_photos() -> PathBuf {
    let data = std::env::var_os("SOCRATES_DATA").expect("SOCRATES_DATA (the labelled photos; .ci/run sets it)");
    PathBuf::from(data).join("appearance/dev")
}

/// `perceive` on a real photo with the real models: it lists the people it found (with gaze),
/// answers the question with its evidence, and writes the annotated image; bad input is refused
/// with the reason. `appearance-eval` on a few labelled cases: the counts add up to the cases
/// and their labels, in the JSON and in the per-case CSV.
#[test]
fn perceive_and_appearance_eval_on_real_photos() {
    let photo = dev_photos().join("ccp_0009.jpg");
    let out = tempfile::tempdir().unwrap();
    let annotated = out.path().join("annotated.png");
    let o = socrates()
        .arg("perceive")
        .arg(&photo)
        .args(["--appearance", "wearing a green coat with brown hair", "--out"])
        .arg(&annotated)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("person 0: score"), "{stdout}");
    assert!(stdout.contains("\"Is a person wearing a green coat with brown hair?\" -> "), "{stdout}");
    assert!(stdout.contains("wanted green"), "the evidence names the coat colour: {stdout}");
    let (w, h) = image::image_dimensions(&photo).unwrap();
    assert_eq!(image::image_dimensions(&annotated).unwrap(), (w, h));
    let o = socrates().arg("perceive").arg(&photo).args(["--appearance", "   "]).output().unwrap();
    assert!(!o.status.success());
    let o = socrates().args(["perceive", "no-such-photo.jpg", "--appearance", "wearing a red coat"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("no-such-photo.jpg"));

    // Six dev cases, their images named by absolute path.
    let all = std::fs::read_to_string(dev_photos().join("cases.csv")).unwrap();
    let mut csv = String::from("image,appearance,expected\n");
    let mut yes = 0;
    for line in all.lines().skip(1).take(6) {
        let (image, rest) = line.split_once(',').unwrap();
        yes += usize::from(rest.ends_with(",yes"));
        csv += &format!("{},{rest}\n", dev_photos().join(image).display());
    }
    let cases = out.path().join("cases.csv");
    std::fs::write(&cases, csv).unwrap();
    let per_case = out.path().join("per_case.csv");
    let o = socrates()
        .args(["appearance-eval", "--json", "--cases"])
        .arg(&cases)
        .arg("--per-case")
        .arg(&per_case)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(r["cases"], 6, "{r}");
    let n = |k: &str| r[k].as_u64().unwrap() as usize;
    assert_eq!(n("tp") + n("fn"), yes, "{r}");
    assert_eq!(n("tn") + n("fp"), 6 - yes, "{r}");
    assert_eq!(std::fs::read_to_string(&per_case).unwrap().lines().count(), 7);

    // Two case files pooled, cross-validated in 2 folds of photos: every case is answered once
    // by a fold that did not fit on it, and the fitted parameters load back with `--params`.
    let (first, second) = csv_halves(&std::fs::read_to_string(&cases).unwrap());
    let (a, b) = (out.path().join("a.csv"), out.path().join("b.csv"));
    std::fs::write(&a, first).unwrap();
    std::fs::write(&b, second).unwrap();
    let cv_dir = out.path().join("cv");
    let o = socrates()
        .args(["appearance-eval", "--json", "--folds", "2", "--cases"])
        .arg(&a)
        .arg("--cases")
        .arg(&b)
        .arg("--out")
        .arg(&cv_dir)
        .arg("--per-case")
        .arg(&per_case)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let cv: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(cv["held_out"]["cases"], 6, "{cv}");
    assert_eq!(cv["folds"].as_array().unwrap().len(), 2, "{cv}");
    assert_eq!(std::fs::read_to_string(&per_case).unwrap().lines().count(), 7);
    for f in ["cross_validation.json", "params.json", "errors.csv"] {
        assert!(cv_dir.join(f).is_file(), "{f}");
    }
    let o = socrates()
        .args(["appearance-eval", "--json", "--cases"])
        .arg(&cases)
        .arg("--params")
        .arg(cv_dir.join("params.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().last().unwrap()).unwrap();
    assert_eq!(r["tp"], cv["fitted_on_all_in_sample"]["tp"], "{r}\n{cv}");
    assert_eq!(r["fp"], cv["fitted_on_all_in_sample"]["fp"], "{r}\n{cv}");
    // Parameters that are not judge parameters are refused by name; one fold is refused.
    let bad = out.path().join("bad.json");
    std::fs::write(&bad, r#"{"hair_black": 40}"#).unwrap();
    let o = socrates().args(["appearance-eval", "--cases"]).arg(&cases).arg("--params").arg(&bad).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("hair_black"));
    let o = socrates().args(["appearance-eval", "--folds", "1", "--cases"]).arg(&cases).output().unwrap();
    assert!(!o.status.success());
}

/// A case file's header with its first three cases, and with the rest.
fn csv_halves(csv: &str) -> (String, String) {
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    let half = |r: &[&str]| format!("{header}\n{}\n", r.join("\n"));
    (half(&rows[..3]), half(&rows[3..]))
}

/// `approach demos` writes the scripted expert's demonstrations: as many per gaze value as
/// asked, marked synthetic, the same for the same seed, and ones the approach can learn from
/// (KDMRL learns a reward from them); zero per gaze is refused.
#[test]
fn approach_demos_writes_a_set_that_loads_and_is_the_same_for_a_seed() {
    let out = tempfile::tempdir().unwrap();
    let write = |name: &str, seed: &str| {
        let path = out.path().join(name);
        let o = socrates()
            .args(["approach", "demos", "--per-gaze", "2", "--seed", seed, "--out"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("wrote 4 synthetic demonstrations"));
        path
    };
    let a = write("a.json", "7");
    let set = socrates_approach::DemoSet::load(&a).unwrap();
    assert!(set.synthetic);
    assert_eq!(set.demonstrations.len(), 4);
    assert_eq!(set.demonstrations.iter().filter(|d| d.gaze == 1).count(), 2);
    assert!(set.demonstrations.iter().all(|d| d.states.len() > 5), "{:?}", set.demonstrations[0].states.len());
    assert_eq!(std::fs::read(write("b.json", "7")).unwrap(), std::fs::read(&a).unwrap(), "same seed, same set");
    assert_ne!(std::fs::read(write("c.json", "8")).unwrap(), std::fs::read(&a).unwrap(), "another seed, another set");
    // The approach learns from them.
    socrates_approach::kdmrl::learn(
        &set,
        &socrates_approach::StateGrid::paper(),
        &socrates_approach::KdmrlParams::default(),
    )
    .unwrap();
    let o = socrates()
        .args(["approach", "demos", "--per-gaze", "0", "--out"])
        .arg(out.path().join("z.json"))
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--per-gaze must be at least 1"));
}

/// `bench-perception` on two real photos, one iteration: the Rust and Python rows, each with a
/// positive time and the people and faces it found, side by side with their ratio. Its Python
/// environment is made on first use (a fresh machine needs no install); an interpreter without
/// the packages is refused before any benchmarking, naming what to install.
#[test]
fn bench_perception_prints_rust_and_the_python_reference_side_by_side() {
    let photos = tempfile::tempdir().unwrap();
    for name in ["ccp_0009.jpg", "ccp_0015.jpg"] {
        std::fs::copy(dev_photos().join(name), photos.path().join(name)).unwrap();
    }
    let o = socrates()
        .args(["bench-perception", "--iterations", "1", "--python-bin", "/bin/false", "--photos"])
        .arg(photos.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains("/bin/false cannot `import onnxruntime, numpy, PIL`") && stderr.contains("requirements.txt"),
        "{stderr}"
    );

    let o = socrates().args(["bench-perception", "--iterations", "1", "--photos"]).arg(photos.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.starts_with("2 photos x 1 iterations"), "{stdout}");
    // name, ms/frame, ORT ms, outside ORT %, people, faces
    let row = |name: &str| -> (f64, f64, u64, u64) {
        let line = stdout
            .lines()
            .find(|l| {
                l.strip_prefix(name).is_some_and(|rest| rest.trim_start().starts_with(|c: char| c.is_ascii_digit()))
            })
            .unwrap_or_else(|| panic!("no {name} row: {stdout}"));
        let f: Vec<&str> = line[name.len()..].split_whitespace().collect();
        assert_eq!(f.len(), 5, "{line}");
        (f[0].parse().unwrap(), f[1].parse().unwrap(), f[3].parse().unwrap(), f[4].parse().unwrap())
    };
    let (rust_ms, rust_ort, rust_people, rust_faces) = row("rust");
    let (py_ms, py_ort, py_people, py_faces) = row("python");
    for (ms, ort) in [(rust_ms, rust_ort), (py_ms, py_ort)] {
        assert!(ms > 0.0 && ort > 0.0 && ort <= ms * 1.01, "{stdout}");
    }
    // Both sides ran the same detector on the same photos.
    assert!(rust_people > 0 && py_people > 0 && rust_people.abs_diff(py_people) <= 1, "{stdout}");
    assert!(rust_faces <= rust_people && py_faces <= py_people, "{stdout}");
    assert!(row("rust x2").0 > 0.0 && row("python x2").0 > 0.0, "{stdout}");
    let ratio: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("rust / python time: "))
        .and_then(|r| r.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!((ratio - rust_ms / py_ms).abs() < 0.01, "{ratio} vs {rust_ms} / {py_ms}");
}

/// `approach bench` on small sample counts: the KDMRL timing on the shipped demonstrations, α
/// written for the reference (one f64 per inducing point), FMT* on the disc world (every path
/// at least the 10 m straight line, which a disc blocks) and on the paper cost, the rows the
/// same sample counts it was given, and the problems the Python references read.
#[test]
fn approach_bench_writes_the_timings_and_the_reference_problems() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["approach", "bench", "--samples", "300,600", "--seeds", "2", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(out.path().join("rust.json")).unwrap()).unwrap();
    let k = &r["kdmrl"];
    let inducing = k["inducing_points"].as_u64().unwrap();
    assert_eq!(inducing, 7488, "{k}");
    assert!(k["samples"].as_u64().unwrap() > 100 && k["solve_ms"].as_f64().unwrap() > 0.0, "{k}");
    assert_eq!(std::fs::metadata(out.path().join("kdmrl_alpha.f64")).unwrap().len(), 8 * inducing);
    for (key, rows) in [("fmt_path_length", &r["fmt_path_length"]), ("fmt_paper_cost", &r["fmt_paper_cost"])] {
        let rows = rows.as_array().unwrap();
        let counts: Vec<u64> = rows.iter().map(|row| row["samples"].as_u64().unwrap()).collect();
        assert_eq!(counts, [300, 600], "{key}");
        for row in rows {
            let solved = row["solved"].as_u64().unwrap();
            assert!(solved <= 2 && row["time_ms"].as_f64().unwrap() > 0.0, "{key} {row}");
            if solved > 0 && key == "fmt_path_length" {
                assert!(row["mean_length"].as_f64().unwrap() > 10.0, "shorter than the straight line: {row}");
            }
        }
        assert!(rows.iter().any(|row| row["solved"].as_u64().unwrap() > 0), "{key}: nothing solved {rows:?}");
    }
    let problem: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("fmt_problem.json")).unwrap()).unwrap();
    assert_eq!(problem["samples"], serde_json::json!([300, 600]));
    assert_eq!(problem["seeds"], 2);
    assert!(out.path().join("kdmrl_problem.json").is_file());
    assert!(stdout.contains("FMT* path length, 600 samples"), "{stdout}");

    for bad in [["--seeds", "0"], ["--samples", "0,100"]] {
        let o = socrates().args(["approach", "bench"]).args(bad).arg("--out").arg(out.path()).output().unwrap();
        assert!(!o.status.success(), "{bad:?} accepted");
        assert!(String::from_utf8_lossy(&o.stderr).contains("must"), "{bad:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// A free TCP port on loopback.
#[cfg(feature = "spot")]
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// `socrates fake-spot` and `socrates robot --backend spot` as a user starts them, and `socrates
/// goto` driving the Spot through the robot service.
#[cfg(feature = "spot")]
#[test]
fn robot_backend_spot_drives_the_fake_spot_from_the_command_line() {
    use std::time::{Duration, Instant};
    struct Killed(std::process::Child);
    impl Drop for Killed {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let (ca, cred) = (dir.path().join("ca.pem"), dir.path().join("spot.cred"));
    let spot_port = free_port();
    let _fake = Killed(
        socrates()
            .args([
                "fake-spot",
                "--map",
                "maps/house",
                "--camera-hz",
                "0",
                "--listen",
                &format!("127.0.0.1:{spot_port}"),
            ])
            .arg("--ca-out")
            .arg(&ca)
            .arg("--credentials-out")
            .arg(&cred)
            .spawn()
            .unwrap(),
    );
    let start = Instant::now();
    while !(ca.exists() && cred.exists()) {
        assert!(start.elapsed() < Duration::from_secs(20), "the fake wrote no CA or credentials");
        std::thread::sleep(Duration::from_millis(50));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(&cred).unwrap().permissions().mode() & 0o777, 0o600);
    }
    // Without credentials the robot service refuses to start, and says where they come from.
    let o = socrates()
        .args(["robot", "--backend", "spot", "--hostname", "127.0.0.1", "--spot-port", &spot_port.to_string()])
        .arg("--spot-ca")
        .arg(&ca)
        .env_remove("SOCRATES_SPOT_USERNAME")
        .env_remove("SOCRATES_SPOT_CREDENTIALS")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("SOCRATES_SPOT_USERNAME"), "{err}");
    let zenoh = format!("tcp/127.0.0.1:{}", free_port());
    let _robot = Killed(
        socrates()
            .args(["robot", "--backend", "spot", "--map", "maps/house", "--camera-hz", "0", "--hostname", "127.0.0.1"])
            .args(["--spot-port", &spot_port.to_string(), "--listen", &zenoh])
            .arg("--spot-ca")
            .arg(&ca)
            .arg("--spot-credentials")
            .arg(&cred)
            .spawn()
            .unwrap(),
    );
    let o = socrates()
        .args(["goto", "10", "6.75", "--map", "maps/house", "--timeout-s", "60", "--connect", &zenoh])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `eval --moving`: the people walk, and the report says so and counts the questions.
#[test]
fn eval_with_walking_people_says_so_and_counts_the_questions() {
    let out = tempfile::tempdir().unwrap();
    let o = socrates()
        .args(["eval", "--maps", "maps/house", "--methods", "socrates", "--moving", "--no-plots", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.path().join("results.md")).unwrap();
    assert!(md.starts_with("People walk:"), "{md}");
    let questions = md
        .lines()
        .find_map(|l| l.strip_prefix("Questions per episode (people walk): socrates "))
        .expect("no questions line");
    assert!(questions.trim().parse::<f64>().unwrap() >= 1.0, "{md}");
}

/// With walking people, remembering rejected people by appearance (`--reid`) asks the operator
/// less and counts fewer false detections than remembering them by position alone. (It also
/// finds the target less often on these maps, which is why it is off by default: see
/// docs/search.md.)
#[test]
fn remembering_rejected_people_by_appearance_asks_less_when_people_walk() {
    let run = |extra: &[&str]| {
        let out = tempfile::tempdir().unwrap();
        let o = socrates()
            .args([
                "eval",
                "--maps",
                "maps/house,maps/office",
                "--methods",
                "socrates",
                "--moving",
                "--seeds",
                "3",
                "--no-plots",
                "--out",
            ])
            .arg(out.path())
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.path().join("results.json")).unwrap()).unwrap();
        let md = std::fs::read_to_string(out.path().join("results.md")).unwrap();
        let questions: f64 = md
            .lines()
            .find_map(|l| l.strip_prefix("Questions per episode (people walk): socrates "))
            .expect("no questions line")
            .trim()
            .parse()
            .unwrap();
        (
            json["overall"]["socrates"]["fd"].as_f64().unwrap(),
            questions,
            json["overall"]["socrates"]["sr"].as_f64().unwrap(),
        )
    };
    let (fd_memory, q_memory, sr_memory) = run(&["--reid"]);
    let (fd_position, q_position, sr_position) = run(&[]);
    eprintln!(
        "per episode: {fd_memory:.2} / {fd_position:.2} false detections, {q_memory:.2} / {q_position:.2} questions, SR {sr_memory:.3} / {sr_position:.3} (by appearance / by position)"
    );
    // The memory asks less and never counts more false detections; with the operator
    // judging people where they are now, the search finds the walking target in 0.93 of the
    // episodes (issue 23 asks 0.9), with the memory in 0.89.
    assert!(q_memory < q_position, "{q_memory} vs {q_position}");
    assert!(fd_memory <= fd_position, "{fd_memory} vs {fd_position}");
    assert!(sr_position >= 0.9, "{sr_position}");
    assert!(sr_memory >= 0.85, "{sr_memory}");
}
