//! What the mission needs from the world: the robot (state, drive, turn), the camera, the
//! perception service and the operator, plus somewhere to report status and events.
//!
//! Two implementations run the same mission code:
//! - [`ZenohPlatform`]: the real thing over Zenoh (the robot service, the perception service,
//!   whoever answers the operator query), in real time;
//! - `socrates_sim::FastSim`: fast-forward for the benchmark (in the `sim/` crate, so the
//!   search links no simulator).

use std::time::Duration;

use socrates_map::PERSON_RADIUS_M;
use socrates_nav::{NavError, Navigator};
use socrates_proto::keys::Service;
use socrates_proto::EventKind;
use socrates_proto::{
    AppearanceAnswer, ApproachCommand, ApproachReply, ApproachRequest, BoundingBox, CameraFrame, Gaze, Keys,
    MissionEvent, MissionStatus, OperatorAnswer, OperatorQuestion, PerceptionInput, PerceptionReply, PerceptionRequest,
    PersonDetection, Pose2D, RobotState,
};
use socrates_runtime::{CancellationToken, Latest, Node, Publisher, QueryError, RuntimeError};
use tokio::sync::watch;

/// Why the platform could not do what the mission asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlatformError {
    /// The goal cannot be reached; the mission picks another.
    #[error("unreachable: {0}")]
    Unreachable(String),
    #[error("cancelled")]
    Cancelled,
    /// Perception failed for this request; the mission carries on without it.
    #[error("perception: {0}")]
    Perception(String),
    /// The robot cannot go on (E-stopped, no state).
    #[error("robot: {0}")]
    Robot(String),
}

/// The world as a mission sees it. Calls are sequential; an implementation may block inside a
/// call (pause) but must return [`PlatformError::Cancelled`] promptly when cancelled.
#[allow(async_fn_in_trait)]
pub trait Platform {
    async fn state(&mut self) -> Result<RobotState, PlatformError>;
    /// Drives to `goal` along a planned path.
    async fn go_to(&mut self, goal: (f64, f64)) -> Result<Pose2D, PlatformError>;
    /// Turns in place to `heading` (radians, map frame).
    async fn turn_to(&mut self, heading: f64) -> Result<Pose2D, PlatformError>;
    /// A camera frame taken after the robot stopped moving.
    async fn capture(&mut self) -> Result<CameraFrame, PlatformError>;
    async fn detect(&mut self, frame: &CameraFrame) -> Result<Vec<PersonDetection>, PlatformError>;
    async fn appearance(
        &mut self,
        frame: &CameraFrame,
        person: Option<BoundingBox>,
        text: &str,
    ) -> Result<AppearanceAnswer, PlatformError>;
    /// "Is this the person?"; `None` when nobody answered within `timeout`.
    async fn ask(
        &mut self,
        question: OperatorQuestion,
        timeout: Duration,
    ) -> Result<Option<OperatorAnswer>, PlatformError>;
    async fn status(&mut self, status: &MissionStatus);
    async fn event(&mut self, event: MissionEvent);
}

/// Camera height assumed when a frame has no depth (the simulator's camera: 1.0 m).
pub const CAMERA_HEIGHT_M: f64 = 1.0;

