//! End to end in a real browser: headless Chromium (driven through chromedriver, WebDriver)
//! logs in to the console, starts a mission in the simulator with the mouse and keyboard,
//! answers "is this the person?" from what the page shows, sees the mission succeed, and saves
//! a screenshot.
//!
//! Needs Debian's `chromium` and `chromium-driver` (`.ci/run` installs them). Without a
//! chromedriver the test says so and passes, unless `SOCRATES_REQUIRE_BROWSER=1` (set by CI),
//! when it fails.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::json;
use socrates_console::ConsoleConfig;
use socrates_map::AnnotatedMap;
use socrates_proto::{Keys, Pose2D};
use socrates_robot::RobotConfig;
use socrates_runtime::CancellationToken;
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::SimOracle;
use socrates_sim::{SimConfig, SimRobot};
use socrates_tests::{free_port, session_pair, within};

const PASSWORD: &str = "console-e2e-password";

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps")
}

fn chromedriver() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SOCRATES_CHROMEDRIVER") {
        return Some(PathBuf::from(p));
    }
    std::env::var_os("PATH")
        .map(|paths| std::env::split_paths(&paths).map(|d| d.join("chromedriver")).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .chain([PathBuf::from("/usr/bin/chromedriver")])
        .find(|p| p.is_file())
}

/// Kills the driver (and with it the browser) however the test ends.
struct Driver(Child);
impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

