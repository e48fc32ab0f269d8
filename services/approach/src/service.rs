//! The approach service: answers `svc/approach` (an action: `Start` is answered when the
//! approach ends), plans on the combined reward and drives the robot with expiring velocity
//! commands until it is within reach, facing the person.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use socrates_llm::ChatClient;
use socrates_map::{AnnotatedMap, GridPlanner, ROBOT_RADIUS_M};
use socrates_proto::EventKind;
use socrates_proto::{
    ApproachCommand, ApproachMethod, ApproachReply, ApproachRequest, ApproachResult, CommandSource, Keys, MissionEvent,
    Pose2D, RobotState, Service, Severity, VelocityCommand,
};
use socrates_runtime::{CancellationToken, GoalError, GoalHandle, IncomingQuery, Node, RuntimeError, SingleGoalServer};
use tokio::sync::watch;

use crate::eval::Side;
use crate::exec::{facing_error, plan_approach, to_person_frame, ApproachConfig, ApproachError, Follower};
use crate::kd::{distil, prompt};
use crate::kdmrl::LearnedReward;
use crate::reward::{ApproachReward, W_R};

/// Velocity command period and lifetime: the robot stops by itself 300 ms after the last one.
const TICK: Duration = Duration::from_millis(100);
const COMMAND_TTL_MS: u32 = 300;
/// No progress for this long while driving: re-plan.
const STALL: Duration = Duration::from_secs(3);

#[derive(Debug, Clone)]
pub struct ApproachServiceConfig {
    pub maps_dir: PathBuf,
    pub approach: ApproachConfig,
    /// Give up after this long.
    pub timeout: Duration,
}

impl ApproachServiceConfig {
    pub fn new(maps_dir: impl Into<PathBuf>) -> Self {
        Self { maps_dir: maps_dir.into(), approach: ApproachConfig::default(), timeout: Duration::from_secs(120) }
    }
}

/// Runs the approach service until `shutdown`. `llm` gives the knowledge-distillation advice;
/// without it the approach plans on the learned reward alone and says so in its result.
pub async fn run(
    session: zenoh::Session,
    keys: Keys,
    config: ApproachServiceConfig,
    learned: Arc<LearnedReward>,
    llm: Option<ChatClient>,
    shutdown: CancellationToken,
) -> Result<(), RuntimeError> {
    let node = Node::new(session, keys.clone(), Service::Approach);
    let mut queries = node.queryable::<ApproachCommand, ApproachReply>(keys.svc_approach(), 16).await?;
    let mut lifecycle = node.start_service(shutdown.clone()).await?;
    lifecycle
        .ready(if llm.is_some() { "learned reward + LLM advice" } else { "learned reward alone (no LLM configured)" })
        .await?;
    let llm = Arc::new(llm);
    // The control of a running approach: where the person is now.
    let mut goals = SingleGoalServer::<watch::Sender<Pose2D>>::new();
    loop {
        let q = tokio::select! {
            _ = shutdown.cancelled() => break,
            q = queries.recv() => match q { Some(q) => q, None => break },
        };
        let span = tracing::info_span!("approach_command");
        q.follow(&span);
        let _g = span.enter();
        let refused = |e: GoalError| ApproachReply::Rejected { reason: refusal(e) };
        let reply = match q.msg.clone() {
            ApproachCommand::Start(req) => match goals.check_free().map_err(refused) {
                Err(busy) => busy,
                Ok(()) => match load_map(&config, &req.map) {
                    Err(reason) => ApproachReply::Rejected { reason },
                    Ok(map) => {
                        let (person_tx, person_rx) = watch::channel(req.person);
                        let mission_id = req.mission_id.clone();
                        let (node, keys, config, learned, llm) =
                            (node.clone(), keys.clone(), config.clone(), learned.clone(), llm.clone());
                        // The task answers the start when the approach ends.
                        let started = goals.start(mission_id, person_tx, move |goal| {
                            approach_task(node, keys, config, map, learned, llm, req, person_rx, goal, q)
                        });
                        if let Err(e) = started {
                            // Not reached: the check above found the server free, and nothing ran since.
                            tracing::error!("approach start refused after the check: {e}");
                        }
                        continue;
                    }
                },
            },
            ApproachCommand::UpdatePerson { mission_id, person } => match goals.get(&mission_id) {
                Ok(g) => {
                    g.control.send_replace(person);
                    ApproachReply::Ok
                }
                Err(e) => refused(e),
            },
            ApproachCommand::Cancel { mission_id } => match goals.cancel(&mission_id) {
                Ok(()) => ApproachReply::Ok,
                Err(e) => refused(e),
            },
        };
        if let Err(e) = q.reply(&reply).await {
            tracing::warn!("replying to an approach command: {e}");
        }
    }
    goals.shutdown().await;
    Ok(())
}