/// Where the person in `bbox` stands (map frame): depth from the depth image (median over the
/// box's centre: their front surface, plus a radius), else from where the box meets the floor
/// (pinhole, camera at [`CAMERA_HEIGHT_M`]), else from the box height (a 1.7 m person), plus
/// half a radius; bearing from the box centre.
pub fn locate(frame: &CameraFrame, bbox: &BoundingBox) -> Option<(f64, f64)> {
    let k = &frame.intrinsics;
    let (u, v_bottom) = (f64::from(bbox.x1 + bbox.x2) / 2.0, f64::from(bbox.y2));
    let from_depth = frame.depth.as_ref().and_then(|d| {
        let (w, h) = (d.width as usize, d.height as usize);
        let (bw, bh) = (bbox.width().max(1.0), bbox.height().max(1.0));
        let x0 = ((bbox.x1 + 0.3 * bw).max(0.0) as usize).min(w);
        let x1 = ((bbox.x2 - 0.3 * bw).max(0.0) as usize).min(w);
        let y0 = ((bbox.y1 + 0.3 * bh).max(0.0) as usize).min(h);
        let y1 = ((bbox.y2 - 0.3 * bh).max(0.0) as usize).min(h);
        let mut z: Vec<u16> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .filter_map(|(x, y)| d.millimetres.get(y * w + x).copied())
            .filter(|&mm| mm > 0)
            .collect();
        if z.is_empty() {
            return None;
        }
        let mid = z.len() / 2;
        let (_, m, _) = z.select_nth_unstable(mid);
        Some(f64::from(*m) / 1000.0)
    });
    let image_bottom = 2.0 * k.cy;
    // To the person's centre: depth sees their front surface, a radius before it; the box's
    // foot line and height say roughly where they stand, half a radius before it.
    let (z, to_centre) = match from_depth {
        Some(z) => (z, PERSON_RADIUS_M),
        None => (
            (v_bottom < image_bottom - 2.0 && v_bottom > k.cy + 1.0)
                .then(|| k.fy * CAMERA_HEIGHT_M / (v_bottom - k.cy))
                .or_else(|| (bbox.height() > 1.0).then(|| k.fy * 1.7 / f64::from(bbox.height())))?,
            PERSON_RADIUS_M * 0.5,
        ),
    };
    if !z.is_finite() || z <= 0.0 {
        return None;
    }
    let z = z + to_centre;
    let lateral = z * (k.cx - u) / k.fx;
    let p = frame.pose;
    let (c, s) = (p.theta.cos(), p.theta.sin());
    Some((p.x + z * c - lateral * s, p.y + z * s + lateral * c))
}

// ---------------------------------------------------------------- Zenoh

/// Pause state of a running mission, set by the search service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Control {
    #[default]
    Run,
    Pause,
}

/// How long a mission waits for a liveliness token (perception's, an operator's) before it asks
/// again anyway.
const LIVELINESS_RETRY: Duration = Duration::from_secs(5);

/// Time limits of [`ZenohPlatform`].
#[derive(Debug, Clone, Copy)]
pub struct ZenohTimeouts {
    pub perception: Duration,
    /// Per navigation leg.
    pub leg: Duration,
    pub turn: Duration,
    pub frame: Duration,
    /// The whole approach, once the person is confirmed.
    pub approach: Duration,
}

impl Default for ZenohTimeouts {
    fn default() -> Self {
        Self {
            perception: Duration::from_secs(10),
            leg: Duration::from_secs(120),
            turn: Duration::from_secs(15),
            frame: Duration::from_secs(5),
            approach: Duration::from_secs(180),
        }
    }
}

/// How often the search looks at the person while the approach walks up to them.
pub const FOLLOW_PERIOD: Duration = Duration::from_millis(500);
/// A person walks at most this fast (m/s): a sighting farther from the estimate than this
/// allows since the last one (plus [`FOLLOW_GATE_M`]) is someone else.
pub const FOLLOW_WALK_MPS: f64 = 1.5;
pub const FOLLOW_GATE_M: f64 = 0.6;
/// The approach is told of moves larger than this (it re-plans beyond 0.4 m).
pub const FOLLOW_REPORT_M: f64 = 0.3;
/// A person out of sight is assumed to have walked on at most this far.
pub const FOLLOW_PREDICT_M: f64 = 3.0;

/// The approach's target as the search keeps seeing them: the sighting nearest where they
/// should be by now (the last estimate moved on at their walking velocity), if a walker could
/// have got there; a move of [`FOLLOW_REPORT_M`] is reported with the person facing the way
/// they walked.
#[derive(Debug, Clone)]
pub struct Follow {
    /// What the approach was last told.
    told: Pose2D,
    /// The latest estimate and when it was seen (ns; 0 before any sighting).
    at: (f64, f64),
    seen_ns: u64,
    /// Their walking velocity, m/s (smoothed over sightings).
    velocity: (f64, f64),
}

impl Follow {
    pub fn new(person: Pose2D) -> Self {
        Self { told: person, at: (person.x, person.y), seen_ns: 0, velocity: (0.0, 0.0) }
    }

    /// What the approach was last told.
    pub fn told(&self) -> Pose2D {
        self.told
    }

