//! The operator console: an HTTP server that is a Zenoh client.
//!
//! One page (compiled into the binary) shows the map with the search prior, the robot, its plan
//! and the candidates; the camera with person boxes; the mission's timeline; service health; and
//! the question "is this the person?" with Yes / No. It starts, pauses, resumes and cancels
//! missions, drives the robot from the keyboard (recording demonstrations for the approach), and
//! has an E-stop that talks to the robot directly, so it works when every mission service is
//! down. Live updates travel as server-sent events.
//!
//! Access: one operator password, stored as an Argon2id hash; a session cookie
//! (`HttpOnly; SameSite=Strict`); a CSRF token on every state-changing request plus an `Origin`
//! check; nothing about the mission is readable without a session. See `docs/console.md`.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{
    CameraFrame, Keys, MissionEvent, MissionStatus, OperatorAnswer, OperatorQuestion, PerceptionInput, PerceptionReply,
    PerceptionRequest, RobotState, Service, ServiceHealth,
};
use socrates_runtime::{CancellationToken, Node, RuntimeError};

mod api;
pub mod auth;
pub mod hub;
pub mod images;
pub mod serve;

pub use auth::{hash_password, random_password, Auth};
pub use hub::Hub;

/// How the console behaves.
#[derive(Debug, Clone)]
pub struct ConsoleConfig {
    /// Argon2 PHC string of the operator password.
    pub password_hash: String,
    /// Folder of map folders (what missions may name).
    pub maps_dir: PathBuf,
    /// Map preselected on the page.
    pub default_map: Option<String>,
    /// A session ends this long after its last request.
    pub session_ttl: Duration,
    /// Mark the cookie `Secure` (the console is served over HTTPS by a proxy).
    pub secure_cookie: bool,
    /// A question no one answers is given up after this long (the search's own timeout is
    /// usually shorter).
    pub question_timeout: Duration,
    /// How often the console asks perception for the person boxes of the latest frame
    /// (zero: never).
    pub detect_period: Duration,
    /// Demonstrations recorded from the page are appended here.
    pub demos_out: PathBuf,
    /// Teleop speed limits: m/s, rad/s.
    pub max_speed: f64,
    pub max_turn: f64,
    /// Host names (with or without a port) the console answers to besides IP addresses and
    /// `localhost`: the names of a `--public-url` behind a proxy. Any other `Host` header is
    /// refused, so a page on a domain rebound to this address (DNS rebinding) gets nothing.
    pub public_hosts: Vec<String>,
    /// Header and request timeouts, and the connection limit.
    pub http: serve::HttpLimits,
}

impl ConsoleConfig {
    pub fn new(password_hash: String, maps_dir: PathBuf) -> Self {
        Self {
            password_hash,
            maps_dir,
            default_map: None,
            session_ttl: Duration::from_secs(12 * 3600),
            secure_cookie: false,
            question_timeout: Duration::from_secs(600),
            detect_period: Duration::from_millis(500),
            demos_out: PathBuf::from("out/recorded-demonstrations.json"),
            max_speed: 0.8,
            max_turn: 1.2,
            public_hosts: Vec::new(),
            http: serve::HttpLimits::default(),
        }
    }
}

