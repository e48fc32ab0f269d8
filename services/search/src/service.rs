//! The `search` service: a mission queryable (start, cancel, pause, resume), one mission at a
//! time, each run as [`crate::mission::run`] on a [`ZenohPlatform`], with status and events
//! published for the console.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use socrates_map::{AnnotatedMap, Budget};
use socrates_proto::keys::Service;
use socrates_proto::EventKind;
use socrates_proto::{
    now_ns, HealthState, Keys, MissionCommand, MissionEvent, MissionPhase, MissionReply, MissionRequest, MissionStatus,
    Severity,
};
use socrates_runtime::{
    CancellationToken, GoalError, GoalHandle, HealthReporter, Node, RuntimeError, SingleGoalServer,
};
use tokio::sync::watch;

use crate::embed::SentenceEmbedder;
use crate::llm::{ChatClient, LlmConfig, Provenance};
use crate::mission::{self, SearchConfig};
use crate::platform::{Control, ZenohPlatform, ZenohTimeouts};
use crate::prior::{self, Prior};

/// Computes priors: the LLM's when one is configured (falling back to the embedding prior when
/// it fails or talks off topic), else the embedding prior, else uniform (no model at all).
#[derive(Debug, Clone, Default)]
pub struct PriorEngine {
    pub embedder: Option<Arc<SentenceEmbedder>>,
    pub llm: Option<ChatClient>,
    /// How scores become probabilities (both priors).
    pub calibration: prior::Calibration,
}

/// A prior and what happened on the way to it.
#[derive(Debug, Clone)]
pub struct PriorReport {
    pub prior: Prior,
    /// Warnings for the mission log (fallbacks).
    pub warnings: Vec<String>,
    pub notes: Vec<String>,
}

impl PriorEngine {
    /// The embedder from `SOCRATES_EMBEDDINGS` and the LLM from `SOCRATES_LLM_URL`; what is
    /// missing is logged, not fatal.
    pub fn from_env() -> Self {
        let embedder = match SentenceEmbedder::from_env() {
            Ok(e) => Some(Arc::new(e)),
            Err(e) => {
                tracing::warn!("no sentence embeddings, priors will be uniform: {e}");
                None
            }
        };
        let llm = LlmConfig::from_env().and_then(|c| match ChatClient::new(c) {
            Ok(c) => Some(c),
            Err(e) => {
                tracing::warn!("LLM client: {e}");
                None
            }
        });
        Self { embedder, llm, calibration: prior::Calibration::default() }
    }

    /// The prior over `map`'s areas for `clue`.
    pub async fn prior(&self, map: &AnnotatedMap, clue: &str) -> PriorReport {
        self.prior_over(&map.place(), &map.labels(), clue).await
    }

    /// The prior over `labels` (areas of a `place`: "hospital", "house") for `clue`.
    pub async fn prior_over(&self, place: &str, labels: &[&str], clue: &str) -> PriorReport {
        let labels: Vec<String> = labels.iter().map(|l| (*l).to_owned()).collect();
        let n = labels.len();
        let calibration = self.calibration;
        let mut warnings = Vec::new();
        let mut notes = Vec::new();
        let Some(emb) = self.embedder.clone() else {
            warnings.push("no sentence-embedding model: uniform prior".into());
            return PriorReport { prior: Prior::uniform(n), warnings, notes };
        };
        if let Some(llm) = &self.llm {
            let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
            let prompt = prior::prompt(place, &refs, clue);
            match llm.answers(&prompt).await {
                Ok((answers, provenance)) => {
                    notes.push(format!(
                        "{} LLM answers from {} ({})",
                        answers.len(),
                        llm.config().model,
                        if provenance == Provenance::Cache { "cache" } else { "server" }
                    ));
                    let (emb, labels) = (emb.clone(), labels.clone());
                    let r = tokio::task::spawn_blocking(move || {
                        let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
                        prior::from_answers(&emb, &refs, &answers, &calibration)
                    })
                    .await;
                    match r {
                        Ok(Ok(p)) => return PriorReport { prior: p, warnings, notes },
                        Ok(Err(e)) => warnings.push(format!("LLM prior unusable ({e}): embedding prior instead")),
                        Err(e) => warnings.push(format!("LLM prior failed ({e}): embedding prior instead")),
                    }
                }
                Err(e) => warnings.push(format!("LLM failed ({e}): embedding prior instead")),
            }
        }
        let clue = clue.to_owned();
        let r = tokio::task::spawn_blocking(move || {
            let refs: Vec<&str> = labels.iter().map(String::as_str).collect();
            prior::from_clue(&emb, &refs, &clue, &calibration).map_err(|e| e.to_string())
        })
        .await
        .map_err(|e| e.to_string())
        .and_then(|r| r);
        match r {
            Ok(p) => PriorReport { prior: p, warnings, notes },
            Err(e) => {
                warnings.push(format!("embedding prior failed ({e}): uniform prior"));
                PriorReport { prior: Prior::uniform(n), warnings, notes }
            }
        }
    }
}