    /// Where they should be at `now_ns`: the last sighting moved on at their velocity, at most
    /// [`FOLLOW_PREDICT_M`] (people stop).
    pub fn predicted(&self, now_ns: u64) -> (f64, f64) {
        if self.seen_ns == 0 {
            return self.at;
        }
        let dt = now_ns.saturating_sub(self.seen_ns) as f64 * 1e-9;
        let (dx, dy) = (self.velocity.0 * dt, self.velocity.1 * dt);
        let scale = (FOLLOW_PREDICT_M / dx.hypot(dy).max(1e-9)).min(1.0);
        (self.at.0 + dx * scale, self.at.1 + dy * scale)
    }

    /// When they were last seen (ns since the epoch; 0: not since the approach began).
    pub fn seen_ns(&self) -> u64 {
        self.seen_ns
    }

    /// Where they were last seen.
    pub fn last_seen(&self) -> (f64, f64) {
        self.at
    }

    /// Takes the people seen in one frame (map positions) at `stamp_ns`.
    pub fn sighting(&mut self, seen: &[(f64, f64)], stamp_ns: u64) -> Option<Pose2D> {
        let dt = if self.seen_ns == 0 { 1.0 } else { stamp_ns.saturating_sub(self.seen_ns) as f64 * 1e-9 };
        let gate = FOLLOW_GATE_M + FOLLOW_WALK_MPS * dt.min(5.0);
        let expected = self.predicted(stamp_ns);
        let (x, y) = seen
            .iter()
            .copied()
            .map(|p| (p, (p.0 - expected.0).hypot(p.1 - expected.1)))
            .filter(|&(_, d)| d <= gate)
            .min_by(|a, b| a.1.total_cmp(&b.1))?
            .0;
        if self.seen_ns != 0 && dt > 0.05 {
            let v = ((x - self.at.0) / dt, (y - self.at.1) / dt);
            self.velocity = (0.5 * (self.velocity.0 + v.0), 0.5 * (self.velocity.1 + v.1));
        }
        self.at = (x, y);
        self.seen_ns = stamp_ns;
        let (dx, dy) = (x - self.told.x, y - self.told.y);
        if dx.hypot(dy) < FOLLOW_REPORT_M {
            return None;
        }
        self.told = Pose2D::new(x, y, dy.atan2(dx));
        Some(self.told)
    }
}

/// The mission's world over Zenoh.
#[derive(Debug)]
pub struct ZenohPlatform {
    node: Node,
    keys: Keys,
    nav: Navigator,
    camera: Latest<CameraFrame>,
    status_pub: Publisher<MissionStatus>,
    event_pub: Publisher<MissionEvent>,
    control: watch::Receiver<Control>,
    cancel: CancellationToken,
    timeouts: ZenohTimeouts,
    last_status: Option<MissionStatus>,
    mission_id: String,
    /// Cancelled just before a final status (succeeded, failed, cancelled) is published.
    ended: CancellationToken,
    /// Every robot position seen while driving (for plots).
    pub trajectory: Vec<(f64, f64)>,
}

impl ZenohPlatform {
    pub async fn new(
        node: &Node,
        keys: &Keys,
        map: std::sync::Arc<socrates_map::AnnotatedMap>,
        mission_id: String,
        control: watch::Receiver<Control>,
        cancel: CancellationToken,
        timeouts: ZenohTimeouts,
    ) -> Result<Self, PlatformError> {
        let robot = |e: &dyn std::fmt::Display| PlatformError::Robot(e.to_string());
        let nav = Navigator::new(node, keys, map).await.map_err(|e| robot(&e))?;
        let camera = node.latest::<CameraFrame>(keys.camera()).await.map_err(|e| robot(&e))?;
        let status_pub = node.publisher::<MissionStatus>(keys.mission_status()).await.map_err(|e| robot(&e))?;
        let event_pub = node.publisher::<MissionEvent>(keys.mission_events()).await.map_err(|e| robot(&e))?;
        Ok(Self {
            node: node.clone(),
            keys: keys.clone(),
            nav,
            camera,
            status_pub,
            event_pub,
            control,
            cancel,
            timeouts,
            last_status: None,
            mission_id,
            ended: CancellationToken::new(),
            trajectory: Vec::new(),
        })
    }

