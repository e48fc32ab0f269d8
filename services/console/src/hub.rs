//! What the console knows about the system, fed from Zenoh, and the stream of updates the
//! pages follow. Pending operator questions live here too: the first answer takes the
//! question's reply channel, so exactly one answer counts however many pages are open.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::json;
use socrates_proto::EventKind;
use socrates_proto::{
    BoundingBox, CameraFrame, Evidence, MissionEvent, MissionPhase, MissionStatus, OperatorAnswer, OperatorQuestion,
    Pose2D, RobotState, ServiceHealth,
};
use tokio::sync::{broadcast, oneshot};

/// Events kept for pages that join late.
pub const EVENT_HISTORY: usize = 300;
/// A robot whose state is older than this is shown as stale.
pub const ROBOT_STALE: Duration = Duration::from_secs(1);
/// Robot state updates sent to pages at most this often.
const ROBOT_UPDATE_PERIOD: Duration = Duration::from_millis(100);

/// A question as pages see it (the crop is fetched separately).
#[derive(Debug, Clone, Serialize)]
pub struct QuestionView {
    pub question_id: String,
    pub mission_id: String,
    pub appearance: String,
    pub score: f32,
    pub evidence: Vec<Evidence>,
    pub candidate_pose: Option<Pose2D>,
    pub asked_ns: u64,
}

/// A candidate the search asked about, and how it was answered.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub question_id: String,
    pub pose: Pose2D,
    /// `pending`, `yes`, `no`, `withdrawn`.
    pub answer: String,
}

/// Service health as pages see it.
#[derive(Debug, Clone, Serialize)]
pub struct HealthView {
    pub service: String,
    pub alive: bool,
    /// `Ready`, `Degraded`, ... from the service's health topic; `unknown` before the first.
    pub state: String,
    pub detail: String,
    pub rejected_messages: u64,
}

struct Pending {
    view: QuestionView,
    crop_png: Option<Vec<u8>>,
    reply: Option<oneshot::Sender<OperatorAnswer>>,
}

#[derive(Default)]
struct Live {
    robot: Option<RobotState>,
    robot_at: Option<Instant>,
    robot_sent: Option<Instant>,
    mission: Option<MissionStatus>,
    /// A mission this console started whose first status has not arrived yet.
    started: Option<(String, Instant)>,
    events: VecDeque<MissionEvent>,
    health: BTreeMap<String, ServiceHealth>,
    alive: Vec<String>,
    camera: Option<Arc<CameraFrame>>,
    camera_seq: u64,
    detections: Vec<BoundingBox>,
    candidates: Vec<Candidate>,
    questions: HashMap<String, Pending>,
    /// Why recent questions closed (for a clear "already answered" reply).
    closed: VecDeque<(String, String)>,
    /// Questions dropped unanswered because [`MAX_PENDING_QUESTIONS`] were pending.
    questions_dropped: u64,
}

/// Questions pending at once; a newer one drops the oldest (its asker is told at once). The
/// search asks one at a time per mission: more than this is a flood, not an operator's queue.
pub const MAX_PENDING_QUESTIONS: usize = 16;
/// How long a mission started here stands in for its missing first status.
const STARTED_GRACE: Duration = Duration::from_secs(5);
/// Candidate markers kept for the map view.
const MAX_CANDIDATES: usize = 256;
const DROPPED: &str = "dropped: too many questions pending";

/// Why an answer did not count.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AnswerError {
    #[error("question {0} was already answered ({1})")]
    Closed(String, String),
    #[error("no question {0}")]
    Unknown(String),
}

/// The console's live picture of the system.
pub struct Hub {
    live: Mutex<Live>,
    updates: broadcast::Sender<Arc<str>>,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").finish_non_exhaustive()
    }
}

impl Default for Hub {
    fn default() -> Self {
        Self::new()
    }
}

fn update(kind: &str, data: serde_json::Value) -> Arc<str> {
    Arc::from(json!({ "type": kind, "data": data }).to_string())
}

impl Hub {
    pub fn new() -> Self {
        Self { live: Mutex::new(Live::default()), updates: broadcast::channel(512).0 }
    }

    fn live(&self) -> std::sync::MutexGuard<'_, Live> {
        self.live.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn send(&self, msg: Arc<str>) {
        // No page listening is fine.
        let _ = self.updates.send(msg);
    }