/// Settings of the search service.
#[derive(Debug, Clone)]
pub struct SearchServiceConfig {
    /// Folder of map folders; a mission's `map` names one of them.
    pub maps_dir: PathBuf,
    pub timeouts: ZenohTimeouts,
    pub operator_timeout: Duration,
    /// Overrides the map's scenario budget.
    pub budget: Option<Budget>,
}

impl SearchServiceConfig {
    pub fn new(maps_dir: impl Into<PathBuf>) -> Self {
        Self {
            maps_dir: maps_dir.into(),
            timeouts: ZenohTimeouts::default(),
            operator_timeout: Duration::from_secs(60),
            budget: None,
        }
    }
}

/// Why a start was refused.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("mission {0} is running: cancel it first")]
    Busy(String),
    #[error("no running mission {0}")]
    NotRunning(String),
    #[error("bad map name {0:?}: give a folder name under the maps directory")]
    BadMapName(String),
    #[error("map {name}: {message}")]
    Map { name: String, message: String },
}

/// Runs the search service until `shutdown`.
pub async fn run(
    session: zenoh::Session,
    keys: Keys,
    config: SearchServiceConfig,
    priors: PriorEngine,
    shutdown: CancellationToken,
) -> Result<(), RuntimeError> {
    let node = Node::new(session, keys.clone(), Service::Search);
    let mut queries = node.queryable::<MissionCommand, MissionReply>(keys.svc_mission(), 16).await?;
    let mut lifecycle = node.start_service(shutdown.clone()).await?;
    let health = lifecycle.health().clone();
    lifecycle
        .ready(if priors.llm.is_some() { "LLM prior configured" } else { "embedding prior (no LLM configured)" })
        .await?;
    // The control of a running mission: run or pause.
    let mut goals = SingleGoalServer::<watch::Sender<Control>>::new();
    // Which start is the latest: a mission that ended only reports the service idle while no
    // newer one has started.
    let starts = Arc::new(std::sync::atomic::AtomicU64::new(0));
    loop {
        let q = tokio::select! {
            _ = shutdown.cancelled() => break,
            q = queries.recv() => match q { Some(q) => q, None => break },
        };
        let span = tracing::info_span!("mission_command");
        q.follow(&span);
        let reply = {
            let _g = span.enter();
            let rejected = |e: StartError| MissionReply::Rejected { reason: e.to_string() };
            let steer = |goals: &mut SingleGoalServer<watch::Sender<Control>>, id: String, control: Control| match goals
                .get(&id)
            {
                Ok(g) => {
                    g.control.send_replace(control);
                    MissionReply::Accepted { mission_id: id }
                }
                Err(e) => rejected(e.into()),
            };
            match q.msg.clone() {
                MissionCommand::Start(req) => {
                    let id = req.mission_id.clone();
                    match start(&node, &keys, &config, &priors, &mut goals, req, (&health, &starts)) {
                        Ok(()) => MissionReply::Accepted { mission_id: id },
                        Err(e) => rejected(e),
                    }
                }
                MissionCommand::Cancel { mission_id } => match goals.cancel(&mission_id) {
                    Ok(()) => MissionReply::Accepted { mission_id },
                    Err(e) => rejected(e.into()),
                },
                MissionCommand::Pause { mission_id } => steer(&mut goals, mission_id, Control::Pause),
                MissionCommand::Resume { mission_id } => steer(&mut goals, mission_id, Control::Run),
            }
        };
        if let Err(e) = q.reply(&reply).await {
            tracing::warn!("replying to a mission command: {e}");
        }
    }
    goals.shutdown().await;
    Ok(())
}