    /// `ended` is cancelled just before a final status is published (so whoever waits for the
    /// mission's end knows it as soon as anyone who sees that status can).
    pub fn ends(mut self, ended: CancellationToken) -> Self {
        self.ended = ended;
        self
    }

    /// Blocks while the mission is paused (the robot stands still: the navigator sends nothing
    /// and the deadman stops it); errors when cancelled.
    async fn gate(&mut self) -> Result<(), PlatformError> {
        if self.cancel.is_cancelled() {
            return Err(PlatformError::Cancelled);
        }
        if *self.control.borrow() == Control::Run {
            return Ok(());
        }
        self.nav.stop().await;
        if let Some(mut s) = self.last_status.clone() {
            s.phase = socrates_proto::MissionPhase::Paused;
            s.stamp_ns = socrates_proto::now_ns();
            let _ = self.status_pub.put(&s).await;
        }
        loop {
            tokio::select! {
                _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
                changed = self.control.changed() => {
                    if changed.is_err() || *self.control.borrow() == Control::Run {
                        break;
                    }
                }
            }
        }
        if let Some(s) = self.last_status.clone() {
            let _ = self.status_pub.put(&s).await;
        }
        Ok(())
    }

    fn nav_error(e: NavError) -> PlatformError {
        match e {
            NavError::Cancelled => PlatformError::Cancelled,
            NavError::Unreachable(p) => PlatformError::Unreachable(p.to_string()),
            NavError::Timeout(t) => PlatformError::Unreachable(format!("not reached within {t:?}")),
            other => PlatformError::Robot(other.to_string()),
        }
    }