async fn browser(driver: &Path) -> (Driver, Client) {
    let port = free_port();
    let child = Command::new(driver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {}: {e}", driver.display()));
    let driver = Driver(child);
    let mut caps = serde_json::Map::new();
    let mut options = json!({
        "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1500,1250"]
    });
    if let Some(bin) = std::env::var_os("SOCRATES_CHROMIUM").map(PathBuf::from).or_else(|| {
        let p = PathBuf::from("/usr/bin/chromium");
        p.is_file().then_some(p)
    }) {
        options["binary"] = json!(bin.display().to_string());
    }
    caps.insert("goog:chromeOptions".into(), options);
    let client = within(Duration::from_secs(60), "chromedriver session", async {
        loop {
            let connector = hyper_util::client::legacy::connect::HttpConnector::new();
            match ClientBuilder::new(connector)
                .capabilities(caps.clone())
                .connect(&format!("http://127.0.0.1:{port}"))
                .await
            {
                Ok(c) => return c,
                Err(e) => {
                    tracing::debug!("chromedriver not ready: {e}");
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
            }
        }
    })
    .await;
    (driver, client)
}

/// The candidate's position as the card prints it: "q-3 at (4.1, 2.3)".
fn shown_position(line: &str) -> Option<(f64, f64)> {
    let inside = line.split_once(" at (")?.1.strip_suffix(')')?;
    let (x, y) = inside.split_once(", ")?;
    Some((x.trim().parse().ok()?, y.trim().parse().ok()?))
}

async fn text_of(c: &Client, id: &str) -> String {
    c.find(Locator::Id(id)).await.unwrap().text().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_operator_runs_a_mission_from_the_browser() {
    socrates_tests::init_tracing();
    let Some(driver_path) = chromedriver() else {
        assert!(
            std::env::var_os("SOCRATES_REQUIRE_BROWSER").is_none(),
            "SOCRATES_REQUIRE_BROWSER is set but no chromedriver was found (apt install chromium chromium-driver)"
        );
        eprintln!("SKIPPED: no chromedriver (apt install chromium chromium-driver to run this test)");
        return;
    };

    // The system: simulated robot in the house's kitchen, 2.8 m from the mom; sim-oracle
    // perception without misreads; the search; the console. No sim operator: the browser answers.
    let (a, b) = session_pair().await;
    let keys = Keys::new("console-e2e").unwrap();
    let stop = CancellationToken::new();
    let mut sim = SimConfig::new(maps().join("house"));
    sim.start = Some(Pose2D::new(3.5, 2.5, -1.5));
    let robot = tokio::spawn(socrates_robot::run(
        a.clone(),
        keys.clone(),
        SimRobot::new(&sim).unwrap(),
        RobotConfig::default(),
        stop.clone(),
    ));
    let oracle = Arc::new(SimOracle { noise: socrates_sim::OracleNoise { confusion: 0.0, ..Default::default() } });
    let perception = tokio::spawn(socrates_perception::service::run(a.clone(), keys.clone(), oracle, stop.clone()));
    let search = tokio::spawn(socrates_search::service::run(
        a.clone(),
        keys.clone(),
        SearchServiceConfig::new(maps()),
        PriorEngine::default(),
        stop.clone(),
    ));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}/", listener.local_addr().unwrap());
    let mut cfg = ConsoleConfig::new(socrates_console::hash_password(PASSWORD).unwrap(), maps());
    cfg.default_map = Some("house".into());
    let console = tokio::spawn(socrates_console::run(listener, b.clone(), keys.clone(), cfg, stop.clone()));

    let house = AnnotatedMap::load(maps().join("house")).unwrap();
    let mom = house.scenario.person("mom").unwrap().clone();
    let (driver, c) = browser(&driver_path).await;
    let result = async {
        c.goto(&url).await?;
        // Log in.
        c.wait().for_element(Locator::Css("#login-view:not(.hidden) #login-password")).await?;
        c.find(Locator::Id("login-user")).await?.send_keys("e2e").await?;
        c.find(Locator::Id("login-password")).await?.send_keys(PASSWORD).await?;
        c.find(Locator::Id("login-submit")).await?.click().await?;
        c.wait().for_element(Locator::Css("#main-view:not(.hidden)")).await?;
        c.wait().for_element(Locator::Css("#health .chip.ok[data-service='search']")).await?;
        assert_eq!(text_of(&c, "who").await, "e2e");

        // Start a mission: describe the person and where they may be.
        c.find(Locator::Id("mission-appearance")).await?.send_keys(&mom.appearance).await?;
        c.find(Locator::Id("mission-clue")).await?.send_keys(&mom.clue).await?;
        c.find(Locator::Css("#mission-approach option[value='baseline']")).await?.click().await?;
        c.find(Locator::Id("mission-start")).await?.click().await?;

        // Answer every question from what the page shows (where the candidate stands), until
        // the mission ends.
        let (mut answered, mut yes) = (Vec::new(), 0);
        let deadline = Instant::now() + Duration::from_secs(150);
        let phase = loop {
            assert!(Instant::now() < deadline, "the mission did not end; answered {answered:?}");
            let phase = text_of(&c, "mission-phase").await;
            if ["Succeeded", "Failed", "Cancelled"].iter().any(|p| phase.starts_with(p)) {
                break phase;
            }
            let card = c.find(Locator::Id("question")).await?;
            let id = card.attr("data-question-id").await?.unwrap_or_default();
            if card.is_displayed().await? && !id.is_empty() && !answered.contains(&id) {
                // What the operator sees: the crop, the description, and where the candidate stands.
                let crop_loaded = within(Duration::from_secs(10), "the question's crop", async {
                    loop {
                        let loaded = c
                            .execute("const i = document.getElementById('question-crop'); return i.complete && i.naturalWidth > 0;", vec![])
                            .await
                            .unwrap();
                        if loaded.as_bool() == Some(true) {
                            return true;
                        }
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                })
                .await;
                assert!(crop_loaded);
                let looking_for = text_of(&c, "question-appearance").await;
                assert!(looking_for.contains(&mom.appearance), "the card shows {looking_for:?}");
                let line = text_of(&c, "question-line").await;
                let (x, y) = shown_position(&line).unwrap_or_else(|| panic!("no position on the card: {line:?}"));
                let is_mom = (x - mom.pose().x).hypot(y - mom.pose().y) < 1.5;
                c.find(Locator::Id(if is_mom { "answer-yes" } else { "answer-no" })).await?.click().await?;
                tracing::info!(%id, is_mom, %line, "answered in the browser");
                yes += usize::from(is_mom);
                answered.push(id);
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        };
        assert_eq!(phase, "Succeeded", "answered {answered:?}");
        assert_eq!(yes, 1, "answered {answered:?}");
        // The timeline shows the answer; the map was drawn.
        c.wait().for_element(Locator::Css("#timeline li[data-kind='operator_answer']")).await?;
        let line = text_of(&c, "timeline").await;
        assert!(line.contains("console (e2e): yes"), "{line}");
        let drawn = c
            .execute(
                "const g = document.getElementById('map').getContext('2d'); const d = g.getImageData(0, 0, 200, 200).data; let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] !== d[0]) n++; return n;",
                vec![],
            )
            .await?;
        assert!(drawn.as_u64().unwrap_or(0) > 100, "the map canvas looks empty: {drawn}");
        let png = c.screenshot().await?;
        let out = std::env::var_os("SOCRATES_SCREENSHOT")
            .map(PathBuf::from)
            .unwrap_or_else(|| Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-e2e.png"));
        if let Some(dir) = out.parent() {
            std::fs::create_dir_all(dir).unwrap();
        }
        std::fs::write(&out, &png).unwrap();
        eprintln!("screenshot -> {}", out.display());
        assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000);

        // The STOP button reaches the robot.
        c.find(Locator::Id("estop")).await?.click().await?;
        c.wait().for_element(Locator::XPath("//button[@id='estop' and text()='STOPPED']")).await?;
        Ok::<_, fantoccini::error::CmdError>(())
    }
    .await;
    let _ = c.close().await;
    drop(driver);
    result.unwrap();

    stop.cancel();
    within(Duration::from_secs(10), "console shutdown", console).await.unwrap().unwrap();
    within(Duration::from_secs(10), "search shutdown", search).await.unwrap().unwrap();
    within(Duration::from_secs(10), "perception shutdown", perception).await.unwrap().unwrap();
    within(Duration::from_secs(10), "robot shutdown", robot).await.unwrap().unwrap();
}