    /// Updates as JSON text (`{"type": ..., "data": ...}`), for one page.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.updates.subscribe()
    }

    pub fn on_robot(&self, state: RobotState) {
        let now = Instant::now();
        let mut live = self.live();
        let due = live.robot_sent.is_none_or(|t| now - t >= ROBOT_UPDATE_PERIOD)
            || live.robot.as_ref().is_some_and(|r| r.estopped != state.estopped);
        let msg = due.then(|| update("robot", robot_json(&state, false)));
        live.robot = Some(state);
        live.robot_at = Some(now);
        if due {
            live.robot_sent = Some(now);
        }
        drop(live);
        if let Some(m) = msg {
            self.send(m);
        }
    }

    /// The latest robot state if it is fresh.
    pub fn robot(&self) -> Option<RobotState> {
        let live = self.live();
        live.robot.clone().filter(|_| live.robot_at.is_some_and(|t| t.elapsed() < ROBOT_STALE))
    }

    pub fn on_status(&self, status: MissionStatus) {
        let terminal =
            matches!(status.phase, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled);
        let msg = update("mission", json!(status));
        let mission_id = status.mission_id.clone();
        {
            let mut live = self.live();
            if live.started.as_ref().is_some_and(|(id, _)| *id == mission_id) {
                live.started = None;
            }
            live.mission = Some(status);
        }
        self.send(msg);
        if terminal {
            self.withdraw(|q| q.mission_id == mission_id, "the mission ended");
        }
    }

    /// The current (or last) mission.
    pub fn mission(&self) -> Option<MissionStatus> {
        self.live().mission.clone()
    }

    /// The search accepted a mission started here. Its status is published, not replied, so
    /// it can reach the hub after the operator's next click: until then (or for
    /// [`STARTED_GRACE`]) that click is about this mission.
    pub fn on_started(&self, mission_id: &str) {
        self.live().started = Some((mission_id.to_owned(), Instant::now()));
    }

    /// The mission the buttons act on: one just started here, else the current (or last) one.
    pub fn mission_id(&self) -> Option<String> {
        let live = self.live();
        match &live.started {
            Some((id, at)) if at.elapsed() < STARTED_GRACE => Some(id.clone()),
            _ => live.mission.as_ref().map(|m| m.mission_id.clone()),
        }
    }

    pub fn on_event(&self, event: MissionEvent) {
        // The search takes the first answer from any console: when it reports an answer, a
        // question still pending here was answered elsewhere.
        if matches!(event.kind, EventKind::OperatorAnswer | EventKind::FalseDetection | EventKind::OperatorTimeout) {
            let (mission, stamp) = (event.mission_id.clone(), event.stamp_ns);
            self.withdraw(|q| q.mission_id == mission && q.asked_ns < stamp, "answered elsewhere");
        }
        let msg = update("event", json!(event));
        {
            let mut live = self.live();
            live.events.push_back(event);
            while live.events.len() > EVENT_HISTORY {
                live.events.pop_front();
            }
        }
        self.send(msg);
    }

    pub fn on_health(&self, health: ServiceHealth) {
        let msg = {
            let mut live = self.live();
            live.health.insert(health.service.clone(), health);
            update("health", json!(health_views(&live)))
        };
        self.send(msg);
    }

    pub fn on_alive(&self, alive: Vec<String>) {
        let msg = {
            let mut live = self.live();
            live.alive = alive;
            update("health", json!(health_views(&live)))
        };
        self.send(msg);
    }

    /// Whether `service`'s liveliness token is visible.
    pub fn is_alive(&self, service: &str) -> bool {
        self.live().alive.iter().any(|s| s == service)
    }

    pub fn on_camera(&self, frame: Arc<CameraFrame>) {
        let msg = {
            let mut live = self.live();
            live.camera_seq += 1;
            let m = json!({ "seq": live.camera_seq, "width": frame.image.width, "height": frame.image.height });
            live.camera = Some(frame);
            update("camera", m)
        };
        self.send(msg);
    }

    /// The latest camera frame and its sequence number.
    pub fn camera(&self) -> Option<(u64, Arc<CameraFrame>)> {
        let live = self.live();
        live.camera.clone().map(|c| (live.camera_seq, c))
    }

    pub fn on_detections(&self, camera_seq: u64, boxes: Vec<BoundingBox>) {
        let msg = update("detections", json!({ "seq": camera_seq, "boxes": boxes }));
        self.live().detections = boxes;
        self.send(msg);
    }

    /// A question from the search; returns where its answer will arrive.
    pub fn ask(&self, q: &OperatorQuestion) -> oneshot::Receiver<OperatorAnswer> {
        let (tx, rx) = oneshot::channel();
        let view = QuestionView {
            question_id: q.question_id.clone(),
            mission_id: q.mission_id.clone(),
            appearance: q.appearance.clone(),
            score: q.score,
            evidence: q.evidence.clone(),
            candidate_pose: q.candidate_pose,
            asked_ns: socrates_proto::now_ns(),
        };
        let msg = update("question", json!(view));
        // Decoding and shrinking a large crop takes a while: not under the lock every page reads.
        let crop_png = crate::images::crop_png(&q.crop);
        let mut dropped = Vec::new();
        {
            let mut live = self.live();
            if let Some(p) = q.candidate_pose {
                live.candidates.retain(|c| c.question_id != q.question_id);
                live.candidates.push(Candidate {
                    question_id: q.question_id.clone(),
                    pose: p,
                    answer: "pending".into(),
                });
            }
            if live.candidates.len() > MAX_CANDIDATES {
                let extra = live.candidates.len() - MAX_CANDIDATES;
                live.candidates.drain(..extra);
            }
            live.questions.insert(q.question_id.clone(), Pending { view, crop_png, reply: Some(tx) });
            while live.questions.len() > MAX_PENDING_QUESTIONS {
                let Some(oldest) =
                    live.questions.values().min_by_key(|p| p.view.asked_ns).map(|p| p.view.question_id.clone())
                else {
                    break;
                };
                // Its reply channel goes with it: the asker hears "withdrawn" at once.
                live.questions.remove(&oldest);
                live.questions_dropped += 1;
                close(&mut live, &oldest, DROPPED, "withdrawn");
                dropped.push(oldest);
            }
        }
        self.send(msg);
        for id in dropped {
            tracing::warn!(question = %id, "operator question dropped: more than {MAX_PENDING_QUESTIONS} pending");
            self.send(update("question_closed", json!({ "question_id": id, "why": DROPPED })));
        }
        rx
    }

    /// The operator's answer: counts only if the question is still open.
    pub fn answer(&self, question_id: &str, is_target: bool, operator: &str) -> Result<(), AnswerError> {
        let mut live = self.live();
        let Some(mut pending) = live.questions.remove(question_id) else {
            return Err(match live.closed.iter().find(|(id, _)| id == question_id) {
                Some((id, why)) => AnswerError::Closed(id.clone(), why.clone()),
                None => AnswerError::Unknown(question_id.to_owned()),
            });
        };
        let reply = pending.reply.take();
        let answer = OperatorAnswer { question_id: question_id.to_owned(), is_target, operator: operator.to_owned() };
        let sent = reply.is_some_and(|r| r.send(answer).is_ok());
        let why = if sent {
            format!("{} by {operator}", if is_target { "yes" } else { "no" })
        } else {
            "the search stopped waiting".to_owned()
        };
        close(
            &mut live,
            question_id,
            &why,
            if sent {
                if is_target {
                    "yes"
                } else {
                    "no"
                }
            } else {
                "withdrawn"
            },
        );
        drop(live);
        self.send(update("question_closed", json!({ "question_id": question_id, "why": why })));
        if sent {
            Ok(())
        } else {
            Err(AnswerError::Closed(question_id.to_owned(), why))
        }
    }

    /// Closes pending questions that match `which` without an answer.
    pub fn withdraw(&self, which: impl Fn(&QuestionView) -> bool, why: &str) {
        let ids: Vec<String> = {
            let mut live = self.live();
            let ids: Vec<String> =
                live.questions.values().filter(|p| which(&p.view)).map(|p| p.view.question_id.clone()).collect();
            for id in &ids {
                live.questions.remove(id);
                close(&mut live, id, why, "withdrawn");
            }
            ids
        };
        for id in ids {
            self.send(update("question_closed", json!({ "question_id": id, "why": why })));
        }
    }

    /// The crop of a pending question, PNG.
    pub fn crop(&self, question_id: &str) -> Option<Vec<u8>> {
        self.live().questions.get(question_id).and_then(|p| p.crop_png.clone())
    }

    /// Everything a page needs when it (re)connects.
    pub fn snapshot(&self) -> serde_json::Value {
        let live = self.live();
        let stale = live.robot_at.is_none_or(|t| t.elapsed() >= ROBOT_STALE);
        let mut questions: Vec<&QuestionView> = live.questions.values().map(|p| &p.view).collect();
        questions.sort_by_key(|q| q.asked_ns);
        json!({
            "robot": live.robot.as_ref().map(|r| robot_json(r, stale)),
            "mission": live.mission,
            "events": live.events,
            "health": health_views(&live),
            "camera": live.camera.as_ref().map(|c| json!({ "seq": live.camera_seq, "width": c.image.width, "height": c.image.height })),
            "detections": { "seq": live.camera_seq, "boxes": live.detections },
            "candidates": live.candidates,
            "questions": questions,
            "questions_dropped": live.questions_dropped,
        })
    }

    /// Pending question ids, oldest first.
    pub fn pending_questions(&self) -> Vec<String> {
        let live = self.live();
        let mut q: Vec<&QuestionView> = live.questions.values().map(|p| &p.view).collect();
        q.sort_by_key(|q| q.asked_ns);
        q.into_iter().map(|q| q.question_id.clone()).collect()
    }

    /// Publishes the robot's staleness when it changes (called periodically).
    pub fn tick(&self) {
        let msg = {
            let live = self.live();
            match (&live.robot, live.robot_at) {
                (Some(r), Some(t)) if t.elapsed() >= ROBOT_STALE => Some(update("robot", robot_json(r, true))),
                _ => None,
            }
        };
        if let Some(m) = msg {
            self.send(m);
        }
    }
}