    /// One perception query; when the service is down, waits for its liveliness token and
    /// asks again (the mission carries on once it is back).
    async fn perceive(&mut self, req: PerceptionRequest) -> Result<PerceptionReply, PlatformError> {
        let mut warned = false;
        loop {
            self.gate().await?;
            let query = self.node.query::<PerceptionRequest, PerceptionReply>(
                self.keys.svc_perception(),
                &req,
                self.timeouts.perception,
            );
            let reply = tokio::select! {
                _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
                r = query => r,
            };
            match reply {
                Ok(r) => return Ok(r.msg),
                Err(QueryError::NoReply) => {
                    if !warned {
                        warned = true;
                        self.warn(EventKind::PerceptionDown, "perception is not answering: waiting for it".into())
                            .await;
                    }
                    // The token is a hint and the query is the truth: ask again at least every
                    // few seconds even when no token shows up.
                    tokio::select! {
                        _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
                        r = self.node.wait_for(Service::Perception, LIVELINESS_RETRY) => match r {
                            Ok(()) | Err(RuntimeError::Timeout(_)) => {}
                            Err(e) => return Err(PlatformError::Perception(e.to_string())),
                        }
                    }
                    // A fresh token may precede the queryable by a moment (zenoh#2767).
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Err(e) => return Err(PlatformError::Perception(e.to_string())),
            }
        }
    }

    /// The last mission status published.
    pub fn last_status(&self) -> Option<&MissionStatus> {
        self.last_status.as_ref()
    }

    /// Head yaw of the person in `bbox`; `None` when no face is visible.
    pub async fn gaze(&mut self, frame: &CameraFrame, person: BoundingBox) -> Result<Option<Gaze>, PlatformError> {
        let req = PerceptionRequest::Gaze { inputs: vec![Self::input(frame)], person: Some(person) };
        match self.perceive(req).await? {
            PerceptionReply::Gaze(mut v) if v.len() == 1 => {
                v.remove(0).map_err(|e| PlatformError::Perception(format!("{:?}: {}", e.kind, e.message)))
            }
            PerceptionReply::Refused(e) => Err(PlatformError::Perception(format!("{:?}: {}", e.kind, e.message))),
            other => Err(PlatformError::Perception(format!("unexpected reply {other:?}"))),
        }
    }

    /// One sentence about the person in `bbox`.
    pub async fn caption(
        &mut self,
        frame: &CameraFrame,
        person: BoundingBox,
        area: Option<String>,
    ) -> Result<String, PlatformError> {
        let req = PerceptionRequest::Caption { inputs: vec![Self::input(frame)], person: Some(person), area };
        match self.perceive(req).await? {
            PerceptionReply::Caption(mut v) if v.len() == 1 => {
                v.remove(0).map_err(|e| PlatformError::Perception(format!("{:?}: {}", e.kind, e.message)))
            }
            PerceptionReply::Refused(e) => Err(PlatformError::Perception(format!("{:?}: {}", e.kind, e.message))),
            other => Err(PlatformError::Perception(format!("unexpected reply {other:?}"))),
        }
    }

    /// Asks the approach service to walk up to the person and waits until it has (an action);
    /// cancelling the mission cancels the approach. Meanwhile it keeps looking at the person
    /// and tells the approach where they went ([`Follow`]), so a target who walks is followed.
    pub async fn approach(
        &mut self,
        req: ApproachRequest,
        timeout: Duration,
        follow: &mut Follow,
    ) -> Result<ApproachReply, PlatformError> {
        let mission_id = req.mission_id.clone();
        let start = ApproachCommand::Start(req);
        let node = self.node.clone();
        let key = self.keys.svc_approach();
        let query = node.query::<ApproachCommand, ApproachReply>(key.clone(), &start, timeout);
        tokio::pin!(query);
        let cancel = self.cancel.clone();
        let mut look = tokio::time::interval(FOLLOW_PERIOD);
        look.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        look.tick().await;
        loop {
            tokio::select! {
                _ = cancel.cancelled() => {
                    let cancel = ApproachCommand::Cancel { mission_id };
                    let _ = node.query::<ApproachCommand, ApproachReply>(key, &cancel, Duration::from_secs(2)).await;
                    return Err(PlatformError::Cancelled);
                }
                r = &mut query => {
                    return r.map(|r| r.msg).map_err(|e| PlatformError::Robot(format!("approach service: {e}")));
                }
                _ = look.tick() => {}
            }
            // Cancellation is seen by the select above on the next turn.
            let Some(moved) = self.look_for(follow).await else { continue };
            let update = ApproachCommand::UpdatePerson { mission_id: mission_id.clone(), person: moved };
            match node.query::<ApproachCommand, ApproachReply>(key.clone(), &update, Duration::from_secs(2)).await {
                Ok(_) => tracing::debug!(?moved, "the person moved: told the approach"),
                Err(e) => tracing::warn!("could not tell the approach where the person went: {e}"),
            }
        }
    }

    /// One look at the person during the approach: `Some(pose)` when they were seen to have
    /// moved. A failed look (no frame, perception down) leaves the estimate as it was.
    pub async fn look_for(&mut self, follow: &mut Follow) -> Option<Pose2D> {
        let frame = match Platform::capture(self).await {
            Ok(f) => f,
            Err(e) => {
                tracing::debug!("no frame to follow the person: {e}");
                return None;
            }
        };
        let detections = match Platform::detect(self, &frame).await {
            Ok(d) => d,
            Err(e) => {
                tracing::debug!("no detections to follow the person: {e}");
                return None;
            }
        };
        let seen: Vec<(f64, f64)> = detections.iter().filter_map(|d| locate(&frame, &d.bbox)).collect();
        follow.sighting(&seen, frame.stamp_ns)
    }

    async fn warn(&mut self, kind: EventKind, message: String) {
        let pose = self.nav.robot_state(Duration::from_millis(100)).await.ok().map(|s| s.pose);
        let e = MissionEvent {
            mission_id: self.mission_id.clone(),
            severity: socrates_proto::Severity::Warning,
            kind,
            message,
            pose,
            person: None,
            stamp_ns: socrates_proto::now_ns(),
        };
        self.event(e).await;
    }

    fn input(frame: &CameraFrame) -> PerceptionInput {
        PerceptionInput { image: frame.image.clone(), sim_truth: frame.sim_truth.clone() }
    }
}

impl Platform for ZenohPlatform {
    async fn state(&mut self) -> Result<RobotState, PlatformError> {
        let s = tokio::select! {
            _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
            s = self.nav.robot_state(Duration::from_secs(5)) => s.map_err(Self::nav_error)?,
        };
        if s.estopped {
            return Err(PlatformError::Robot("the robot is E-stopped".into()));
        }
        Ok(s)
    }

