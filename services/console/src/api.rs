//! The HTTP API and the page. Every route under `/api` except login needs a session; every
//! state-changing one also needs the session's CSRF token and a same-origin request.

use std::collections::HashMap;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::extract::{ConnectInfo, FromRequestParts, Path, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::json;
use socrates_demos::{DemoSet, Recorder};
use socrates_map::AnnotatedMap;
use socrates_proto::{
    ApproachMethod, CommandSource, Keys, MissionCommand, MissionReply, MissionRequest, Pose2D, RobotControl,
    SearchMethod, Service, Twist2D, VelocityCommand, MAX_TEXT_BYTES,
};
use socrates_runtime::{Node, Publisher, QueryError, RuntimeError};
use tracing::Instrument;

use crate::auth::{self, Auth, CrossSite, LoginError, SessionInfo};
use crate::hub::{AnswerError, Hub};
use crate::ConsoleConfig;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");

/// Velocity commands from the page live this long (the page repeats them while a key is held).
const TELEOP_TTL_MS: u32 = 300;

struct Recording {
    recorder: Arc<Mutex<Option<Recorder>>>,
    complete: Arc<std::sync::atomic::AtomicBool>,
    task: tokio::task::JoinHandle<()>,
}

pub(crate) struct App {
    hub: Arc<Hub>,
    auth: Auth,
    node: Node,
    keys: Keys,
    cfg: ConsoleConfig,
    velocity: Publisher<VelocityCommand>,
    control: Publisher<RobotControl>,
    maps: Mutex<HashMap<String, Arc<AnnotatedMap>>>,
    recording: Mutex<Option<Recording>>,
}

impl App {
    pub(crate) async fn new(
        node: Node,
        keys: Keys,
        hub: Arc<Hub>,
        auth: Auth,
        cfg: ConsoleConfig,
    ) -> Result<Arc<Self>, RuntimeError> {
        let velocity = node.publisher::<VelocityCommand>(keys.cmd_velocity()).await?;
        let control = node.publisher::<RobotControl>(keys.cmd_control()).await?;
        Ok(Arc::new(Self {
            hub,
            auth,
            node,
            keys,
            cfg,
            velocity,
            control,
            maps: Mutex::new(HashMap::new()),
            recording: Mutex::new(None),
        }))
    }

    fn map(&self, name: &str) -> Result<Arc<AnnotatedMap>, ApiError> {
        if !valid_map_name(name) {
            return Err(ApiError::NotFound(format!("no map {name:?}")));
        }
        let mut maps = self.maps.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(m) = maps.get(name) {
            return Ok(m.clone());
        }
        let map = AnnotatedMap::load(self.cfg.maps_dir.join(name))
            .map_err(|e| ApiError::NotFound(format!("map {name:?}: {e}")))?;
        let map = Arc::new(map);
        maps.insert(name.to_owned(), map.clone());
        Ok(map)
    }

    fn map_names(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.cfg.maps_dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.path().join("map.yaml").is_file())
            .filter_map(|e| e.file_name().into_string().ok())
            .filter(|n| valid_map_name(n))
            .collect();
        names.sort();
        names
    }
}

fn valid_map_name(name: &str) -> bool {
    !name.is_empty() && name.len() <= 64 && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

// ---------------------------------------------------------------- errors

/// A refused request: status code and a JSON `{"error": ...}` body.
#[derive(Debug)]
pub(crate) enum ApiError {
    Unauthorized,
    CrossSite(CrossSite),
    BadRequest(String),
    NotFound(String),
    Conflict(String),
    Unavailable(String),
    TooManyAttempts(Duration),
    Internal(String),
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        // When to try again, for the refusals that have one.
        let retry_after = match &self {
            Self::TooManyAttempts(d) => Some(d.as_secs() + 1),
            Self::Unavailable(_) => Some(1),
            _ => None,
        };
        let (status, message) = match self {
            Self::Unauthorized => (StatusCode::UNAUTHORIZED, "log in first".to_owned()),
            Self::CrossSite(e) => (StatusCode::FORBIDDEN, format!("refused as a cross-site request: {e}")),
            Self::BadRequest(m) => (StatusCode::BAD_REQUEST, m),
            Self::NotFound(m) => (StatusCode::NOT_FOUND, m),
            Self::Conflict(m) => (StatusCode::CONFLICT, m),
            Self::Unavailable(m) => (StatusCode::SERVICE_UNAVAILABLE, m),
            Self::TooManyAttempts(d) => {
                (StatusCode::TOO_MANY_REQUESTS, format!("too many failed logins: try again in {} s", d.as_secs() + 1))
            }
            Self::Internal(m) => (StatusCode::INTERNAL_SERVER_ERROR, m),
        };
        let mut res = (status, Json(json!({ "error": message }))).into_response();
        if let Some(secs) = retry_after {
            res.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(secs));
        }
        res
    }
}