impl From<GoalError> for StartError {
    fn from(e: GoalError) -> Self {
        match e {
            GoalError::Busy(id) => Self::Busy(id),
            GoalError::NotRunning(id) => Self::NotRunning(id),
        }
    }
}

fn start(
    node: &Node,
    keys: &Keys,
    config: &SearchServiceConfig,
    priors: &PriorEngine,
    goals: &mut SingleGoalServer<watch::Sender<Control>>,
    req: MissionRequest,
    (health, starts): (&HealthReporter, &Arc<std::sync::atomic::AtomicU64>),
) -> Result<(), StartError> {
    goals.check_free()?;
    let name = req.map.trim();
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(StartError::BadMapName(req.map.clone()));
    }
    let map = AnnotatedMap::load(config.maps_dir.join(name))
        .map_err(|e| StartError::Map { name: name.to_owned(), message: e.to_string() })?;
    let map = Arc::new(map);
    let (control, control_rx) = watch::channel(Control::Run);
    let mut cfg = SearchConfig::new(req.search, config.budget.unwrap_or(map.scenario.budget));
    cfg.operator_timeout = config.operator_timeout;
    let (node, keys, priors, timeouts) = (node.clone(), keys.clone(), priors.clone(), config.timeouts);
    let health = health.clone();
    let mission_id = req.mission_id.clone();
    let this_start = starts.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
    let starts = starts.clone();
    // A child of the start command's span (which follows the caller's trace), entered for the
    // whole mission: every perception and operator query carries it on.
    let span = tracing::info_span!("mission", id = %req.mission_id, map = %req.map, method = ?req.search);
    let mission = move |goal: GoalHandle| async move {
        health.set(HealthState::Ready, format!("mission {} running", req.mission_id));
        let llm_failed = std::sync::atomic::AtomicBool::new(false);
        let outcome =
            run_one(&node, &keys, map, &req, &priors, &cfg, control_rx, &goal, timeouts, (&health, &llm_failed)).await;
        goal.end();
        match outcome {
            Ok(o) => {
                tracing::info!(result = ?o.result.as_ref().map(|_| ()), path = o.path_length_m, fd = o.false_detections, "mission ended");
            }
            Err(e) => tracing::warn!("mission could not run: {e}"),
        }
        if starts.load(std::sync::atomic::Ordering::SeqCst) != this_start {
            // A newer mission runs and reports its own health.
        } else if llm_failed.load(std::sync::atomic::Ordering::Relaxed) {
            health
                .set(HealthState::Degraded, "idle; the LLM was unreachable in the last mission (embedding prior used)");
        } else {
            health.set(HealthState::Ready, "idle");
        }
    };
    let _g = span.enter();
    goals.start(mission_id, control, mission)?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
