//! The binary as separate processes. One mission through a router, each process exporting
//! OpenTelemetry spans over OTLP/HTTP to a local receiver: the mission's trace must span console
//! → search → perception → approach → robot, joined by the trace context the services carry in
//! Zenoh attachments. A dead or hanging collector slows nothing. `estop` and `reset` latch and
//! clear a robot process's E-stop. `mission` follows a mission to its end while a person at
//! `operator --cli`'s terminal answers the questions.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::json;
use socrates_tests::console::{login, PASSWORD};
use socrates_tests::otlp::{self, Span};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// The service processes; killed (not flushed) if the test panics.
struct Fleet(Vec<(&'static str, Child)>);

impl Fleet {
    fn spawn(&mut self, name: &'static str, args: &[String], env: &[(&str, &str)]) {
        let mut c = Command::new(env!("CARGO_BIN_EXE_socrates"));
        c.current_dir(repo())
            .args(args)
            .env("RUST_LOG", "warn")
            .env("SOCRATES_MAPS", repo().join("maps"))
            .stdout(Stdio::null())
            .stderr(Stdio::inherit());
        for (k, v) in env {
            c.env(k, v);
        }
        self.0.push((name, c.spawn().unwrap()));
    }

    /// As [`Fleet::spawn`], with the process's stdin and stdout piped to this test.
    fn spawn_piped(
        &mut self,
        name: &'static str,
        args: &[String],
    ) -> (std::process::ChildStdin, std::process::ChildStdout) {
        let mut child = Command::new(env!("CARGO_BIN_EXE_socrates"))
            .current_dir(repo())
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let pipes = (child.stdin.take().unwrap(), child.stdout.take().unwrap());
        self.0.push((name, child));
        pipes
    }

    /// SIGTERM every process (a graceful stop flushes its span exporter) and waits for it.
    fn stop(&mut self) {
        for (_, child) in &self.0 {
            let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
        }
        let deadline = Instant::now() + Duration::from_secs(15);
        for (name, child) in &mut self.0 {
            loop {
                match child.try_wait().unwrap() {
                    Some(status) => {
                        assert!(status.success(), "{name} exited with {status} after SIGTERM");
                        break;
                    }
                    None if Instant::now() > deadline => panic!("{name} did not stop within 15 s of SIGTERM"),
                    None => std::thread::sleep(Duration::from_millis(50)),
                }
            }
        }
        self.0.clear();
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        for (_, child) in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The services a span's name shows, walking up from `span` to the root of its trace.
fn ancestry<'a>(span: &'a Span, by_id: &HashMap<&str, &'a Span>) -> Vec<&'a Span> {
    let mut chain = vec![span];
    let mut at = span;
    while let Some(parent) = by_id.get(at.parent_span_id.as_str()) {
        chain.push(parent);
        at = parent;
        assert!(chain.len() < 64, "a cycle in the span tree at {}", at.name);
    }
    chain
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_mission_is_one_trace_from_the_console_to_the_robot() {
    let (endpoint, received) = otlp::start().await;
    let port = socrates_tests::free_port().to_string();
    let router = format!("tcp/127.0.0.1:{port}");
    let console_addr = format!("127.0.0.1:{}", socrates_tests::free_port());
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    let client = ["--mode", "client", "--connect", router.as_str(), "--otlp-endpoint", endpoint.as_str()];
    // The Zenoh options follow the command, as only networked commands take them.
    let with = |args: &[&str]| -> Vec<String> { args.iter().chain(&client).map(|s| (*s).to_owned()).collect() };

    let mut fleet = Fleet(Vec::new());
    fleet.spawn("router", &["router".to_owned(), "--listen".to_owned(), router.clone()], &[]);
    // A client that finds no router exits (as it should); on a loaded machine the router can
    // take a moment to listen, so the others start once it does.
    socrates_tests::within(Duration::from_secs(20), "the router listening", async {
        while tokio::net::TcpStream::connect(("127.0.0.1", port.parse::<u16>().unwrap())).await.is_err() {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    // Near the mom (kitchen), so the mission is short.
    fleet.spawn("robot", &with(&["robot", "--map", "maps/house", "--start", "3.5,2.5,-1.5"]), &[]);
    fleet.spawn("perception", &with(&["perception", "--backend", "sim"]), &[]);
    fleet.spawn("search", &with(&["search", "--maps", "maps"]), &[]);
    fleet.spawn("approach", &with(&["approach", "serve", "--maps", "maps"]), &[]);
    fleet.spawn("operator", &with(&["operator", "--sim", "house", "--target", "mom"]), &[]);
    fleet.spawn(
        "console",
        &with(&["console", "--maps", "maps", "--map", "house", "--bind", console_addr.as_str()]),
        &[("SOCRATES_CONSOLE_PASSWORD_HASH", hash.as_str())],
    );

    let url = format!("http://{console_addr}");
    let http = socrates_tests::console::http();
    socrates_tests::within(Duration::from_secs(20), "the console listening", async {
        while http.get(format!("{url}/healthz")).send().await.is_err() {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    let page = login(&url, "tracer").await;
    // Every service's liveliness reaches the console before the mission starts.
    socrates_tests::within(Duration::from_secs(20), "every service alive on the console", async {
        loop {
            let state: serde_json::Value = page.get("/api/state").await.json().await.unwrap();
            let alive: Vec<&str> = state["health"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|h| h["alive"] == json!(true))
                .filter_map(|h| h["service"].as_str())
                .collect();
            if ["robot", "perception", "search", "approach", "operator"].iter().all(|s| alive.contains(s)) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    })
    .await;
    let (status, body) = page
        .post(
            "/api/mission/start",
            json!({ "appearance": "wearing a blue shirt with white hair", "clue": "mom and cooking for dinner", "map": "house" }),
        )
        .await;
    assert!(status.is_success(), "{status} {body}");
    let phase = socrates_tests::within(Duration::from_secs(150), "the mission ending", async {
        loop {
            let state: serde_json::Value = page.get("/api/state").await.json().await.unwrap();
            let phase = state["mission"]["phase"].clone();
            let text = phase.to_string();
            if ["Succeeded", "Failed", "Cancelled"].iter().any(|p| text.contains(p)) {
                break phase;
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
    })
    .await;
    assert_eq!(phase, json!("Succeeded"));
    // Graceful stops flush every exporter.
    tokio::task::spawn_blocking(move || fleet.stop()).await.unwrap();

    let spans = received.spans();
    let root = spans
        .iter()
        .find(|s| s.name == "console_start_mission")
        .unwrap_or_else(|| panic!("no console_start_mission span among {} received", spans.len()));
    assert_eq!(root.service, "console");
    let trace: Vec<&Span> = spans.iter().filter(|s| s.trace_id == root.trace_id).collect();
    let services: HashSet<&str> = trace.iter().map(|s| s.service.as_str()).collect();
    let by_id: HashMap<&str, &Span> = trace.iter().map(|s| (s.span_id.as_str(), *s)).collect();
    let names: Vec<String> = trace.iter().map(|s| format!("{}:{}", s.service, s.name)).collect();
    eprintln!("the mission's trace: {} spans from {services:?}", trace.len());
    for service in ["console", "search", "perception", "approach", "robot", "operator"] {
        assert!(services.contains(service), "no {service} span in the trace: {names:?}");
    }
    // Not only the same trace id: each span's parents lead to the console's, across processes.
    for span in &trace {
        let chain = ancestry(span, &by_id);
        let top = chain.last().unwrap();
        assert_eq!(top.span_id, root.span_id, "{}:{} does not lead to the console: {chain:?}", span.service, span.name);
    }
    // The approach drove the robot: a robot span whose parent is an approach span.
    let robot_under_approach = trace.iter().any(|s| {
        s.service == "robot"
            && s.name == "robot_drive"
            && by_id.get(s.parent_span_id.as_str()).is_some_and(|p| p.service == "approach")
    });
    assert!(robot_under_approach, "no robot_drive span under an approach span: {names:?}");
}

/// Drives the robot process 3 m down the hall (to (11, 6.75)) with `socrates goto`, both
/// exporting to `endpoint` (none: no exporter). Returns how long until goto reported arrival,
/// how long goto then took to exit (its exporter's last flush), and how long the robot took to
/// stop after SIGTERM.
fn drive_with_collector(endpoint: Option<&str>) -> (Duration, Duration, Duration) {
    use std::io::BufRead;
    let port = socrates_tests::free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let otlp: Vec<String> = endpoint.map(|e| vec!["--otlp-endpoint".to_owned(), e.to_owned()]).unwrap_or_default();
    let mut fleet = Fleet(Vec::new());
    let robot: Vec<String> = ["robot", "--map", "maps/house", "--mode", "peer", "--listen", listen.as_str()]
        .iter()
        .map(|s| (*s).to_owned())
        .chain(otlp.clone())
        .collect();
    fleet.spawn("robot", &robot, &[]);
    let started = Instant::now();
    let mut goto = Command::new(env!("CARGO_BIN_EXE_socrates"))
        .current_dir(repo())
        .env("RUST_LOG", "warn")
        .args([
            "goto",
            "11",
            "6.75",
            "--map",
            "maps/house",
            "--timeout-s",
            "90",
            "--mode",
            "peer",
            "--connect",
            listen.as_str(),
        ])
        .args(&otlp)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = goto.stdout.take().unwrap();
    let mut arrived = None;
    let mut printed = Vec::new();
    for line in std::io::BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if line.contains("arrived at") && arrived.is_none() {
            arrived = Some(started.elapsed());
        }
        printed.push(line);
    }
    let status = goto.wait().unwrap();
    let exited = started.elapsed();
    let arrived = arrived.unwrap_or_else(|| panic!("goto with collector {endpoint:?} did not arrive: {printed:?}"));
    assert!(status.success(), "goto with collector {endpoint:?}: {status} {printed:?}");
    let stopping = Instant::now();
    fleet.stop();
    (arrived, exited - arrived, stopping.elapsed())
}

#[test]
fn a_dead_or_hanging_collector_neither_slows_nor_breaks_a_service() {
    // A collector that accepts connections and never answers.
    let hanging = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let hanging_url = format!("http://{}", hanging.local_addr().unwrap());
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for s in hanging.incoming() {
            held.push(s);
        }
    });
    let dead_url = format!("http://127.0.0.1:{}", socrates_tests::free_port());
    let (reference, _, _) = drive_with_collector(None);
    for (what, url) in [("dead", dead_url.as_str()), ("hanging", hanging_url.as_str())] {
        let (drove, exit, stopped) = drive_with_collector(Some(url));
        eprintln!(
            "{what} collector: arrived after {:.1} s (no exporter: {:.1} s); goto exited {:.2} s later, the robot {:.2} s after SIGTERM",
            drove.as_secs_f64(),
            reference.as_secs_f64(),
            exit.as_secs_f64(),
            stopped.as_secs_f64()
        );
        // The exporter works on its own thread with a 2 s timeout: the drive does not wait on
        // it, and a shutdown's last flush waits at most about that long.
        assert!(drove < reference.mul_f64(1.3) + Duration::from_secs(1), "{what}: {drove:?} vs {reference:?}");
        assert!(exit < Duration::from_secs(4), "{what}: goto took {exit:?} to exit after arriving");
        assert!(stopped < Duration::from_secs(4), "{what}: the robot took {stopped:?} to stop");
    }
}

/// `socrates estop` and `socrates reset` against a robot process: each exits 0 once the robot's
/// own state shows the change, which a separate session here sees too, and the latched E-stop
/// holds the robot still against a velocity command in between.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_estop_and_reset_commands_latch_and_clear_a_running_robots_e_stop() {
    use socrates_proto::{CommandSource, Keys, RobotState, Service, Twist2D, VelocityCommand};
    use socrates_runtime::Node;
    let port = socrates_tests::free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let mut fleet = Fleet(Vec::new());
    let robot = ["robot", "--map", "maps/house", "--robot", "cli-estop", "--mode", "peer", "--listen", listen.as_str()];
    fleet.spawn("robot", &robot.map(str::to_owned), &[]);
    let cli = |args: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_socrates"));
        c.current_dir(repo()).env("RUST_LOG", "warn").args(args);
        c.args(["--robot", "cli-estop", "--mode", "peer", "--connect", listen.as_str()]);
        c
    };
    // Runs a CLI command off the async workers; it must succeed and print `says`.
    let run = |mut c: Command, says: &'static str| async move {
        let o = tokio::task::spawn_blocking(move || c.output().unwrap()).await.unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains(says), "{}", String::from_utf8_lossy(&o.stdout));
    };

    // Our own view of the robot, through the same kind of session.
    let session = socrates_tests::peer_args(None, Some(port)).open_session().await.unwrap();
    let keys = Keys::new("cli-estop").unwrap();
    let node = Node::new(session, keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, Duration::from_secs(30)).await.unwrap();
    let state = node.latest::<RobotState>(keys.robot_state()).await.unwrap();

    run(cli(&["estop", "--reason", "cli test"]), "robot E-stopped").await;
    socrates_tests::eventually(Duration::from_secs(2), "our session seeing the E-stop", || {
        state.get().is_some_and(|s| s.msg.estopped)
    })
    .await;
    // Latched: a teleop command a second long does not move it.
    let drive = node.publisher::<VelocityCommand>(keys.cmd_velocity()).await.unwrap();
    let before = state.get().unwrap().msg.odometer_m;
    for _ in 0..20 {
        let cmd = VelocityCommand::new(CommandSource::Teleop, Twist2D { vx: 0.5, vy: 0.0, omega: 0.0 }, 300);
        drive.put(&cmd).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let s = state.get().unwrap().msg.clone();
    assert!(s.estopped && s.odometer_m - before < 1e-6, "moved {} m while E-stopped", s.odometer_m - before);

    run(cli(&["reset"]), "robot reset").await;
    socrates_tests::eventually(Duration::from_secs(2), "our session seeing the reset", || {
        state.get().is_some_and(|s| !s.msg.estopped)
    })
    .await;
    tokio::task::spawn_blocking(move || fleet.stop()).await.unwrap();
}

/// Where `operator --cli` says the candidate stands: `… at (5.0, 4.8) score …`.
fn candidate_at(line: &str) -> Option<(f64, f64)> {
    let rest = &line[line.find(" at (")? + 5..];
    let (x, rest) = rest.split_once(", ")?;
    let (y, _) = rest.split_once(')')?;
    Some((x.parse().ok()?, y.parse().ok()?))
}

/// `socrates mission` on a system of separate processes, with `operator --cli` as the operator:
/// the test is the person at that terminal and answers from what it shows (the candidate's
/// estimated position against where the mom stands), typing a non-answer first. The mission
/// ends found, `mission` exits 0 and draws its plot, and the operator asked again after the typo.
#[test]
fn the_mission_command_follows_a_mission_answered_at_the_operator_terminal() {
    use std::io::{BufRead, Write};
    let port = socrates_tests::free_port();
    let router = format!("tcp/127.0.0.1:{port}");
    let client = ["--mode", "client", "--connect", router.as_str()];
    // The Zenoh options follow the command, as only networked commands take them.
    let with = |args: &[&str]| -> Vec<String> { args.iter().chain(&client).map(|s| (*s).to_owned()).collect() };
    let mut fleet = Fleet(Vec::new());
    fleet.spawn("router", &["router".to_owned(), "--listen".to_owned(), router.clone()], &[]);
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "the router is not listening after 20 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    fleet.spawn("robot", &with(&["robot", "--map", "maps/house", "--start", "3.5,2.5,-1.5"]), &[]);
    fleet.spawn("perception", &with(&["perception", "--backend", "sim"]), &[]);
    fleet.spawn("search", &with(&["search", "--maps", "maps"]), &[]);
    fleet.spawn("approach", &with(&["approach", "serve", "--maps", "maps"]), &[]);
    let (mut typed, shown) = fleet.spawn_piped("operator", &with(&["operator", "--cli"]));

    // The person at the operator's terminal.
    let (said, heard) = std::sync::mpsc::channel::<(String, Option<bool>)>();
    std::thread::spawn(move || {
        let mut first = true;
        for line in std::io::BufReader::new(shown).lines() {
            let Ok(line) = line else { return };
            let answer = if line.contains("Is this the person") {
                let yes = candidate_at(&line).is_some_and(|(x, y)| (x - 5.0).hypot(y - 4.8) < 1.0);
                if first {
                    let _ = typed.write_all(b"dunno\n");
                    first = false;
                }
                let _ = typed.write_all(if yes { b"y\n" } else { b"n\n" });
                let _ = typed.flush();
                Some(yes)
            } else {
                None
            };
            if said.send((line, answer)).is_err() {
                return;
            }
        }
    });

    let out = tempfile::tempdir().unwrap();
    let mission = Command::new(env!("CARGO_BIN_EXE_socrates"))
        .current_dir(repo())
        .env("RUST_LOG", "warn")
        .args(["mission", "--map", "maps/house", "--person", "mom", "--timeout-s", "150", "--out"])
        .arg(out.path())
        .args(client)
        .output()
        .unwrap();
    let printed = String::from_utf8_lossy(&mission.stdout).into_owned();
    let lines: Vec<(String, Option<bool>)> = heard.try_iter().collect();
    let terminal: Vec<&str> = lines.iter().map(|(l, _)| l.as_str()).collect();
    assert!(
        mission.status.success(),
        "mission: {}\n{printed}\n{}\noperator terminal: {terminal:#?}",
        mission.status,
        String::from_utf8_lossy(&mission.stderr)
    );
    assert!(printed.contains("found the person:"), "{printed}");
    assert!(out.path().join("mission.png").is_file(), "no mission plot: {printed}");
    let answers: Vec<bool> = lines.iter().filter_map(|(_, a)| *a).collect();
    assert!(answers.contains(&true), "the operator never said yes: {terminal:#?}");
    assert!(terminal.iter().any(|l| l.contains("\"dunno\" is not an answer")), "no re-ask: {terminal:#?}");
    // Every "no" the terminal gave shows in the mission's own count of false detections.
    let noes = answers.iter().filter(|a| !**a).count();
    assert!(printed.contains(&format!("{noes} false detection(s)")), "{noes} noes typed: {printed}");
    fleet.stop();
}

/// `approach record --teleop` against a robot process: this test types the keys at the
/// recorder's terminal (forward, then stop once the robot is close), watching the robot through
/// its own session. The recording ends by itself once the robot is stopped within 0.6 m of the
/// person, and the file holds one demonstration in the person's frame, from in front of them to
/// within reach. A bad gaze and a file that is not a demonstration set are refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn approach_record_saves_a_teleoperated_drive_as_a_demonstration() {
    use socrates_proto::{Keys, RobotState, Service};
    use socrates_runtime::Node;
    use std::io::Write;
    let port = socrates_tests::free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let mut fleet = Fleet(Vec::new());
    let robot = [
        "robot",
        "--map",
        "maps/house",
        "--robot",
        "cli-record",
        "--start",
        "8,6.75,0",
        "--mode",
        "peer",
        "--listen",
        listen.as_str(),
    ];
    fleet.spawn("robot", &robot.map(str::to_owned), &[]);
    let session = socrates_tests::peer_args(None, Some(port)).open_session().await.unwrap();
    let keys = Keys::new("cli-record").unwrap();
    let node = Node::new(session, keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, Duration::from_secs(30)).await.unwrap();
    let state = node.latest::<RobotState>(keys.robot_state()).await.unwrap();

    let out = tempfile::tempdir().unwrap();
    let demos = out.path().join("recorded.json");
    let record = |extra: &[&str]| -> Vec<String> {
        let person = ["approach", "record", "--person", "10.5,6.75,3.14159", "--demonstrator", "tester", "--out"];
        let mut args: Vec<String> = person.iter().map(|s| (*s).to_owned()).collect();
        args.push(demos.display().to_string());
        args.extend(extra.iter().map(|s| (*s).to_owned()));
        args.extend(["--robot", "cli-record", "--mode", "peer", "--connect", listen.as_str()].map(str::to_owned));
        args
    };
    let (mut keys_typed, printed) = fleet.spawn_piped("record", &record(&["--gaze", "1", "--teleop"]));
    let printed = std::thread::spawn(move || std::io::read_to_string(printed).unwrap());
    keys_typed.write_all(b"www\n").unwrap();
    keys_typed.flush().unwrap();
    socrates_tests::within(Duration::from_secs(60), "the robot driven close to the person", async {
        while !state.get().is_some_and(|s| (s.msg.pose.x - 10.5).hypot(s.msg.pose.y - 6.75) < 0.6) {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    keys_typed.write_all(b"x\n").unwrap();
    keys_typed.flush().unwrap();
    let (_, mut recorder) = fleet.0.pop().unwrap();
    let status = socrates_tests::within(Duration::from_secs(20), "the recording ending by itself", async {
        loop {
            if let Some(status) = recorder.try_wait().unwrap() {
                break status;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    let printed = printed.join().unwrap();
    assert!(status.success(), "{status}: {printed}");
    assert!(printed.contains("saved rec-00 (") && !printed.contains("ended early"), "{printed}");

    let set = socrates_approach::DemoSet::load(&demos).unwrap();
    assert!(!set.synthetic);
    assert_eq!(set.demonstrations.len(), 1);
    let d = &set.demonstrations[0];
    assert_eq!((d.id.as_str(), d.demonstrator.as_str(), d.gaze), ("rec-00", "tester", 1));
    let (first, last) = (d.states.first().unwrap(), d.states.last().unwrap());
    // In the person's frame (x ahead of them): from about 2.5 m in front to within reach.
    assert!(first.x > 2.0 && first.y.abs() < 0.2, "{first:?}");
    assert!(last.x.hypot(last.y) < 0.7 && last.x > 0.0, "{last:?}");
    assert!(d.states.iter().any(|s| s.v > 0.3), "never faster than 0.3 m/s: {:?}", d.states);

    // Refused without touching the file.
    let before = std::fs::read(&demos).unwrap();
    let run = |args: Vec<String>| {
        let o = Command::new(env!("CARGO_BIN_EXE_socrates")).current_dir(repo()).args(args).output().unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let bad_gaze = record(&["--gaze", "2"]);
    let said = tokio::task::spawn_blocking(move || run(bad_gaze)).await.unwrap();
    assert!(said.contains("--gaze is 0 (not looking) or 1 (looking), not 2"), "{said}");
    assert_eq!(std::fs::read(&demos).unwrap(), before);
    let not_demos = out.path().join("notes.json");
    std::fs::write(&not_demos, "{\"hello\": 1}").unwrap();
    let mut args = ["approach", "record", "--person", "10.5,6.75,0", "--gaze", "0", "--out"]
        .iter()
        .map(|s| (*s).to_owned())
        .collect::<Vec<_>>();
    args.push(not_demos.display().to_string());
    args.extend(["--robot", "cli-record", "--mode", "peer", "--connect", listen.as_str()].map(str::to_owned));
    let said = tokio::task::spawn_blocking(move || run(args)).await.unwrap();
    assert!(said.contains("appending to"), "{said}");
    assert_eq!(std::fs::read_to_string(&not_demos).unwrap(), "{\"hello\": 1}");
    tokio::task::spawn_blocking(move || fleet.stop()).await.unwrap();
}