// ---------------------------------------------------------------- extractors

/// A request from a logged-in page.
pub(crate) struct Authed(SessionInfo);

impl FromRequestParts<Arc<App>> for Authed {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, app: &Arc<App>) -> Result<Self, ApiError> {
        app.auth.session(&parts.headers).map(Authed).ok_or(ApiError::Unauthorized)
    }
}

/// A state-changing request from a logged-in page of this console (not a foreign site).
pub(crate) struct Writer(SessionInfo);

impl FromRequestParts<Arc<App>> for Writer {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, app: &Arc<App>) -> Result<Self, ApiError> {
        let session = app.auth.session(&parts.headers).ok_or(ApiError::Unauthorized)?;
        auth::check_same_origin(&parts.headers, Some(&session.csrf)).map_err(ApiError::CrossSite)?;
        Ok(Writer(session))
    }
}

// ---------------------------------------------------------------- router

pub(crate) fn router(app: Arc<App>) -> Router {
    Router::new()
        .route("/", get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }))
        .route("/app.js", get(|| async { page(APP_JS, "text/javascript; charset=utf-8") }))
        .route("/style.css", get(|| async { page(STYLE_CSS, "text/css; charset=utf-8") }))
        .route("/healthz", get(|| async { "ok" }))
        .route("/api/login", post(login))
        .route("/api/logout", post(logout))
        .route("/api/session", get(session))
        .route("/api/state", get(state))
        .route("/api/events", get(events))
        .route("/api/maps", get(maps))
        .route("/api/maps/{name}", get(map_info))
        .route("/api/maps/{name}/image.png", get(map_image))
        .route("/api/camera.jpg", get(camera))
        .route("/api/questions/{id}/crop.png", get(crop))
        .route("/api/questions/{id}/answer", post(answer))
        .route("/api/mission/start", post(start_mission))
        .route("/api/mission/{action}", post(mission_action))
        .route("/api/robot/estop", post(estop))
        .route("/api/robot/reset", post(reset))
        .route("/api/robot/teleop", post(teleop))
        .route("/api/record/start", post(record_start))
        .route("/api/record/stop", post(record_stop))
        .layer(axum::middleware::map_response(security_headers))
        .layer(axum::middleware::from_fn_with_state(app.clone(), check_host))
        .with_state(app)
}

/// Every request, the page included, must name this console in `Host` (DNS rebinding).
async fn check_host(
    State(app): State<Arc<App>>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    if auth::host_allowed(req.headers(), &app.cfg.public_hosts) {
        return next.run(req).await;
    }
    let host = req.headers().get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("(none)").to_owned();
    tracing::warn!(%host, "request refused: Host is not this console's");
    let message = format!("the Host {host:?} is not this console's (an IP address, localhost, or a --public-url)");
    security_headers((StatusCode::MISDIRECTED_REQUEST, Json(json!({ "error": message }))).into_response()).await
}

fn page(body: &'static str, content_type: &'static str) -> Response {
    ([(header::CONTENT_TYPE, content_type)], body).into_response()
}

/// The page runs only its own script, is never framed, and nothing is cached.
async fn security_headers(mut res: Response) -> Response {
    let h = res.headers_mut();
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; img-src 'self' data:; script-src 'self'; style-src 'self'; connect-src 'self'; frame-ancestors 'none'; form-action 'self'",
        ),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    res
}

// ---------------------------------------------------------------- session

#[derive(Deserialize)]
struct LoginBody {
    password: String,
    #[serde(default)]
    user: String,
}