    async fn go_to(&mut self, goal: (f64, f64)) -> Result<Pose2D, PlatformError> {
        loop {
            self.gate().await?;
            let pause = self.control.clone();
            let leg = self.cancel.child_token();
            let stop_on_pause = {
                let leg = leg.clone();
                let mut pause = pause;
                async move {
                    while *pause.borrow() == Control::Run {
                        if pause.changed().await.is_err() {
                            std::future::pending::<()>().await;
                        }
                    }
                    leg.cancel();
                }
            };
            let traj = &mut self.trajectory;
            let drive = self.nav.go_to(goal, self.timeouts.leg, &leg, |s| traj.push((s.pose.x, s.pose.y)));
            let r = tokio::select! {
                r = drive => r,
                () = stop_on_pause => Err(NavError::Cancelled),
            };
            match r {
                Ok(o) => return Ok(o.final_pose),
                // Paused mid-leg: wait, then drive on.
                Err(NavError::Cancelled) if !self.cancel.is_cancelled() => continue,
                Err(e) => return Err(Self::nav_error(e)),
            }
        }
    }

    async fn turn_to(&mut self, heading: f64) -> Result<Pose2D, PlatformError> {
        self.gate().await?;
        self.nav.turn_to(heading, self.timeouts.turn, &self.cancel).await.map_err(Self::nav_error)
    }

    async fn capture(&mut self) -> Result<CameraFrame, PlatformError> {
        self.gate().await?;
        let settled = socrates_proto::now_ns();
        let deadline = tokio::time::Instant::now() + self.timeouts.frame;
        loop {
            if let Some(f) = self.camera.get() {
                if f.msg.stamp_ns >= settled {
                    return Ok(f.msg.clone());
                }
            }
            tokio::select! {
                _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
                _ = tokio::time::sleep_until(deadline) => {
                    return Err(PlatformError::Robot(format!("no camera frame within {:?}", self.timeouts.frame)));
                }
                _ = self.camera.next() => {}
            }
        }
    }

    async fn detect(&mut self, frame: &CameraFrame) -> Result<Vec<PersonDetection>, PlatformError> {
        match self.perceive(PerceptionRequest::Detect { inputs: vec![Self::input(frame)] }).await? {
            PerceptionReply::Detect(mut v) if v.len() == 1 => {
                v.remove(0).map_err(|e| PlatformError::Perception(format!("{:?}: {}", e.kind, e.message)))
            }
            PerceptionReply::Refused(e) => Err(PlatformError::Perception(format!("{:?}: {}", e.kind, e.message))),
            other => Err(PlatformError::Perception(format!("unexpected reply {other:?}"))),
        }
    }

    async fn appearance(
        &mut self,
        frame: &CameraFrame,
        person: Option<BoundingBox>,
        text: &str,
    ) -> Result<AppearanceAnswer, PlatformError> {
        let req =
            PerceptionRequest::Appearance { inputs: vec![Self::input(frame)], person, appearance: text.to_owned() };
        match self.perceive(req).await? {
            PerceptionReply::Appearance(mut v) if v.len() == 1 => {
                v.remove(0).map_err(|e| PlatformError::Perception(format!("{:?}: {}", e.kind, e.message)))
            }
            PerceptionReply::Refused(e) => Err(PlatformError::Perception(format!("{:?}: {}", e.kind, e.message))),
            other => Err(PlatformError::Perception(format!("unexpected reply {other:?}"))),
        }
    }