/// A refusal in the approach's words: the goals are missions.
fn refusal(e: GoalError) -> String {
    match e {
        GoalError::Busy(id) => format!("busy with mission {id}"),
        GoalError::NotRunning(id) => format!("no approach running for mission {id}"),
    }
}

fn load_map(config: &ApproachServiceConfig, name: &str) -> Result<Arc<AnnotatedMap>, String> {
    let name = name.trim();
    if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
        return Err(format!("bad map name {name:?}: give a folder name under the maps directory"));
    }
    AnnotatedMap::load(config.maps_dir.join(name)).map(Arc::new).map_err(|e| format!("map {name}: {e}"))
}

/// The reward for `req`, and a sentence saying which one it is.
pub async fn reward_for(
    learned: &LearnedReward,
    llm: Option<&ChatClient>,
    req: &ApproachRequest,
    robot_in_person_frame: (f64, f64),
) -> (Option<ApproachReward>, String) {
    let learned_only = |why: &str| (Some(ApproachReward::combine(learned, req.gaze, None, W_R)), why.to_owned());
    match req.method {
        ApproachMethod::Baseline => (None, "none: straight position control".to_owned()),
        ApproachMethod::Lfd => learned_only("learned reward (KDMRL)"),
        ApproachMethod::Kd | ApproachMethod::Hybrid => {
            let Some(client) = llm else {
                return learned_only("learned reward alone: no LLM configured for the advice");
            };
            let captions = if req.captions.is_empty() { vec!["a person".to_owned()] } else { req.captions.clone() };
            let mut answers = Vec::new();
            for c in &captions {
                match client.answers(&prompt(c, req.gaze)).await {
                    Ok((a, _)) => answers.extend(a),
                    Err(e) => return learned_only(&format!("learned reward alone: the LLM failed ({e})")),
                }
            }
            match distil(&learned.grid, &answers, robot_in_person_frame) {
                Ok(d) if req.method == ApproachMethod::Kd => (
                    Some(ApproachReward::distilled(learned.grid.clone(), &d)),
                    format!("distilled reward from {} answers", d.used_answers),
                ),
                Ok(d) => (
                    Some(ApproachReward::combine(learned, req.gaze, Some(&d), W_R)),
                    format!("hybrid: learned + distilled from {} answers", d.used_answers),
                ),
                Err(e) => learned_only(&format!("learned reward alone: {e}")),
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
async fn approach_task(
    node: Node,
    keys: Keys,
    config: ApproachServiceConfig,
    map: Arc<AnnotatedMap>,
    learned: Arc<LearnedReward>,
    llm: Arc<Option<ChatClient>>,
    req: ApproachRequest,
    person: watch::Receiver<Pose2D>,
    goal: GoalHandle,
    query: IncomingQuery<ApproachCommand, ApproachReply>,
) {
    let cancel = goal.cancel_token();
    let reply = match drive(&node, &keys, &config, &map, &learned, llm.as_ref().as_ref(), &req, person, cancel).await {
        Ok(r) => ApproachReply::Arrived(r),
        Err(reason) => ApproachReply::Failed { reason },
    };
    tracing::info!(?reply, "approach ended");
    goal.end();
    if let Err(e) = query.reply(&reply).await {
        tracing::warn!("replying to the approach start: {e}");
    }
}

#[allow(clippy::too_many_arguments)]
async fn drive(
    node: &Node,
    keys: &Keys,
    config: &ApproachServiceConfig,
    map: &AnnotatedMap,
    learned: &LearnedReward,
    llm: Option<&ChatClient>,
    req: &ApproachRequest,
    mut person_rx: watch::Receiver<Pose2D>,
    cancel: &CancellationToken,
) -> Result<ApproachResult, String> {
    let e = |e: RuntimeError| e.to_string();
    let state = node.latest::<RobotState>(keys.robot_state()).await.map_err(e)?;
    let cmd = node.publisher::<VelocityCommand>(keys.cmd_velocity()).await.map_err(e)?;
    let events = node.publisher::<MissionEvent>(keys.mission_events()).await.map_err(e)?;
    let event = |severity, kind: EventKind, message: String, pose: Option<Pose2D>| MissionEvent {
        mission_id: req.mission_id.clone(),
        severity,
        kind,
        message,
        pose,
        person: None,
        stamp_ns: socrates_proto::now_ns(),
    };
    let wait_state = async {
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(s) = state.get() {
                return Ok(s.msg.clone());
            }
            if Instant::now() > deadline {
                return Err("no robot state within 5 s".to_owned());
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    let first: RobotState = wait_state.await?;
    let mut person = *person_rx.borrow_and_update();
    let q = to_person_frame(person, first.pose);
    let (reward, which) = reward_for(learned, llm, req, (q.x, q.y)).await;
    let _ = events.put(&event(Severity::Info, EventKind::ApproachReward, which.clone(), Some(first.pose))).await;
    let planner = GridPlanner::new(&map.grid, ROBOT_RADIUS_M);
    let free = |x: f64, y: f64| planner.fits(x, y);
    let cfg = config.approach;
    let started = Instant::now();
    let plan =
        |pose: Pose2D, speed: f64, person: Pose2D| plan_approach(pose, speed, person, reward.as_ref(), free, &cfg);
    let stop = || async {
        let _ = cmd
            .put(&VelocityCommand::new(CommandSource::Approach, socrates_proto::Twist2D::ZERO, COMMAND_TTL_MS))
            .await;
    };
    let mut follower = match plan(first.pose, 0.0, person) {
        Ok(t) => Follower::new(t, cfg),
        Err(ApproachError::AlreadyThere) => {
            return Ok(result(req, first.pose, person, 0.0, 0.0, 0, which));
        }
        Err(err) => {
            let _ = events
                .put(&event(Severity::Warning, EventKind::ApproachFailed, err.to_string(), Some(first.pose)))
                .await;
            return Err(format!("approach: {err}"));
        }
    };
    let _ = events
        .put(&event(
            Severity::Info,
            EventKind::ApproachPlan,
            format!(
                "planned {} poses to the person, cost {:.2}",
                follower.trajectory().poses.len(),
                follower.trajectory().cost
            ),
            Some(first.pose),
        ))
        .await;
    // Re-plans for a person who moved are the approach following them; only paths that ran
    // out (or a stalled robot) count toward giving up.
    let (mut travelled, mut last, mut replans, mut ran_out) = (0.0, first.pose, 0u32, 0u32);
    let mut replan_error: Option<String> = None;
    let mut progress = (first.pose, Instant::now());
    let mut ticker = tokio::time::interval(TICK);
    loop {
        tokio::select! {
            _ = cancel.cancelled() => { stop().await; return Err("approach cancelled".into()); }
            _ = ticker.tick() => {}
        }
        if started.elapsed() > config.timeout {
            stop().await;
            return Err(format!("approach did not arrive within {:?}", config.timeout));
        }
        let Some(s) = state.get() else { continue };
        let s = s.msg.clone();
        if s.estopped {
            return Err("the robot is E-stopped".into());
        }
        travelled += s.pose.distance(&last);
        last = s.pose;
        if person_rx.has_changed().unwrap_or(false) {
            let fresh = *person_rx.borrow_and_update();
            if fresh.distance(&person) > cfg.replan_on_move_m
                || crate::grid::wrap(fresh.theta - person.theta).abs() > 0.5
            {
                person = fresh;
                let speed = s.velocity.vx.hypot(s.velocity.vy);
                match plan(s.pose, speed, person) {
                    Ok(t) => {
                        replans += 1;
                        follower = Follower::new(t, cfg);
                        let _ = events
                            .put(&event(
                                Severity::Info,
                                EventKind::ApproachReplan,
                                "the person moved: re-planned".into(),
                                Some(s.pose),
                            ))
                            .await;
                    }
                    Err(ApproachError::AlreadyThere) => {}
                    // No plan from here to where they went (they stepped up close to the
                    // robot, say): keep to the plan there is and try again with their next move.
                    Err(err) => tracing::warn!("re-plan for the person's move: {err}; keeping the plan"),
                }
            } else {
                person = fresh;
            }
        }
        let step = follower.step(s.pose, person, free);
        // The person estimate is only so good: when the robot's collision monitor has stopped
        // it with something within the stop distance ahead (its own scan), the estimated person
        // within a hand's reach of that, and the robot facing them, it has arrived. A bump is
        // never an arrival.
        let q = to_person_frame(person, s.pose);
        let touching = s.blocked_m.is_some_and(|d| d <= cfg.stop_distance_m)
            && q.x.hypot(q.y) <= cfg.stop_distance_m + 0.25
            && facing_error(&q) <= cfg.facing_tolerance;
        if s.pose.distance(&progress.0) > 0.05 {
            progress = (s.pose, Instant::now());
        }
        let stalled = progress.1.elapsed() > STALL;
        if step.arrived || touching {
            stop().await;
            let r = result(req, s.pose, person, travelled, started.elapsed().as_secs_f64(), replans, which);
            let _ = events
                .put(&event(
                    Severity::Info,
                    EventKind::Approached,
                    format!(
                        "within reach: {:.2} m from the person, approached from the {}",
                        r.final_distance_m, r.side
                    ),
                    Some(s.pose),
                ))
                .await;
            return Ok(r);
        }
        if step.replan || stalled {
            progress = (s.pose, Instant::now());
            if ran_out >= 5 {
                stop().await;
                return Err(match replan_error.take() {
                    Some(e) => format!("the path ran out five times (the last re-plan: {e})"),
                    None => "the path ran out five times".into(),
                });
            }
            ran_out += 1;
            replans += 1;
            match plan(s.pose, s.velocity.vx.hypot(s.velocity.vy), person) {
                Ok(t) => follower = Follower::new(t, cfg),
                Err(ApproachError::AlreadyThere) => {}
                // Stand still a moment and try again: five of these and the approach gives up.
                Err(err) => {
                    tracing::warn!("re-plan: {err}");
                    replan_error = Some(err.to_string());
                    stop().await;
                    tokio::select! {
                        _ = cancel.cancelled() => return Err("approach cancelled".into()),
                        _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                    }
                }
            }
            continue;
        }
        if let Err(err) = cmd.put(&VelocityCommand::new(CommandSource::Approach, step.twist, COMMAND_TTL_MS)).await {
            tracing::warn!("velocity command: {err}");
        }
    }
}

fn result(
    req: &ApproachRequest,
    robot: Pose2D,
    person: Pose2D,
    path: f64,
    secs: f64,
    replans: u32,
    which: String,
) -> ApproachResult {
    let q = to_person_frame(person, robot);
    ApproachResult {
        mission_id: req.mission_id.clone(),
        final_distance_m: robot.distance(&person),
        side: Side::of(q.y.atan2(q.x)),
        path_length_m: path,
        duration_s: secs,
        replans,
        reward: which,
    }
}