async fn login(
    State(app): State<Arc<App>>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    headers: HeaderMap,
    Json(body): Json<LoginBody>,
) -> Result<Response, ApiError> {
    // A foreign page must not log the browser in either (login CSRF).
    auth::check_same_origin(&headers, None).map_err(ApiError::CrossSite)?;
    if body.password.len() > 1024 {
        return Err(ApiError::BadRequest("password longer than 1024 bytes".into()));
    }
    let app2 = app.clone();
    // Argon2 takes tens of milliseconds on purpose: keep it off the async workers.
    let result = tokio::task::spawn_blocking(move || app2.auth.login(peer.ip(), &body.password, &body.user))
        .await
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    match result {
        Ok(s) => {
            tracing::info!(user = %s.user, "console login");
            let cookie = app.auth.cookie_for(&s, app.cfg.secure_cookie);
            Ok(([(header::SET_COOKIE, cookie)], Json(json!({ "user": s.user, "csrf": s.csrf }))).into_response())
        }
        Err(LoginError::WrongPassword) => {
            tracing::warn!(client = %peer.ip(), "console login refused: wrong password");
            Err(ApiError::Unauthorized)
        }
        Err(LoginError::LockedOut(d)) => Err(ApiError::TooManyAttempts(d)),
        Err(LoginError::Busy) => {
            Err(ApiError::Unavailable("other logins are being checked: try again in a second".into()))
        }
    }
}

async fn logout(State(app): State<Arc<App>>, Writer(s): Writer) -> Response {
    app.auth.logout(&s.id);
    ([(header::SET_COOKIE, auth::clearing_cookie())], Json(json!({ "ok": true }))).into_response()
}

async fn session(Authed(s): Authed) -> Json<serde_json::Value> {
    Json(json!({ "user": s.user, "csrf": s.csrf }))
}

// ---------------------------------------------------------------- live state

async fn state(State(app): State<Arc<App>>, _a: Authed) -> Json<serde_json::Value> {
    Json(app.hub.snapshot())
}