    async fn ask(&mut self, q: OperatorQuestion, timeout: Duration) -> Result<Option<OperatorAnswer>, PlatformError> {
        self.gate().await?;
        let deadline = tokio::time::Instant::now() + timeout;
        let operators = self.node.watch_alive().await.ok();
        let mut announced = false;
        loop {
            let remaining = deadline.saturating_duration_since(tokio::time::Instant::now());
            if remaining.is_zero() {
                return Ok(None);
            }
            // Every console (and any other operator) gets the question; the first answer counts.
            let query = self.node.query_with_target::<OperatorQuestion, OperatorAnswer>(
                self.keys.svc_operator(),
                &q,
                remaining,
                zenoh::query::QueryTarget::All,
            );
            let r = tokio::select! {
                _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
                r = query => r,
            };
            match r {
                Ok(a) if a.msg.question_id == q.question_id => return Ok(Some(a.msg)),
                Ok(a) => {
                    tracing::warn!(got = %a.msg.question_id, want = %q.question_id, "answer to another question ignored");
                    return Ok(None);
                }
                // Nobody got the question (no operator connected), or the one that had it went
                // away (a console lost, or shut down): ask again when an operator is there.
                Err(QueryError::NoReply) | Err(QueryError::Remote(_)) => {}
                Err(e) => {
                    tracing::warn!("operator query failed: {e}");
                    return Ok(None);
                }
            }
            let Some(operators) = &operators else { return Ok(None) };
            if !announced {
                announced = true;
                let message = "no operator answered (none connected, or one went away): asking again when one connects";
                self.warn(EventKind::OperatorLost, message.into()).await;
            }
            let is_operator = |s: &Service| matches!(s, Service::Console | Service::Operator);
            let mut changes = operators.changes();
            // An operator still there (it replied with an error) must leave and come back, or
            // a second pass: never a busy loop.
            let present = changes.borrow_and_update().iter().any(is_operator);
            let wait = async {
                if present {
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
                loop {
                    if changes.borrow_and_update().iter().any(is_operator) {
                        return;
                    }
                    if changes.changed().await.is_err() {
                        return;
                    }
                }
            };
            tokio::select! {
                _ = self.cancel.cancelled() => return Err(PlatformError::Cancelled),
                _ = tokio::time::sleep_until(deadline) => return Ok(None),
                _ = wait => tracing::info!(question = %q.question_id, "an operator is there: asking again"),
                // A missed liveliness sample must not cost the whole operator timeout.
                _ = tokio::time::sleep(LIVELINESS_RETRY) => {}
            }
            // Its queryable is declared a moment after its token.
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }

    async fn status(&mut self, status: &MissionStatus) {
        self.last_status = Some(status.clone());
        use socrates_proto::MissionPhase::{Cancelled, Failed, Succeeded};
        if matches!(status.phase, Succeeded | Failed { .. } | Cancelled) {
            self.ended.cancel();
        }
        if let Err(e) = self.status_pub.put(status).await {
            tracing::warn!("publishing mission status: {e}");
        }
    }

    async fn event(&mut self, event: MissionEvent) {
        tracing::debug!(kind = %event.kind, "{}", event.message);
        if let Err(e) = self.event_pub.put(&event).await {
            tracing::warn!("publishing mission event: {e}");
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn following_takes_the_nearest_sighting_a_walker_could_reach_and_reports_real_moves() {
        let mut f = Follow::new(Pose2D::new(2.0, 0.0, 0.0));
        // Jitter under the report distance is not a move; someone 3 m off is someone else.
        assert_eq!(f.sighting(&[(2.0, 0.05), (5.0, 0.0)], S), None);
        // Half a second later they are 0.5 m on: reported, facing the way they walked (+y).
        let moved = f.sighting(&[(2.0, 0.55), (2.0, 2.5)], S + S / 2).unwrap();
        assert!((moved.x - 2.0).abs() < 1e-9 && (moved.y - 0.55).abs() < 1e-9, "{moved:?}");
        assert!((moved.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{moved:?}");
        // A stranger 2 m away a tenth of a second later is not them.
        assert_eq!(f.sighting(&[(2.1, 2.6)], S + S / 2 + S / 10), None);
        // Nobody in view: the estimate stays.
        assert_eq!(f.sighting(&[], 2 * S), None);
        // Out of sight they are expected to walk on at their pace (0.5 m/s, smoothed), at most
        // FOLLOW_PREDICT_M.
        let ahead = f.predicted(2 * S);
        assert!((ahead.1 - 0.8).abs() < 1e-9, "{ahead:?}");
        assert!((f.predicted(60 * S).1 - (0.55 + FOLLOW_PREDICT_M)).abs() < 1e-9);
        let next = f.sighting(&[(2.1, 1.0)], 2 * S).unwrap();
        assert!((next.y - 1.0).abs() < 1e-9);
        assert_eq!((f.seen_ns(), f.last_seen()), (2 * S, (2.1, 1.0)));
    }
}