/// Why the console could not run.
#[derive(Debug, thiserror::Error)]
pub enum ConsoleError {
    #[error("console configuration")]
    Auth(#[from] auth::AuthError),
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("HTTP server: {0}")]
    Io(#[from] std::io::Error),
}

/// Serves the console on `listener` until `shutdown`.
pub async fn run(
    listener: tokio::net::TcpListener,
    session: zenoh::Session,
    keys: Keys,
    cfg: ConsoleConfig,
    shutdown: CancellationToken,
) -> Result<(), ConsoleError> {
    let auth = Auth::new(&cfg.password_hash, cfg.session_ttl)?;
    let limits = cfg.http;
    let node = Node::new(session, keys.clone(), Service::Console);
    let hub = Arc::new(Hub::new());
    let mut lifecycle = node.start_service(shutdown.clone()).await?;
    let bridge = spawn_bridge(&node, &keys, &hub, &cfg, &shutdown).await?;
    let app = api::App::new(node.clone(), keys, hub, auth, cfg).await?;
    lifecycle.ready(format!("http://{}", listener.local_addr()?)).await?;
    tracing::info!(addr = %listener.local_addr()?, "console serving");
    let stop = shutdown.clone();
    let served = serve::serve(listener, api::router(app), limits, stop).await;
    shutdown.cancel();
    for t in bridge {
        let _ = t.await;
    }
    served?;
    Ok(())
}

type Task = tokio::task::JoinHandle<()>;

/// The Zenoh side: everything the page shows, and the operator queryable.
async fn spawn_bridge(
    node: &Node,
    keys: &Keys,
    hub: &Arc<Hub>,
    cfg: &ConsoleConfig,
    shutdown: &CancellationToken,
) -> Result<Vec<Task>, RuntimeError> {
    let mut tasks = Vec::new();
    macro_rules! follow {
        ($ty:ty, $key:expr, $cap:expr, $on:ident) => {{
            let mut sub = node.subscriber::<$ty>($key, $cap).await?;
            let (hub, stop) = (hub.clone(), shutdown.clone());
            tasks.push(tokio::spawn(async move {
                loop {
                    tokio::select! {
                        _ = stop.cancelled() => break,
                        m = sub.recv() => match m { Some(m) => hub.$on(m.msg), None => break },
                    }
                }
            }));
        }};
    }
    follow!(RobotState, keys.robot_state(), 64, on_robot);
    follow!(MissionStatus, keys.mission_status(), 64, on_status);
    follow!(MissionEvent, keys.mission_events(), 512, on_event);
    follow!(ServiceHealth, keys.health_all(), 64, on_health);

    let watcher = node.watch_alive().await?;
    let (h, stop) = (hub.clone(), shutdown.clone());
    tasks.push(tokio::spawn(async move {
        let mut rx = watcher.changes();
        loop {
            let alive: Vec<String> = rx.borrow_and_update().iter().map(|s| s.name().to_owned()).collect();
            h.on_alive(alive);
            tokio::select! {
                _ = stop.cancelled() => break,
                r = rx.changed() => if r.is_err() { break },
            }
        }
        drop(watcher);
    }));

    let mut camera = node.latest::<CameraFrame>(keys.camera()).await?;
    let (h, stop) = (hub.clone(), shutdown.clone());
    tasks.push(tokio::spawn(async move {
        loop {
            tokio::select! {
                _ = stop.cancelled() => break,
                f = camera.next() => match f { Some(f) => h.on_camera(Arc::new(f.msg.clone())), None => break },
            }
        }
    }));

    let (h, stop) = (hub.clone(), shutdown.clone());
    tasks.push(tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_millis(250));
        loop {
            tokio::select! {
                _ = stop.cancelled() => break,
                _ = tick.tick() => h.tick(),
            }
        }
    }));

    if !cfg.detect_period.is_zero() {
        tasks.push(tokio::spawn(detect_loop(
            node.clone(),
            keys.clone(),
            hub.clone(),
            cfg.detect_period,
            shutdown.clone(),
        )));
    }
    // Declared before the server answers its first request, so a page that is up can be asked.
    let queries = node.queryable::<OperatorQuestion, OperatorAnswer>(keys.svc_operator(), 16).await?;
    tasks.push(tokio::spawn(operator_loop(queries, hub.clone(), cfg.question_timeout, shutdown.clone())));
    Ok(tasks)
}

/// Person boxes for the camera view: asks perception about each new frame while it is alive.
async fn detect_loop(node: Node, keys: Keys, hub: Arc<Hub>, period: Duration, stop: CancellationToken) {
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last = 0;
    loop {
        tokio::select! {
            _ = stop.cancelled() => return,
            _ = tick.tick() => {}
        }
        let Some((seq, frame)) = hub.camera() else { continue };
        if seq == last || !hub.is_alive(Service::Perception.name()) {
            continue;
        }
        last = seq;
        let input = PerceptionInput { image: frame.image.clone(), sim_truth: frame.sim_truth.clone() };
        let request = PerceptionRequest::Detect { inputs: vec![input] };
        match node
            .query::<PerceptionRequest, PerceptionReply>(keys.svc_perception(), &request, Duration::from_secs(3))
            .await
        {
            Ok(r) => {
                if let PerceptionReply::Detect(v) = r.msg {
                    if let Some(Ok(d)) = v.into_iter().next() {
                        hub.on_detections(seq, d.into_iter().map(|d| d.bbox).collect());
                    }
                }
            }
            Err(e) => tracing::debug!("console detection query: {e}"),
        }
    }
}

/// Answers "is this the person?" with whatever the first page answers.
async fn operator_loop(
    mut queries: socrates_runtime::Queryable<OperatorQuestion, OperatorAnswer>,
    hub: Arc<Hub>,
    timeout: Duration,
    stop: CancellationToken,
) {
    loop {
        let mut incoming = tokio::select! {
            _ = stop.cancelled() => return,
            q = queries.recv() => match q { Some(q) => q, None => return },
        };
        let question_id = incoming.msg.question_id.clone();
        // The question waits for a person in the asker's trace.
        let span = tracing::info_span!("console_question", question = %question_id);
        incoming.follow(&span);
        span.in_scope(|| tracing::info!(question = %question_id, "operator question"));
        let answer = hub.ask(&incoming.msg);
        // The hub keeps a small PNG of the crop; the question waits without its pixels.
        incoming.msg.crop.data = Vec::new();
        let (hub, stop) = (hub.clone(), stop.clone());
        let task = async move {
            let result = tokio::select! {
                _ = stop.cancelled() => Err("the console is shutting down"),
                _ = tokio::time::sleep(timeout) => Err("nobody answered"),
                a = answer => a.map_err(|_| "withdrawn"),
            };
            let sent = match result {
                Ok(a) => incoming.reply(&a).await,
                Err(why) => {
                    hub.withdraw(|q| q.question_id == question_id, why);
                    incoming.reply_err(why).await
                }
            };
            if let Err(e) = sent {
                tracing::warn!("replying to the operator question: {e}");
            }
        };
        tokio::spawn(tracing::Instrument::instrument(task, span));
    }
}
