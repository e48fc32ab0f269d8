//! The `robot` service: the only service that moves the robot.
//!
//! It owns the [`CommandMux`] (one driver at a time, by source priority and lease), the
//! [`SafetyGate`] (velocity deadman, speed limits, latched E-stop) and the
//! [`CollisionMonitor`] (stop and slow-down zones from its own laser scan), and drives a
//! [`RobotBackend`] (`sim` here, `spot` later) in a fixed-rate control loop. It publishes
//! [`RobotState`] at ≥ 20 Hz (with who drives, refused commands, and what blocks it), camera
//! frames and laser scans, and listens for [`VelocityCommand`]s and [`RobotControl`]
//! (E-stop / reset).
//!
//! ```text
//!   cmd/velocity ─► CommandMux ─┐                                       ┌─► state/robot   (20 Hz)
//!   cmd/control  ───────────────┴─► SafetyGate ─► CollisionMonitor ─► backend ─► sensor/camera (5 Hz)
//!                                                      ▲                  └─► sensor/scan   (10 Hz)
//!                                                      └──────── scan ─────────────┘
//! ```

use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{
    CameraFrame, HealthState, Keys, LaserScan, Pose2D, RobotControl, RobotState, Service, VelocityCommand,
};
use socrates_runtime::{CancellationToken, Node, RuntimeError};
use tokio::sync::watch;
use tokio::time::{Instant, MissedTickBehavior};

pub mod backend;
pub mod collision;
pub mod mux;
pub mod safety;
#[cfg(feature = "spot")]
pub mod spot;

pub use backend::{BackendError, BackendStatus, RobotBackend, Sensors, StepResult};
pub use collision::{CollisionConfig, CollisionMonitor, DepthConfig, Verdict};
pub use mux::{CommandMux, Refused};
pub use safety::{GateOutput, SafetyGate, SpeedLimits};

/// Robot service settings.
#[derive(Debug, Clone)]
pub struct RobotConfig {
    /// Control loop rate (physics for the simulator), Hz; at least 50.
    pub control_hz: f64,
    /// State publication rate, Hz; at least 20.
    pub state_hz: f64,
    /// Camera rate, Hz (0 = off).
    pub camera_hz: f64,
    /// Laser rate, Hz (0 = off).
    pub scan_hz: f64,
    /// Longest time a velocity command is applied.
    pub deadman: Duration,
    pub limits: SpeedLimits,
    /// How long a command source keeps the robot after its last command (the mux's lease).
    pub mux_hold: Duration,
    /// The collision monitor (on the laser; on the camera's depth where there is no scan, and
    /// off with neither).
    pub collision: CollisionConfig,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            control_hz: 50.0,
            state_hz: 20.0,
            camera_hz: 5.0,
            scan_hz: 10.0,
            deadman: Duration::from_millis(300),
            limits: SpeedLimits::default(),
            mux_hold: Duration::from_secs(1),
            collision: CollisionConfig::default(),
        }
    }
}

/// Why the service stopped.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error(transparent)]
    Backend(#[from] BackendError),
}

fn period(hz: f64) -> Duration {
    Duration::from_secs_f64(1.0 / hz.max(0.01))
}