/// Server-sent events: a `snapshot` first, then updates; ends when the session does.
async fn events(
    State(app): State<Arc<App>>,
    Authed(s): Authed,
) -> Sse<impl futures_util::Stream<Item = Result<Event, Infallible>>> {
    let rx = app.hub.subscribe();
    let first = json!({ "type": "snapshot", "data": app.hub.snapshot() }).to_string();
    let stream = futures_util::stream::unfold((Some(first), rx, app, s.id), |(first, mut rx, app, sid)| async move {
        if let Some(f) = first {
            return Some((Ok(Event::default().data(f)), (None, rx, app, sid)));
        }
        loop {
            let next = tokio::time::timeout(Duration::from_secs(5), rx.recv()).await;
            if !app.auth.is_open(&sid) {
                return None;
            }
            match next {
                Ok(Ok(m)) => return Some((Ok(Event::default().data(&*m)), (None, rx, app, sid))),
                // Too slow a reader: start it over from a fresh snapshot.
                Ok(Err(tokio::sync::broadcast::error::RecvError::Lagged(_))) => {
                    let snap = json!({ "type": "snapshot", "data": app.hub.snapshot() }).to_string();
                    return Some((Ok(Event::default().data(snap)), (None, rx, app, sid)));
                }
                Ok(Err(tokio::sync::broadcast::error::RecvError::Closed)) => return None,
                Err(_) => {}
            }
        }
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}

async fn maps(State(app): State<Arc<App>>, _a: Authed) -> Json<serde_json::Value> {
    let names = app.map_names();
    let default = app.cfg.default_map.clone().filter(|d| names.contains(d)).or_else(|| names.first().cloned());
    Json(json!({ "maps": names, "default": default }))
}

async fn map_info(State(app): State<Arc<App>>, _a: Authed, Path(name): Path<String>) -> Result<Response, ApiError> {
    let map = app.map(&name)?;
    let g = &map.grid;
    let areas: Vec<_> =
        map.areas.iter().map(|a| json!({ "label": a.label, "polygons": a.polygons().collect::<Vec<_>>() })).collect();
    // Where people stand is ground truth: shown only when the robot is the simulator.
    let sim = app.hub.robot().is_some_and(|r| r.backend == "sim");
    let people: Vec<_> = if sim {
        map.scenario
            .people
            .iter()
            .map(|p| (p, true))
            .chain(map.scenario.distractors.iter().map(|p| (p, false)))
            .map(|(p, target)| {
                json!({ "id": p.id, "pose": p.pose(), "appearance": p.appearance, "clue": p.clue, "scenario_person": target })
            })
            .collect()
    } else {
        Vec::new()
    };
    Ok(Json(json!({
        "name": map.name,
        "width": g.width(),
        "height": g.height(),
        "resolution": g.resolution(),
        "origin": [g.origin().0, g.origin().1],
        "areas": areas,
        "sim": sim,
        "people": people,
    }))
    .into_response())
}

async fn map_image(State(app): State<Arc<App>>, _a: Authed, Path(name): Path<String>) -> Result<Response, ApiError> {
    let map = app.map(&name)?;
    let png = crate::images::grid_png(&map.grid);
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}

async fn camera(State(app): State<Arc<App>>, _a: Authed) -> Result<Response, ApiError> {
    let (_, frame) = app.hub.camera().ok_or_else(|| ApiError::NotFound("no camera frame yet".into()))?;
    let jpeg = tokio::task::spawn_blocking(move || crate::images::to_jpeg(&frame.image))
        .await
        .map_err(|e| ApiError::Internal(e.to_string()))?
        .ok_or_else(|| ApiError::Internal("the camera frame does not decode".into()))?;
    Ok(([(header::CONTENT_TYPE, "image/jpeg")], jpeg).into_response())
}

async fn crop(State(app): State<Arc<App>>, _a: Authed, Path(id): Path<String>) -> Result<Response, ApiError> {
    let png = app.hub.crop(&id).ok_or_else(|| ApiError::NotFound(format!("no pending question {id:?}")))?;
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}

// ---------------------------------------------------------------- the question

#[derive(Deserialize)]
struct AnswerBody {
    is_target: bool,
}

async fn answer(
    State(app): State<Arc<App>>,
    Writer(s): Writer,
    Path(id): Path<String>,
    Json(body): Json<AnswerBody>,
) -> Result<Json<serde_json::Value>, ApiError> {
    match app.hub.answer(&id, body.is_target, &format!("console ({})", s.user)) {
        Ok(()) => {
            tracing::info!(question = %id, is_target = body.is_target, user = %s.user, "operator answered");
            Ok(Json(json!({ "counted": true })))
        }
        Err(e @ AnswerError::Closed(..)) => Err(ApiError::Conflict(e.to_string())),
        Err(e @ AnswerError::Unknown(_)) => Err(ApiError::NotFound(e.to_string())),
    }
}

// ---------------------------------------------------------------- missions

#[derive(Deserialize)]
struct StartBody {
    appearance: String,
    clue: String,
    map: String,
    #[serde(default = "default_method")]
    method: String,
    #[serde(default = "default_approach")]
    approach: String,
}

fn default_method() -> String {
    "socrates".into()
}
fn default_approach() -> String {
    "hybrid".into()
}

fn search_method(s: &str) -> Result<SearchMethod, ApiError> {
    Ok(match s {
        "cow" => SearchMethod::Cow,
        "cow-indirect" => SearchMethod::CowIndirect,
        "knowledge-prior" => SearchMethod::KnowledgePrior,
        "socrates" => SearchMethod::Socrates,
        other => return Err(ApiError::BadRequest(format!("unknown search method {other:?}"))),
    })
}

fn approach_method(s: &str) -> Result<ApproachMethod, ApiError> {
    Ok(match s {
        "baseline" => ApproachMethod::Baseline,
        "lfd" => ApproachMethod::Lfd,
        "kd" => ApproachMethod::Kd,
        "hybrid" => ApproachMethod::Hybrid,
        other => return Err(ApiError::BadRequest(format!("unknown approach method {other:?}"))),
    })
}

fn text(name: &str, value: &str) -> Result<String, ApiError> {
    let v = value.trim();
    if v.is_empty() {
        return Err(ApiError::BadRequest(format!("the {name} is empty")));
    }
    if v.len() > MAX_TEXT_BYTES {
        return Err(ApiError::BadRequest(format!("the {name} is longer than {MAX_TEXT_BYTES} bytes")));
    }
    Ok(v.to_owned())
}

async fn mission_query(app: &App, command: MissionCommand) -> Result<MissionReply, ApiError> {
    if !app.hub.is_alive(Service::Search.name()) {
        return Err(ApiError::Unavailable("the search service is not running".into()));
    }
    match app
        .node
        .query::<MissionCommand, MissionReply>(app.keys.svc_mission(), &command, Duration::from_secs(10))
        .await
    {
        Ok(r) => Ok(r.msg),
        Err(QueryError::Encode(e)) => Err(ApiError::BadRequest(e)),
        Err(e) => Err(ApiError::Unavailable(format!("the search service did not answer: {e}"))),
    }
}

async fn start_mission(
    State(app): State<Arc<App>>,
    Writer(s): Writer,
    Json(body): Json<StartBody>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let appearance = text("appearance", &body.appearance)?;
    let clue = text("location clue", &body.clue)?;
    let map = app.map(&body.map)?;
    let request = MissionRequest {
        mission_id: format!("console-{}", socrates_proto::now_ns() / 1_000_000),
        appearance,
        clue,
        map: map.name.clone(),
        search: search_method(&body.method)?,
        approach: approach_method(&body.approach)?,
    };
    let id = request.mission_id.clone();
    // The root of the mission's trace: the search, perception, approach and robot spans follow it.
    let span = tracing::info_span!("console_start_mission", mission = %id, user = %s.user, map = %map.name);
    match mission_query(&app, MissionCommand::Start(request)).instrument(span).await? {
        MissionReply::Accepted { mission_id } => {
            tracing::info!(mission = %mission_id, user = %s.user, "mission started from the console");
            app.hub.on_started(&mission_id);
            Ok(Json(json!({ "mission_id": mission_id })))
        }
        MissionReply::Rejected { reason } => Err(ApiError::Conflict(format!("mission {id} refused: {reason}"))),
    }
}

async fn mission_action(
    State(app): State<Arc<App>>,
    Writer(s): Writer,
    Path(action): Path<String>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let mission_id = app.hub.mission_id().ok_or_else(|| ApiError::Conflict("no mission".into()))?;
    let command = match action.as_str() {
        "cancel" => MissionCommand::Cancel { mission_id },
        "pause" => MissionCommand::Pause { mission_id },
        "resume" => MissionCommand::Resume { mission_id },
        other => return Err(ApiError::NotFound(format!("no mission action {other:?}"))),
    };
    let span = tracing::info_span!("console_mission_action", action = %action, user = %s.user);
    match mission_query(&app, command).instrument(span).await? {
        MissionReply::Accepted { mission_id } => {
            tracing::info!(mission = %mission_id, user = %s.user, action, "mission command");
            Ok(Json(json!({ "mission_id": mission_id, "action": action })))
        }
        MissionReply::Rejected { reason } => Err(ApiError::Conflict(reason)),
    }
}

// ---------------------------------------------------------------- the robot

/// Publishes `control` a few times (one sample can be lost in a reconnect) and waits up to a
/// second for the robot's state to show it. Talks to the robot alone: no mission service is
/// involved.
async fn send_control(app: &App, control: RobotControl) -> Result<Json<serde_json::Value>, ApiError> {
    let want_stopped = matches!(control, RobotControl::EStop { .. });
    let deadline = Instant::now() + Duration::from_secs(1);
    let mut sent = 0;
    while Instant::now() < deadline {
        if sent < 5 {
            app.control.put(&control).await.map_err(|e| ApiError::Internal(e.to_string()))?;
            sent += 1;
        }
        if app.hub.robot().is_some_and(|r| r.estopped == want_stopped) {
            return Ok(Json(json!({ "sent": sent, "confirmed": true })));
        }
        tokio::time::sleep(Duration::from_millis(40)).await;
    }
    Ok(Json(json!({ "sent": sent, "confirmed": false })))
}

async fn estop(State(app): State<Arc<App>>, Writer(s): Writer) -> Result<Json<serde_json::Value>, ApiError> {
    tracing::warn!(user = %s.user, "E-stop from the console");
    let span = tracing::info_span!("console_estop", user = %s.user);
    send_control(&app, RobotControl::EStop { reason: format!("console E-stop by {}", s.user) }).instrument(span).await
}

async fn reset(State(app): State<Arc<App>>, Writer(s): Writer) -> Result<Json<serde_json::Value>, ApiError> {
    tracing::info!(user = %s.user, "E-stop reset from the console");
    let span = tracing::info_span!("console_reset", user = %s.user);
    send_control(&app, RobotControl::Reset).instrument(span).await
}

#[derive(Deserialize)]
struct TeleopBody {
    vx: f64,
    #[serde(default)]
    vy: f64,
    #[serde(default)]
    omega: f64,
}

async fn teleop(
    State(app): State<Arc<App>>,
    _w: Writer,
    Json(b): Json<TeleopBody>,
) -> Result<Json<serde_json::Value>, ApiError> {
    if ![b.vx, b.vy, b.omega].iter().all(|v| v.is_finite()) {
        return Err(ApiError::BadRequest("velocities must be finite".into()));
    }
    // Who drives is the robot's command mux's call (teleop outranks a mission's navigation
    // and approach; a second console is refused while the first drives): the robot state says.
    let twist = Twist2D {
        vx: b.vx.clamp(-app.cfg.max_speed, app.cfg.max_speed),
        vy: b.vy.clamp(-app.cfg.max_speed, app.cfg.max_speed),
        omega: b.omega.clamp(-app.cfg.max_turn, app.cfg.max_turn),
    };
    app.velocity
        .put(&VelocityCommand::new(CommandSource::Teleop, twist, TELEOP_TTL_MS))
        .await
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok(Json(json!({ "twist": twist })))
}

// ---------------------------------------------------------------- demonstrations

#[derive(Deserialize)]
struct RecordBody {
    person: Pose2D,
    gaze: bool,
}

async fn record_start(
    State(app): State<Arc<App>>,
    Writer(s): Writer,
    Json(b): Json<RecordBody>,
) -> Result<Json<serde_json::Value>, ApiError> {
    if !b.person.is_finite() {
        return Err(ApiError::BadRequest("the person's pose must be finite".into()));
    }
    if app.hub.robot().is_none() {
        return Err(ApiError::Unavailable("no fresh robot state: is the robot service running?".into()));
    }
    let mut slot = app.recording.lock().unwrap_or_else(|p| p.into_inner());
    if slot.as_ref().is_some_and(|r| !r.task.is_finished()) {
        return Err(ApiError::Conflict("a recording is running: stop it first".into()));
    }
    let recorder = Arc::new(Mutex::new(Some(Recorder::new(b.person, b.gaze, 0.22, 0.6))));
    let complete = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (r, c, hub) = (recorder.clone(), complete.clone(), app.hub.clone());
    let task = tokio::spawn(async move {
        let started = Instant::now();
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        loop {
            tick.tick().await;
            let Some(state) = hub.robot() else { continue };
            let mut guard = r.lock().unwrap_or_else(|p| p.into_inner());
            let Some(rec) = guard.as_mut() else { return };
            if rec.push(started.elapsed().as_secs_f64(), state.pose) {
                c.store(true, std::sync::atomic::Ordering::Relaxed);
                return;
            }
        }
    });
    *slot = Some(Recording { recorder, complete, task });
    tracing::info!(user = %s.user, "recording a demonstration");
    Ok(Json(json!({ "recording": true })))
}

async fn record_stop(State(app): State<Arc<App>>, Writer(s): Writer) -> Result<Json<serde_json::Value>, ApiError> {
    let rec = app.recording.lock().unwrap_or_else(|p| p.into_inner()).take();
    let Some(rec) = rec else {
        return Err(ApiError::Conflict("no recording is running".into()));
    };
    rec.task.abort();
    let complete = rec.complete.load(std::sync::atomic::Ordering::Relaxed);
    let recorder = rec.recorder.lock().unwrap_or_else(|p| p.into_inner()).take();
    let Some(recorder) = recorder.filter(|r| r.len() >= 2) else {
        return Err(ApiError::BadRequest("nothing recorded: the robot did not move".into()));
    };
    let out = app.cfg.demos_out.clone();
    let user = s.user.clone();
    let saved = tokio::task::spawn_blocking(move || -> Result<(String, usize), String> {
        let mut set = if out.exists() {
            DemoSet::load(&out).map_err(|e| format!("appending to {}: {e}", out.display()))?
        } else {
            DemoSet::new("recorded with the socrates console", false, Vec::new())
        };
        let id = format!("rec-{:02}", set.demonstrations.len());
        let n = recorder.len();
        set.demonstrations.push(recorder.finish(&id, &user));
        set.validate().map_err(|e| e.to_string())?;
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
        }
        set.save(&out).map_err(|e| e.to_string())?;
        Ok((id, n))
    })
    .await
    .map_err(|e| ApiError::Internal(e.to_string()))?
    .map_err(ApiError::Internal)?;
    tracing::info!(id = %saved.0, states = saved.1, "demonstration saved");
    Ok(Json(json!({
        "id": saved.0,
        "states": saved.1,
        "complete": complete,
        "file": app.cfg.demos_out.display().to_string(),
    })))
}