async fn run_one(
    node: &Node,
    keys: &Keys,
    map: Arc<AnnotatedMap>,
    req: &MissionRequest,
    priors: &PriorEngine,
    cfg: &SearchConfig,
    control: watch::Receiver<Control>,
    goal: &GoalHandle,
    timeouts: ZenohTimeouts,
    (health, llm_failed): (&socrates_runtime::HealthReporter, &std::sync::atomic::AtomicBool),
) -> Result<mission::MissionOutcome, String> {
    let status_pub = node.publisher::<MissionStatus>(keys.mission_status()).await.map_err(|e| e.to_string())?;
    let event_pub = node.publisher::<MissionEvent>(keys.mission_events()).await.map_err(|e| e.to_string())?;
    let planning = MissionStatus {
        mission_id: req.mission_id.clone(),
        phase: MissionPhase::Planning,
        prior_source: None,
        prior: Vec::new(),
        path_length_m: 0.0,
        false_detections: 0,
        waypoints: Vec::new(),
        plan: Vec::new(),
        stamp_ns: now_ns(),
    };
    let _ = status_pub.put(&planning).await;
    let event = |severity, kind: EventKind, message: String| MissionEvent {
        mission_id: req.mission_id.clone(),
        severity,
        kind,
        message,
        pose: None,
        person: None,
        stamp_ns: now_ns(),
    };
    let report = if mission::uses_prior(req.search) {
        priors.prior(&map, &req.clue).await
    } else {
        PriorReport {
            prior: Prior::uniform(map.areas.len()),
            warnings: Vec::new(),
            notes: vec!["this method ignores the clue".into()],
        }
    };
    for n in &report.notes {
        let _ = event_pub.put(&event(Severity::Info, EventKind::PriorSource, n.clone())).await;
    }
    if priors.llm.is_some() && !report.warnings.is_empty() {
        // The console shows this as "search degraded": the LLM is unreachable or unusable.
        llm_failed.store(true, std::sync::atomic::Ordering::Relaxed);
        health.set(
            HealthState::Degraded,
            format!("LLM unavailable, embedding prior used: {}", report.warnings.join("; ")),
        );
    }
    for w in &report.warnings {
        tracing::warn!("{w}");
        let _ = event_pub.put(&event(Severity::Warning, EventKind::PriorFallback, w.clone())).await;
    }
    let cancel = goal.cancel_token().clone();
    let mut platform =
        match ZenohPlatform::new(node, keys, map.clone(), req.mission_id.clone(), control, cancel, timeouts).await {
            Ok(p) => p.ends(goal.ended_token()),
            Err(e) => {
                let mut s = planning.clone();
                s.phase = MissionPhase::Failed { reason: e.to_string() };
                goal.end();
                let _ = status_pub.put(&s).await;
                return Err(e.to_string());
            }
        };
    // Hand off to the approach service when one is running; otherwise the mission ends at the
    // operator's confirmation.
    let hand_off = node.is_alive(Service::Approach, Duration::from_millis(500)).await;
    let mut cfg = cfg.clone();
    cfg.hand_off = hand_off;
    let mut outcome = mission::run(&mut platform, map.clone(), req, report.prior, &cfg).await;
    let found = match &outcome.result {
        Ok(f) if hand_off => f.clone(),
        _ => return Ok(outcome),
    };
    let approached = crate::handoff::approach(&mut platform, &map, req, &found, timeouts.approach).await;
    let mut status = platform.last_status().cloned().unwrap_or(planning);
    let (severity, kind, message) = match &approached {
        Ok(r) => {
            status.phase = MissionPhase::Succeeded;
            (
                Severity::Info,
                EventKind::ApproachDone,
                format!(
                    "within reach: {:.2} m from the person, from the {}, {:.1} s; {}",
                    r.final_distance_m, r.side, r.duration_s, r.reward
                ),
            )
        }
        Err(mission::Failure::Cancelled) => {
            status.phase = MissionPhase::Cancelled;
            (Severity::Info, EventKind::Cancelled, "mission cancelled during the approach".to_owned())
        }
        Err(f) => {
            status.phase = MissionPhase::Failed { reason: f.to_string() };
            (Severity::Warning, EventKind::ApproachFailed, f.to_string())
        }
    };
    let _ = event_pub.put(&event(severity, kind, message)).await;
    status.stamp_ns = now_ns();
    goal.end();
    let _ = status_pub.put(&status).await;
    if let Err(f) = approached {
        outcome.result = Err(f);
    }
    Ok(outcome)
}