/// Runs the robot service on `session` for robot `keys` until `shutdown` is cancelled. On exit
/// the backend is sent one final zero command.
pub async fn run<B: RobotBackend>(
    session: zenoh::Session,
    keys: Keys,
    mut backend: B,
    config: RobotConfig,
    shutdown: CancellationToken,
) -> Result<(), RobotError> {
    let node = Node::new(session, keys.clone(), Service::Robot);
    let mut velocity = node.subscriber::<VelocityCommand>(keys.cmd_velocity(), 64).await?;
    let mut control = node.subscriber::<RobotControl>(keys.cmd_control(), 64).await?;
    let state_pub = node.publisher::<RobotState>(keys.robot_state()).await?;
    let mut lifecycle = node.start_service(shutdown.clone()).await?;
    let health = lifecycle.health().clone();

    let (pose_tx, pose_rx) = watch::channel(backend.pose());
    let sensors = backend.sensors();
    let mut sensor_tasks = Vec::new();
    // The camera loop hands each frame to the collision monitor, for its depth when no scan
    // is there.
    let (frame_tx, mut frame_rx) = watch::channel::<Option<Arc<CameraFrame>>>(None);
    if config.camera_hz > 0.0 {
        let publisher = node.publisher::<CameraFrame>(keys.camera()).await?;
        sensor_tasks.push(tokio::spawn(sensor_loop(
            period(config.camera_hz),
            pose_rx.clone(),
            sensors.clone(),
            |s: &dyn Sensors, p, t| s.camera(p, t),
            publisher,
            Some(frame_tx),
            shutdown.clone(),
        )));
    }
    // The scan loop hands each scan to the collision monitor too.
    let (scan_tx, mut scan_rx) = watch::channel::<Option<Arc<LaserScan>>>(None);
    if config.scan_hz > 0.0 {
        let publisher = node.publisher::<LaserScan>(keys.scan()).await?;
        sensor_tasks.push(tokio::spawn(sensor_loop(
            period(config.scan_hz),
            pose_rx.clone(),
            sensors.clone(),
            |s: &dyn Sensors, p, t| s.scan(p, t),
            publisher,
            Some(scan_tx),
            shutdown.clone(),
        )));
    }
    let ready = if config.scan_hz > 0.0 {
        format!("{} backend", backend.name())
    } else if config.camera_hz > 0.0 {
        format!("{} backend; collision monitor on the camera's depth (no laser scan)", backend.name())
    } else {
        format!("{} backend; collision monitor off (no laser scan, no camera)", backend.name())
    };
    lifecycle.ready(ready.clone()).await?;
    tracing::info!(backend = backend.name(), pose = ?backend.pose(), "robot ready");

    let mut gate = SafetyGate::new(config.deadman, config.limits);
    let mut mux = CommandMux::new(config.mux_hold);
    let mut monitor = CollisionMonitor::new(config.collision);
    let mut blocked: Option<f64> = None;
    let start = Instant::now();
    let control_hz = config.control_hz.max(50.0);
    let mut tick = tokio::time::interval(period(control_hz));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    // Publish state every n-th control tick, rounding the rate up (50 Hz / 20 Hz -> every 2nd).
    let state_every_ticks = ((control_hz / config.state_hz.max(20.0)).floor() as u64).max(1);
    let mut ticks: u64 = 0;
    let mut last_step = start;
    let mut odometer = 0.0;
    let mut last_out = None;
    let mut last_traceparent: Option<String> = None;
    let mut backend_status: Option<BackendStatus> = None;
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => break,
            _ = tick.tick() => {}
        }
        let now = Instant::now();
        // Control before velocity: an E-stop in the same tick wins.
        while let Some(c) = control.try_recv() {
            // Each control command is its own span in the sender's trace.
            let span = tracing::info_span!("robot_control", from = %c.meta.source_id);
            c.follow(&span);
            let _entered = span.enter();
            match c.msg {
                RobotControl::EStop { reason } => {
                    tracing::warn!(from = %c.meta.source_id, "E-STOP: {reason}");
                    gate.estop(reason);
                    mux.release();
                    health.set(HealthState::Degraded, "E-stop latched");
                }
                RobotControl::Reset => {
                    tracing::info!(from = %c.meta.source_id, "E-stop reset");
                    gate.reset();
                    backend.reset();
                    match &backend_status {
                        Some(s) if !s.ok => {
                            health.set(HealthState::Degraded, format!("{} backend: {}", backend.name(), s.detail))
                        }
                        _ => health.set(HealthState::Ready, ready.clone()),
                    }
                }
            }
        }
        while let Some(v) = velocity.try_recv() {
            // Velocity commands arrive at 10-20 Hz: one span per sender span they come from
            // (a nav leg, an approach), not one per message.
            if v.meta.traceparent.is_some() && v.meta.traceparent != last_traceparent {
                let span = tracing::info_span!("robot_drive", from = %v.meta.source_id);
                v.follow(&span);
                span.in_scope(|| tracing::debug!(twist = ?v.msg.twist, "driving for a new sender span"));
                last_traceparent.clone_from(&v.meta.traceparent);
            }
            // One driver at a time: the mux decides before the gate sees the command.
            match mux.offer(v.msg.source, &v.meta.source_id, now - start) {
                Ok(()) => {
                    gate.command(v.msg.twist, Duration::from_millis(u64::from(v.msg.ttl_ms)), now - start);
                }
                // Counted in the state; logged once per thousand so a refused sender cannot flood the log.
                Err(refused) if mux.refused() % 1000 == 1 => tracing::warn!("{refused}"),
                Err(refused) => tracing::debug!("{refused}"),
            }
        }
        if scan_rx.has_changed().unwrap_or(false) {
            if let Some(scan) = scan_rx.borrow_and_update().as_ref() {
                monitor.scan(scan, now - start);
            }
        }
        // Depth only stands in for a missing scan: lifting a frame costs a millisecond.
        if frame_rx.has_changed().unwrap_or(false) {
            let frame = frame_rx.borrow_and_update();
            if let (Some(f), false) = (frame.as_ref(), monitor.source(now - start) == Some(collision::Source::Laser)) {
                monitor.depth(f, now - start);
            }
        }
        let out = gate.output(now - start);
        if last_out.is_some_and(|o: GateOutput| o.fresh && !out.fresh && !out.estopped) {
            tracing::debug!("velocity commands went stale: stopping");
        }
        last_out = Some(out);
        // The collision monitor has the last word, after the clamps.
        let filtered = monitor.filter(out.twist, backend.pose(), now - start);
        let now_blocked = match filtered.verdict {
            Verdict::Blocked { ahead_m } => Some(ahead_m),
            Verdict::Clear | Verdict::Slowed { .. } => None,
        };
        if let (Some(d), None) = (now_blocked, blocked) {
            tracing::warn!("blocked by an obstacle {d:.2} m ahead: translation cut to zero");
        }
        blocked = now_blocked;
        let dt = (now - last_step).as_secs_f64();
        last_step = now;
        let step = backend.step(filtered.twist, dt);
        // A real robot's own state (link, lease, E-stop) is the service's health, under a
        // latched E-stop of ours.
        if let Some(status) = backend.status().filter(|s| backend_status.as_ref() != Some(s)) {
            if status.ok {
                tracing::info!("{} backend: {}", backend.name(), status.detail);
            } else {
                tracing::warn!("{} backend: {}", backend.name(), status.detail);
            }
            if !out.estopped {
                let state = if status.ok { HealthState::Ready } else { HealthState::Degraded };
                health.set(state, format!("{} backend: {}", backend.name(), status.detail));
            }
            backend_status = Some(status);
        }
        odometer += step.travelled;
        pose_tx.send_replace(step.pose);
        ticks += 1;
        if ticks % state_every_ticks == 1 || state_every_ticks == 1 {
            let state = RobotState {
                pose: step.pose,
                velocity: step.velocity,
                estopped: out.estopped,
                command_fresh: out.fresh,
                bumped: step.bumped,
                odometer_m: odometer,
                backend: backend.name().to_owned(),
                stamp_ns: socrates_proto::now_ns(),
                driver: mux.driver(now - start),
                refused_commands: mux.refused(),
                blocked_m: blocked,
            };
            if let Err(e) = state_pub.put(&state).await {
                tracing::warn!("state publish failed: {e}");
            }
        }
    }
    backend.step(socrates_proto::Twist2D::ZERO, 0.0);
    for t in sensor_tasks {
        let _ = t.await;
    }
    tracing::info!("robot stopped");
    Ok(())
}

