//! The console's HTTP API over a real socket, talking to real Zenoh sessions: nothing about
//! the mission is readable without a session; writes need the CSRF token and a same origin;
//! the E-stop reaches the simulated robot with no mission service running; bad mission starts
//! are refused with reasons; live updates arrive as server-sent events; and when two pages
//! (or two console servers) answer the same question, exactly one answer counts. The page's
//! mission buttons pause, resume and cancel a real search service's mission.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use reqwest::{header, StatusCode};
use serde_json::{json, Value};
use socrates_proto::EventKind;
use socrates_proto::{
    CommandSource, Image, ImageEncoding, Keys, MissionEvent, OperatorAnswer, OperatorQuestion, Pose2D, RobotState,
    Service, Severity, Twist2D, VelocityCommand,
};
use socrates_robot::RobotConfig;
use socrates_runtime::{CancellationToken, Node};
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::console::{http, login, spawn_console, Page, PASSWORD};
use socrates_tests::{session_pair, within};
use zenoh::query::QueryTarget;

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps")
}

/// A console on a free loopback port; returns its base URL and task.
fn house_robot() -> SimRobot {
    let mut cfg = SimConfig::new(maps().join("house"));
    cfg.start = Some(Pose2D::new(3.5, 2.5, -1.5));
    SimRobot::new(&cfg).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_session_nothing_is_readable_and_foreign_writes_are_refused() {
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("console-api").unwrap();
    let stop = CancellationToken::new();
    let robot =
        tokio::spawn(socrates_robot::run(b.clone(), keys.clone(), house_robot(), RobotConfig::default(), stop.clone()));
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    let (url, console) = spawn_console(&a, &keys, &hash, &stop).await;
    let http = http();

    // The page itself is public and holds no mission data; it runs only its own script.
    let res = http.get(format!("{url}/")).send().await.unwrap();
    assert_eq!(res.status(), StatusCode::OK);
    let csp = res.headers().get(header::CONTENT_SECURITY_POLICY).unwrap().to_str().unwrap().to_owned();
    assert!(csp.contains("script-src 'self'") && csp.contains("frame-ancestors 'none'"), "{csp}");
    assert!(res.text().await.unwrap().contains("socrates console"));

    // No session: every API route is refused, reads and writes alike.
    for path in ["/api/state", "/api/events", "/api/maps", "/api/maps/house", "/api/camera.jpg", "/api/session"] {
        let res = http.get(format!("{url}{path}")).send().await.unwrap();
        assert_eq!(res.status(), StatusCode::UNAUTHORIZED, "GET {path}");
    }
    for path in ["/api/robot/estop", "/api/robot/teleop", "/api/mission/start", "/api/questions/q1/answer"] {
        let res = http.post(format!("{url}{path}")).json(&json!({})).send().await.unwrap();
        assert_eq!(res.status(), StatusCode::UNAUTHORIZED, "POST {path}");
    }
    // A page on a domain rebound to this address (DNS rebinding) names its own host: refused,
    // the page and the login alike; an IP address or localhost is this console.
    let port = url.rsplit(':').next().unwrap();
    for path in ["/", "/api/login"] {
        let res =
            http.get(format!("{url}{path}")).header(header::HOST, format!("evil.example:{port}")).send().await.unwrap();
        assert_eq!(res.status(), StatusCode::MISDIRECTED_REQUEST, "GET {path} for evil.example");
        assert!(res.text().await.unwrap().contains("is not this console's"));
    }
    let res =
        http.get(format!("{url}/healthz")).header(header::HOST, format!("localhost:{port}")).send().await.unwrap();
    assert_eq!(res.status(), StatusCode::OK);
    // A forged cookie is no session.
    let res =
        http.get(format!("{url}/api/state")).header(header::COOKIE, "socrates_session=0000").send().await.unwrap();
    assert_eq!(res.status(), StatusCode::UNAUTHORIZED);

    // Wrong password; a login posted from a foreign page.
    let res = http.post(format!("{url}/api/login")).json(&json!({ "password": "guess" })).send().await.unwrap();
    assert_eq!(res.status(), StatusCode::UNAUTHORIZED);
    let res = http
        .post(format!("{url}/api/login"))
        .header(header::ORIGIN, "http://evil.example")
        .json(&json!({ "password": PASSWORD }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), StatusCode::FORBIDDEN);

    let page = login(&url, "ada").await;
    let state: Value = page.get("/api/state").await.json().await.unwrap();
    assert!(state.get("health").is_some(), "{state}");

    // With the cookie but without the token, or from a foreign origin: refused, robot untouched.
    let res = http
        .post(format!("{url}/api/robot/estop"))
        .header(header::COOKIE, &page.cookie)
        .json(&json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), StatusCode::FORBIDDEN);
    let res = http
        .post(format!("{url}/api/robot/estop"))
        .header(header::COOKIE, &page.cookie)
        .header("x-csrf-token", &page.csrf)
        .header(header::ORIGIN, "http://evil.example")
        .json(&json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), StatusCode::FORBIDDEN);
    // Same-origin pages send their Origin: accepted.
    let node = Node::new(b.clone(), keys.clone(), Service::Cli);
    let state = node.latest::<RobotState>(keys.robot_state()).await.unwrap();
    within(Duration::from_secs(10), "robot state", async {
        while state.get().is_none() {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    assert!(!state.get().unwrap().msg.estopped);

    // The E-stop needs no mission service: only the robot is running.
    let (status, body) = page.post("/api/robot/estop", json!({})).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(body["confirmed"], true, "{body}");
    assert!(state.get().unwrap().msg.estopped);
    let (status, body) = page.post("/api/robot/reset", json!({})).await;
    assert_eq!((status, body["confirmed"].as_bool()), (StatusCode::OK, Some(true)), "{body}");

    // Teleop speeds are clamped to the console's limits.
    let (status, body) = page.post("/api/robot/teleop", json!({ "vx": 5.0, "omega": -9.0 })).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(body["twist"]["vx"], 0.8);
    assert_eq!(body["twist"]["omega"], -1.2);
    let (status, _) = page.post("/api/robot/teleop", json!({ "vx": "fast" })).await;
    assert!(status.is_client_error(), "{status}");

    // Record a demonstration: drive forward by teleop, then stop and save.
    let (status, body) =
        page.post("/api/record/start", json!({ "person": { "x": 3.5, "y": 0.9, "theta": 1.57 }, "gaze": true })).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let (status, _) =
        page.post("/api/record/start", json!({ "person": { "x": 0, "y": 0, "theta": 0 }, "gaze": false })).await;
    assert_eq!(status, StatusCode::CONFLICT, "a second recording at once");
    let before = state.get().unwrap().msg.pose;
    for _ in 0..15 {
        let (status, body) = page.post("/api/robot/teleop", json!({ "vx": 0.5 })).await;
        assert_eq!(status, StatusCode::OK, "{body}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let moved = state.get().unwrap().msg.pose.distance(&before);
    assert!(moved > 0.3, "teleop moved the robot {moved:.2} m");
    let (status, body) = page.post("/api/record/stop", json!({})).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert!(body["states"].as_u64().unwrap() >= 2, "{body}");
    let saved = socrates_approach::demo::DemoSet::load(Path::new(body["file"].as_str().unwrap())).unwrap();
    let demo = saved.demonstrations.last().unwrap();
    assert_eq!(demo.demonstrator, "ada");
    let (status, _) = page.post("/api/record/stop", json!({})).await;
    assert_eq!(status, StatusCode::CONFLICT, "nothing to stop");

    // Navigation drives; teleop from the console outranks it at the robot's command mux (the
    // console no longer judges who may drive), and the console's state says who drives.
    let nav = node.publisher::<VelocityCommand>(keys.cmd_velocity()).await.unwrap();
    let creep = VelocityCommand::new(CommandSource::Navigation, Twist2D { vx: 0.05, vy: 0.0, omega: 0.0 }, 300);
    within(Duration::from_secs(10), "navigation drives", async {
        loop {
            nav.put(&creep).await.unwrap();
            if state.get().is_some_and(|s| s.msg.driver == Some(CommandSource::Navigation)) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    let refused_before = state.get().unwrap().msg.refused_commands;
    within(Duration::from_secs(10), "teleop takes the robot from navigation", async {
        loop {
            nav.put(&creep).await.unwrap();
            let (status, body) = page.post("/api/robot/teleop", json!({ "vx": 0.0 })).await;
            assert_eq!(status, StatusCode::OK, "teleop is never refused by the console: {body}");
            let s = state.get().unwrap().msg.clone();
            if s.driver == Some(CommandSource::Teleop) && s.refused_commands > refused_before {
                let shown: Value = page.get("/api/state").await.json().await.unwrap();
                if shown["robot"]["driver"] == "teleop" {
                    return;
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;

    // Mission starts: typed refusals.
    let start =
        |appearance: &str, map: &str| json!({ "appearance": appearance, "clue": "mom and cooking", "map": map });
    let (status, body) = page.post("/api/mission/start", start("blue shirt", "house")).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{body}");
    assert!(body["error"].as_str().unwrap().contains("search service is not running"), "{body}");
    let (status, body) = page.post("/api/mission/start", start("   ", "house")).await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "{body}");
    let (status, _) = page.post("/api/mission/start", start(&"x".repeat(10_000), "house")).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    for map in ["atlantis", "../house", "house/../../etc"] {
        let (status, body) = page.post("/api/mission/start", start("blue shirt", map)).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{map}: {body}");
    }

    // Maps: names, geometry, the occupancy image, and (the robot is the simulator) people.
    let m: Value = page.get("/api/maps").await.json().await.unwrap();
    assert_eq!(m["default"], "house");
    assert!(m["maps"].as_array().unwrap().iter().any(|n| n == "office"), "{m}");
    let house: Value = page.get("/api/maps/house").await.json().await.unwrap();
    assert_eq!(house["sim"], true);
    let areas = socrates_map::AnnotatedMap::load(maps().join("house")).unwrap().areas.len();
    assert_eq!(house["areas"].as_array().unwrap().len(), areas);
    assert!(house["people"].as_array().unwrap().iter().any(|p| p["id"] == "mom"), "{house}");
    let png = page.get("/api/maps/house/image.png").await.bytes().await.unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    assert_eq!(page.get("/api/maps/atlantis").await.status(), StatusCode::NOT_FOUND);
    // The camera frame comes through as JPEG.
    let jpeg = within(Duration::from_secs(10), "a camera frame", async {
        loop {
            let res = page.get("/api/camera.jpg").await;
            if res.status() == StatusCode::OK {
                return res.bytes().await.unwrap();
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    assert!(jpeg.starts_with(&[0xFF, 0xD8]));

    // Live updates: a snapshot first, then a mission event published on Zenoh.
    let mut sse = page.get("/api/events").await;
    assert_eq!(sse.status(), StatusCode::OK);
    let first = String::from_utf8(sse.chunk().await.unwrap().unwrap().to_vec()).unwrap();
    assert!(first.starts_with("data: {\"data\"") || first.contains("\"type\":\"snapshot\""), "{first}");
    let events = node.publisher::<MissionEvent>(keys.mission_events()).await.unwrap();
    let event = MissionEvent {
        mission_id: "m-sse".into(),
        severity: Severity::Info,
        kind: EventKind::AreaSelected,
        message: "kitchen (sse test)".into(),
        pose: None,
        person: None,
        stamp_ns: socrates_proto::now_ns(),
    };
    within(Duration::from_secs(10), "the event on the stream", async {
        loop {
            events.put(&event).await.unwrap();
            let chunk = tokio::time::timeout(Duration::from_millis(300), sse.chunk()).await;
            if let Ok(Ok(Some(c))) = chunk {
                if String::from_utf8_lossy(&c).contains("kitchen (sse test)") {
                    return;
                }
            }
        }
    })
    .await;

    // Logging out ends the session.
    let (status, _) = page.post("/api/logout", json!({})).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(page.get("/api/state").await.status(), StatusCode::UNAUTHORIZED);

    stop.cancel();
    within(Duration::from_secs(10), "console shutdown", console).await.unwrap().unwrap();
    within(Duration::from_secs(5), "robot shutdown", robot).await.unwrap().unwrap();
}

fn question(id: &str) -> OperatorQuestion {
    OperatorQuestion {
        question_id: id.into(),
        mission_id: "m-q".into(),
        appearance: "wearing a blue shirt with white hair".into(),
        crop: Image { encoding: ImageEncoding::Rgb8, width: 4, height: 8, data: vec![90; 4 * 8 * 3] },
        score: 0.74,
        evidence: vec![],
        candidate_pose: Some(Pose2D::new(2.0, 1.0, 0.0)),
    }
}

async fn pending(page: &Page) -> Vec<String> {
    let s: Value = page.get("/api/state").await.json().await.unwrap();
    s["questions"].as_array().unwrap().iter().map(|q| q["question_id"].as_str().unwrap().to_owned()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_consoles_answering_at_once_count_once() {
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("console-answers").unwrap();
    let stop = CancellationToken::new();
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    // Two console servers (two machines' consoles), and two pages open on the first.
    let (url1, c1) = spawn_console(&a, &keys, &hash, &stop).await;
    let (url2, c2) = spawn_console(&b, &keys, &hash, &stop).await;
    let (ada, bob) = (login(&url1, "ada").await, login(&url1, "bob").await);
    let cyd = login(&url2, "cyd").await;

    // The search's side: ask every operator, take the first answer.
    let asker = Node::new(a.clone(), keys.clone(), Service::Search);
    // The second console's queryable is declared on the other session: wait until both answer
    // (with an error: a garbage probe is refused, never shown as a question) before the question
    // goes out, or it would reach only the first.
    within(Duration::from_secs(10), "both consoles' operator queryables", async {
        loop {
            let replies = a
                .get(keys.svc_operator().key())
                .payload(vec![1u8, 2, 3])
                .target(QueryTarget::All)
                .timeout(Duration::from_secs(1))
                .await
                .unwrap();
            let mut n = 0;
            while let Ok(r) = replies.recv_async().await {
                assert!(r.result().is_err(), "a garbage probe got a value");
                n += 1;
            }
            if n >= 2 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    let ask = {
        let asker = asker.clone();
        let keys = keys.clone();
        tokio::spawn(async move {
            asker
                .query_with_target::<OperatorQuestion, OperatorAnswer>(
                    keys.svc_operator(),
                    &question("m-q-q1"),
                    Duration::from_secs(20),
                    QueryTarget::All,
                )
                .await
        })
    };
    within(Duration::from_secs(10), "the question on both consoles", async {
        while pending(&ada).await.is_empty() || pending(&cyd).await.is_empty() {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    let crop = ada.get("/api/questions/m-q-q1/crop.png").await.bytes().await.unwrap();
    assert!(crop.starts_with(b"\x89PNG"));

    // Two pages of one console answer at the same moment, differently.
    let (r1, r2) = tokio::join!(
        ada.post("/api/questions/m-q-q1/answer", json!({ "is_target": true })),
        bob.post("/api/questions/m-q-q1/answer", json!({ "is_target": false })),
    );
    let statuses = [r1.0, r2.0];
    assert_eq!(statuses.iter().filter(|s| **s == StatusCode::OK).count(), 1, "{r1:?} {r2:?}");
    assert_eq!(statuses.iter().filter(|s| **s == StatusCode::CONFLICT).count(), 1, "{r1:?} {r2:?}");
    let winner_said_yes = r1.0 == StatusCode::OK;
    let loser = if winner_said_yes { &r2.1 } else { &r1.1 };
    assert!(loser["error"].as_str().unwrap().contains("already answered"), "{loser}");

    // The asker got exactly that answer, from that page.
    let got = within(Duration::from_secs(10), "the answer", ask).await.unwrap().unwrap();
    assert_eq!(got.msg.is_target, winner_said_yes);
    assert_eq!(got.msg.operator, if winner_said_yes { "console (ada)" } else { "console (bob)" });
    assert!(pending(&ada).await.is_empty());

    // The other console learns from the search's event that the question is settled: it stops
    // asking, and a late answer there does not count.
    let events = asker.publisher::<MissionEvent>(keys.mission_events()).await.unwrap();
    within(Duration::from_secs(10), "the second console withdrawing", async {
        while !pending(&cyd).await.is_empty() {
            events
                .put(&MissionEvent {
                    mission_id: "m-q".into(),
                    severity: Severity::Info,
                    kind: EventKind::OperatorAnswer,
                    message: "console (ada): yes".into(),
                    pose: None,
                    person: None,
                    stamp_ns: socrates_proto::now_ns(),
                })
                .await
                .unwrap();
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    let (status, body) = cyd.post("/api/questions/m-q-q1/answer", json!({ "is_target": false })).await;
    assert_eq!(status, StatusCode::CONFLICT, "{body}");
    assert!(body["error"].as_str().unwrap().contains("answered elsewhere"), "{body}");

    // An unknown question is not found; an answer without the token is refused.
    let (status, _) = ada.post("/api/questions/nope/answer", json!({ "is_target": true })).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let forged = Page { csrf: "0".repeat(64), ..ada.clone() };
    let (status, _) = forged.post("/api/questions/m-q-q1/answer", json!({ "is_target": true })).await;
    assert_eq!(status, StatusCode::FORBIDDEN);

    stop.cancel();
    for c in [c1, c2] {
        within(Duration::from_secs(10), "console shutdown", c).await.unwrap().unwrap();
    }
}

/// The mission buttons against the real search service. No perception service runs, so the
/// mission waits for it and the robot stays put: the phases the page shows come from the
/// commands alone.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_pauses_resumes_and_cancels_a_mission_of_the_search_service() {
    socrates_tests::init_tracing();
    let (a, b) = session_pair().await;
    let keys = Keys::new("console-mission").unwrap();
    let stop = CancellationToken::new();
    let robot =
        tokio::spawn(socrates_robot::run(b.clone(), keys.clone(), house_robot(), RobotConfig::default(), stop.clone()));
    let search = tokio::spawn(socrates_search::service::run(
        b.clone(),
        keys.clone(),
        socrates_search::service::SearchServiceConfig::new(maps()),
        socrates_search::service::PriorEngine::default(),
        stop.clone(),
    ));
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    let (url, console) = spawn_console(&a, &keys, &hash, &stop).await;
    let page = login(&url, "ada").await;
    // Nothing to pause yet.
    let (status, body) = page.post("/api/mission/pause", json!({})).await;
    assert_eq!(status, StatusCode::CONFLICT, "{body}");

    let start =
        json!({ "appearance": "wearing a blue shirt with white hair", "clue": "mom and cooking", "map": "house" });
    let id = within(Duration::from_secs(20), "the search service taking the mission", async {
        loop {
            let (status, body) = page.post("/api/mission/start", start.clone()).await;
            if status == StatusCode::OK {
                break body["mission_id"].as_str().unwrap().to_owned();
            }
            // Until the search's liveliness reaches the console: "not running".
            assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{body}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    // Resumed shows as any running phase: neither paused nor ended.
    let shows = |action: &str, phase: &str| match action {
        "pause" => phase.contains("Paused"),
        "resume" => !["Paused", "Succeeded", "Failed", "Cancelled"].iter().any(|p| phase.contains(p)),
        _ => phase.contains("Cancelled"),
    };
    let phase = |action: &'static str| {
        let page = page.clone();
        let id = id.clone();
        async move {
            within(Duration::from_secs(20), action, async {
                loop {
                    let state: Value = page.get("/api/state").await.json().await.unwrap();
                    let m = &state["mission"];
                    if m["mission_id"] == json!(id) && shows(action, &m["phase"].to_string()) {
                        break;
                    }
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            })
            .await
        }
    };
    for action in ["pause", "resume", "cancel"] {
        let (status, body) = page.post(&format!("/api/mission/{action}"), json!({})).await;
        assert_eq!(status, StatusCode::OK, "{action}: {body}");
        assert_eq!(body["mission_id"], json!(id), "{body}");
        phase(action).await;
    }
    // The search refuses what no longer applies, and the page says why; an unknown button is
    // no route.
    let (status, body) = page.post("/api/mission/resume", json!({})).await;
    assert_eq!(status, StatusCode::CONFLICT, "{body}");
    let (status, _) = page.post("/api/mission/explode", json!({})).await;
    assert_eq!(status, StatusCode::NOT_FOUND);

    stop.cancel();
    within(Duration::from_secs(10), "console shutdown", console).await.unwrap().unwrap();
    within(Duration::from_secs(5), "search shutdown", search).await.unwrap().unwrap();
    within(Duration::from_secs(5), "robot shutdown", robot).await.unwrap().unwrap();
}

fn rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .unwrap()
        .trim()
        .trim_end_matches(" kB")
        .trim()
        .parse()
        .unwrap();
    kb / 1024.0
}

/// 60 wrong passwords at once from one address (the attack that got 60 × 401 and took a console
/// to 1.2 GB): each attempt counts before its verification, so at most 5 are verified and the
/// rest are refused at once (429 locked out, or 503 busy, both with Retry-After), and memory
/// stays bounded. The lockout is that address's: the operator at another address logs in.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parallel_wrong_logins_are_counted_first_and_lock_out_only_their_address() {
    let (a, _b) = session_pair().await;
    let keys = Keys::new("console-logins").unwrap();
    let stop = CancellationToken::new();
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    let (url, console) = spawn_console(&a, &keys, &hash, &stop).await;
    let attacker = http();
    let before = rss_mib();
    let guesses = (0..60).map(|k| {
        let (http, url) = (attacker.clone(), url.clone());
        tokio::spawn(async move {
            let res = http
                .post(format!("{url}/api/login"))
                .json(&json!({ "password": format!("guess {k}") }))
                .send()
                .await
                .unwrap();
            (res.status(), res.headers().get(header::RETRY_AFTER).is_some())
        })
    });
    let mut answers = Vec::new();
    for g in guesses.collect::<Vec<_>>() {
        answers.push(g.await.unwrap());
    }
    let grown = rss_mib() - before;
    let count = |s: StatusCode| answers.iter().filter(|(status, _)| *status == s).count();
    let (wrong, locked, busy) =
        (count(StatusCode::UNAUTHORIZED), count(StatusCode::TOO_MANY_REQUESTS), count(StatusCode::SERVICE_UNAVAILABLE));
    eprintln!("60 parallel guesses: {wrong} × 401, {locked} × 429, {busy} × 503; memory grew {grown:.0} MiB");
    assert!((1..=5).contains(&wrong), "{answers:?}");
    assert_eq!(wrong + locked + busy, 60, "{answers:?}");
    assert!(
        answers.iter().filter(|(s, _)| *s != StatusCode::UNAUTHORIZED).all(|(_, retry)| *retry),
        "a refusal without Retry-After"
    );
    assert!(grown < 150.0, "memory grew {grown:.0} MiB");
    // Make sure the lockout has landed (the last verifications may still have been running).
    for _ in 0..5 {
        let _ = attacker.post(format!("{url}/api/login")).json(&json!({ "password": "again" })).send().await.unwrap();
    }
    let res = attacker.post(format!("{url}/api/login")).json(&json!({ "password": PASSWORD })).send().await.unwrap();
    assert_eq!(
        res.status(),
        StatusCode::TOO_MANY_REQUESTS,
        "the guessing address is locked out, right password or not"
    );
    // The operator's machine is another address (127.0.0.2 reaches the same loopback socket).
    socrates_runtime::install_crypto_provider();
    let operator = reqwest::Client::builder().local_address(std::net::IpAddr::from([127, 0, 0, 2])).build().unwrap();
    let res = operator
        .post(format!("{url}/api/login"))
        .json(&json!({ "password": PASSWORD, "user": "ada" }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), StatusCode::OK, "the operator was locked out by someone else's guesses");
    stop.cancel();
    console.await.unwrap().unwrap();
}

/// Any peer can send questions (13.7 MB crops kept 10 min took a console to 813 MB). A flood of
/// 24 questions with 1500 × 1500 crops: the console keeps 16, drops the 8 oldest with an error
/// reply their askers get at once, reports the count, and keeps each crop as a small PNG (the
/// waiting question itself keeps neither its pixels nor its wire bytes).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_questions_is_bounded_in_number_and_memory() {
    let (a, b) = session_pair().await;
    let keys = Keys::new("console-flood").unwrap();
    let stop = CancellationToken::new();
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    let (url, console) = spawn_console(&a, &keys, &hash, &stop).await;
    let page = login(&url, "ada").await;
    let asker = Node::new(b.clone(), keys.clone(), Service::Search);
    let before = rss_mib();
    let mut asked = Vec::new();
    for k in 0..24 {
        let mut q = question(&format!("flood-{k:02}"));
        q.crop = Image {
            encoding: ImageEncoding::Rgb8,
            width: 1500,
            height: 1500,
            data: vec![(k * 10) as u8; 1500 * 1500 * 3],
        };
        let (node, key) = (asker.clone(), keys.svc_operator());
        asked.push(tokio::spawn(async move {
            node.query::<OperatorQuestion, OperatorAnswer>(key, &q, Duration::from_secs(60)).await
        }));
        // In order, so "oldest" is well defined.
        within(Duration::from_secs(10), "the question reaching the console", async {
            while !pending(&page).await.contains(&format!("flood-{k:02}")) {
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        })
        .await;
    }
    let grown = rss_mib() - before;
    let now_pending = pending(&page).await;
    assert_eq!(now_pending.len(), 16, "{now_pending:?}");
    assert_eq!(now_pending[0], "flood-08");
    let state: Value = page.get("/api/state").await.json().await.unwrap();
    assert_eq!(state["questions_dropped"], 8);
    for (k, task) in asked.drain(..8).enumerate() {
        let reply = within(Duration::from_secs(5), "the dropped question's reply", task).await.unwrap();
        assert!(
            matches!(&reply, Err(socrates_runtime::QueryError::Remote(why)) if why.contains("withdrawn")),
            "flood-{k:02}: {reply:?}"
        );
    }
    let crop = page
        .http
        .get(format!("{url}/api/questions/flood-20/crop.png"))
        .header(header::COOKIE, &page.cookie)
        .send()
        .await
        .unwrap();
    let png = crop.bytes().await.unwrap();
    // The PNG header's IHDR: width and height, big-endian, at bytes 16..24.
    assert!(png.starts_with(b"\x89PNG"));
    let side = |at: usize| u32::from_be_bytes([png[at], png[at + 1], png[at + 2], png[at + 3]]);
    assert_eq!((side(16), side(20)), (480, 480));
    // Reported, not asserted: this process is the asker too, and it holds its 16 waiting
    // questions' pixels (108 MB) itself.
    eprintln!("24 questions of 6.75 MB: 16 pending, 8 dropped; this process (asker and console) grew {grown:.0} MiB");
    stop.cancel();
    console.await.unwrap().unwrap();
}

/// Reads until the server closes the connection; how long that took.
async fn closed_within(stream: &mut tokio::net::TcpStream, limit: Duration) -> Option<Duration> {
    use tokio::io::AsyncReadExt;
    let started = std::time::Instant::now();
    let mut buf = [0u8; 4096];
    loop {
        match tokio::time::timeout_at((started + limit).into(), stream.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0) | Err(_)) => return Some(started.elapsed()),
            Ok(Ok(_)) => {}
        }
    }
}

/// Slow clients cannot hold the console (one byte every 5 s kept 40 connections open past
/// 70 s): headers not done within the header timeout close the connection, a body that does
/// not arrive within the request timeout is answered 408, and beyond the connection limit new
/// connections are closed at once, until the slow ones are cut off. Limits shortened here (1 s
/// headers, 2 s requests, 8 connections; the defaults are 10 s, 30 s, 512).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_clients_are_cut_off_and_connections_are_limited() {
    use tokio::io::AsyncWriteExt;
    let (a, _b) = session_pair().await;
    let keys = Keys::new("console-slow").unwrap();
    let stop = CancellationToken::new();
    let hash = socrates_console::hash_password(PASSWORD).unwrap();
    let (url, console) = socrates_tests::console::spawn_console_with(&a, &keys, &hash, &stop, |cfg| {
        cfg.http = socrates_console::serve::HttpLimits {
            header_timeout: Duration::from_secs(1),
            request_timeout: Duration::from_secs(2),
            max_connections: 8,
        };
    })
    .await;
    let addr = url.trim_start_matches("http://").to_owned();

    // Eight slow-loris clients: a request line, then a header byte every 300 ms.
    let mut slow = Vec::new();
    for _ in 0..8 {
        let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
        s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ").await.unwrap();
        slow.push(s);
    }
    // All eight slots are taken: a ninth connection is closed at once, unanswered.
    let mut ninth = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let _ = ninth.write_all(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").await;
    let shut = closed_within(&mut ninth, Duration::from_millis(800)).await;
    assert!(shut.is_some(), "a connection beyond the limit was kept open");
    // Dripping bytes does not keep them: each is closed about a second after it opened.
    let started = std::time::Instant::now();
    for s in &mut slow {
        let mut cut = None;
        for _ in 0..20 {
            if s.write_all(b"x").await.is_err() {
                cut = Some(started.elapsed());
                break;
            }
            if let Some(t) = closed_within(s, Duration::from_millis(300)).await {
                cut = Some(t);
                break;
            }
        }
        assert!(cut.is_some(), "a slow client was still connected 6 s later");
    }
    assert!(started.elapsed() < Duration::from_secs(4), "slow clients cut off after {:?}", started.elapsed());
    // Slots are free again: the console answers.
    let res = http().get(format!("{url}/healthz")).send().await.unwrap();
    assert_eq!(res.status(), StatusCode::OK);
    // A body announced and never sent: 408 once the request timeout runs out.
    let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
    s.write_all(b"POST /api/login HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"pass").await.unwrap();
    let sent = std::time::Instant::now();
    let mut reply = Vec::new();
    use tokio::io::AsyncReadExt;
    let _ = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut reply)).await;
    let reply = String::from_utf8_lossy(&reply);
    assert!(reply.starts_with("HTTP/1.1 408"), "{reply}");
    assert!(
        sent.elapsed() >= Duration::from_millis(1900) && sent.elapsed() < Duration::from_secs(4),
        "{:?}",
        sent.elapsed()
    );
    stop.cancel();
    console.await.unwrap().unwrap();
}