fn close(live: &mut Live, id: &str, why: &str, answer: &str) {
    if let Some(c) = live.candidates.iter_mut().find(|c| c.question_id == id) {
        c.answer = answer.to_owned();
    }
    live.closed.push_back((id.to_owned(), why.to_owned()));
    while live.closed.len() > 64 {
        live.closed.pop_front();
    }
}

fn robot_json(r: &RobotState, stale: bool) -> serde_json::Value {
    json!({
        "pose": r.pose,
        "velocity": r.velocity,
        "estopped": r.estopped,
        "command_fresh": r.command_fresh,
        "bumped": r.bumped,
        "driver": r.driver.map(|d| d.name()),
        "refused_commands": r.refused_commands,
        "blocked_m": r.blocked_m,
        "odometer_m": r.odometer_m,
        "backend": r.backend,
        "stale": stale,
    })
}

/// Every service, alive or not, with its last health report.
fn health_views(live: &Live) -> Vec<HealthView> {
    socrates_proto::Service::ALL
        .iter()
        .filter(|s| **s != socrates_proto::Service::Cli)
        .map(|s| {
            let name = s.name();
            let alive = live.alive.iter().any(|a| a == name);
            let h = live.health.get(name);
            HealthView {
                service: name.to_owned(),
                alive,
                state: h.map_or_else(|| "unknown".to_owned(), |h| format!("{:?}", h.state)),
                detail: h.map(|h| h.detail.clone()).unwrap_or_default(),
                rejected_messages: h.map_or(0, |h| h.rejected_messages),
            }
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use socrates_proto::{Image, ImageEncoding};

    fn question(id: &str) -> OperatorQuestion {
        OperatorQuestion {
            question_id: id.into(),
            mission_id: "m".into(),
            appearance: "a red shirt".into(),
            crop: Image { encoding: ImageEncoding::Rgb8, width: 2, height: 2, data: vec![200; 12] },
            score: 0.8,
            evidence: vec![],
            candidate_pose: Some(Pose2D::new(1.0, 2.0, 0.0)),
        }
    }

    fn status(mission_id: &str, phase: MissionPhase) -> MissionStatus {
        MissionStatus {
            mission_id: mission_id.into(),
            phase,
            prior_source: None,
            prior: vec![],
            path_length_m: 0.0,
            false_detections: 0,
            waypoints: vec![],
            plan: vec![],
            stamp_ns: 0,
        }
    }

    #[test]
    fn exactly_one_answer_counts() {
        let hub = Hub::new();
        let mut rx = hub.ask(&question("q1"));
        assert!(hub.crop("q1").is_some_and(|png| png.starts_with(b"\x89PNG")));
        hub.answer("q1", true, "ada").unwrap();
        match hub.answer("q1", false, "bob") {
            Err(AnswerError::Closed(_, why)) => assert!(why.contains("yes by ada"), "{why}"),
            other => panic!("{other:?}"),
        }
        let got = rx.try_recv().unwrap();
        assert!(got.is_target);
        assert_eq!(got.operator, "ada");
        assert_eq!(hub.answer("q9", true, "ada"), Err(AnswerError::Unknown("q9".into())));
    }

    #[test]
    fn questions_are_withdrawn_when_answered_elsewhere_or_the_mission_ends() {
        let hub = Hub::new();
        let _rx1 = hub.ask(&question("q1"));
        hub.on_event(MissionEvent {
            mission_id: "m".into(),
            severity: socrates_proto::Severity::Info,
            kind: EventKind::OperatorAnswer,
            message: "console-2: yes".into(),
            pose: None,
            person: None,
            stamp_ns: socrates_proto::now_ns() + 1,
        });
        assert!(hub.pending_questions().is_empty());
        let _rx2 = hub.ask(&question("q2"));
        assert_eq!(hub.pending_questions(), vec!["q2".to_owned()]);
        let mut status = status("m", MissionPhase::Cancelled);
        hub.on_status(status.clone());
        assert!(hub.pending_questions().is_empty());
        assert!(matches!(hub.answer("q2", true, "x"), Err(AnswerError::Closed(_, _))));
        status.phase = MissionPhase::Idle;
        hub.on_status(status);
        assert_eq!(hub.snapshot()["candidates"].as_array().unwrap().len(), 2);
    }

    /// A mission's first status is published, so it can arrive after the operator's next click:
    /// the buttons act on the mission just started, then on whatever the status says.
    #[test]
    fn the_buttons_act_on_a_mission_just_started_before_its_status_arrives() {
        let hub = Hub::new();
        assert_eq!(hub.mission_id(), None);
        let status = |id: &str| status(id, MissionPhase::Idle);
        hub.on_status(status("old"));
        hub.on_started("new");
        assert_eq!(hub.mission_id().as_deref(), Some("new"));
        // A late status of the old mission does not take the buttons back.
        hub.on_status(status("old"));
        assert_eq!(hub.mission_id().as_deref(), Some("new"));
        hub.on_status(status("new"));
        assert_eq!(hub.mission_id().as_deref(), Some("new"));
        // Another console's newer mission: once ours has reported, the status decides.
        hub.on_status(status("other"));
        assert_eq!(hub.mission_id().as_deref(), Some("other"));
    }

    /// A flood of questions: the oldest beyond the bound are dropped, their askers told at once
    /// and the count reported; a big crop is kept as a small PNG.
    #[test]
    fn pending_questions_are_bounded_and_big_crops_kept_small() {
        let hub = Hub::new();
        let mut receivers = Vec::new();
        for k in 0..MAX_PENDING_QUESTIONS + 4 {
            let mut q = question(&format!("q{k:02}"));
            if k == 10 {
                q.crop =
                    Image { encoding: ImageEncoding::Rgb8, width: 2000, height: 1000, data: vec![90; 2000 * 1000 * 3] };
            }
            receivers.push(hub.ask(&q));
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        let pending = hub.pending_questions();
        assert_eq!(pending.len(), MAX_PENDING_QUESTIONS);
        assert_eq!(pending.first().map(String::as_str), Some("q04"), "the oldest four go");
        for rx in &mut receivers[..4] {
            assert!(matches!(rx.try_recv(), Err(oneshot::error::TryRecvError::Closed)));
        }
        assert!(matches!(receivers[4].try_recv(), Err(oneshot::error::TryRecvError::Empty)));
        assert_eq!(hub.snapshot()["questions_dropped"], 4);
        match hub.answer("q00", true, "ada") {
            Err(AnswerError::Closed(_, why)) => assert!(why.contains("too many questions pending"), "{why}"),
            other => panic!("{other:?}"),
        }
        let png = hub.crop("q10").unwrap();
        let small = image::load_from_memory(&png).unwrap();
        assert_eq!((small.width(), small.height()), (480, 240));
    }
}