async fn sensor_loop<M, F>(
    every: Duration,
    pose: watch::Receiver<Pose2D>,
    sensors: Arc<dyn Sensors>,
    read: F,
    publisher: socrates_runtime::Publisher<M>,
    tap: Option<watch::Sender<Option<Arc<M>>>>,
    shutdown: CancellationToken,
) where
    M: socrates_proto::Message + Send + Sync + 'static,
    F: Fn(&dyn Sensors, Pose2D, u64) -> Option<M> + Send + Sync + Copy + 'static,
{
    let mut tick = tokio::time::interval(every);
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => break,
            _ = tick.tick() => {}
        }
        let p = *pose.borrow();
        let s = sensors.clone();
        // Rendering takes milliseconds: keep it off the async workers.
        let msg = match tokio::task::spawn_blocking(move || read(s.as_ref(), p, socrates_proto::now_ns())).await {
            Ok(Some(m)) => m,
            Ok(None) => continue,
            Err(e) => {
                tracing::error!("sensor task failed: {e}");
                continue;
            }
        };
        if let Err(e) = publisher.put(&msg).await {
            tracing::warn!("sensor publish failed: {e}");
        }
        // Handed over, not copied: a camera frame is a megabyte.
        if let Some(tap) = &tap {
            tap.send_replace(Some(Arc::new(msg)));
        }
    }
}
