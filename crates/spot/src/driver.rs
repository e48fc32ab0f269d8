//! The session a robot backend needs, as background tasks on the Tokio runtime:
//!
//! 1. auth (a fresh token every `token_refresh`, and at once when the robot refuses one);
//! 2. directory (every service socrates uses must be there);
//! 3. time sync (at least `time_sync_rounds` round trips; nothing is commanded before it
//!    converged, and a command answered `STATUS_EXPIRED` or `STATUS_NO_TIMESYNC` syncs again);
//! 4. observe: robot state and images, no lease;
//! 5. on the first motion command: `AcquireLease` (never `TakeLease`), an E-stop endpoint
//!    checked in every timeout / 3, motor power on, stand;
//! 6. velocity commands at `command_hz` with `end_time` = robot now + `command_horizon`; below
//!    `slow_speed_mps` (and for stops) SE2 trajectories instead;
//! 7. a lease lost to someone else stops commanding and is reported `lease lost to <owner>`;
//!    it is not acquired again until motion is asked for anew after 2 s of stillness, and then
//!    only by `AcquireLease`, which fails while the other owner holds it.
//!
//! A link that drops (calls time out) shows as [`SpotHealth::LinkLost`]; the robot stops by
//! itself when the last command's `end_time` passes, and the session carries on with the same
//! lease and E-stop endpoint when calls succeed again.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::sync::watch;
use tokio_util::sync::CancellationToken;

use crate::api::{EstopEndpoint, EstopStopLevel, Lease};
use crate::client::{CommandOutcome, SpotClient, SpotError, SpotImage, SpotState};
use crate::config::{ConfigError, SpotConfig};
use crate::time::RobotClock;

/// Where the session is, most important first.
#[derive(Debug, Clone, PartialEq)]
pub enum SpotHealth {
    Connecting,
    TimeSyncing,
    /// Connected and synced, without the lease (the tablet may drive).
    Observing,
    /// Ours: lease acquired, E-stop endpoint registered, motors not yet on.
    Leased,
    /// Ours, powered and standing: commands move the robot.
    Powered,
    /// An E-stop (ours or another endpoint's) cut motor power: a motor lockout until released
    /// and powered on again.
    Estopped,
    LeaseLost {
        owner: String,
    },
    LinkLost(String),
    Faulted(String),
}

impl SpotHealth {
    /// Commands can move the robot.
    pub fn drives(&self) -> bool {
        matches!(self, SpotHealth::Powered)
    }
}

impl std::fmt::Display for SpotHealth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SpotHealth::Connecting => write!(f, "connecting"),
            SpotHealth::TimeSyncing => write!(f, "time-syncing (no commands until the robot's clock is known)"),
            SpotHealth::Observing => write!(f, "observing (no lease)"),
            SpotHealth::Leased => write!(f, "leased"),
            SpotHealth::Powered => write!(f, "powered"),
            SpotHealth::Estopped => write!(f, "E-stopped: motor power cut"),
            SpotHealth::LeaseLost { owner } => write!(f, "lease lost to {owner}"),
            SpotHealth::LinkLost(why) => write!(f, "link lost: {why}"),
            SpotHealth::Faulted(why) => write!(f, "faulted: {why}"),
        }
    }
}

#[derive(Default)]
struct Flags {
    connected: bool,
    clock: Option<RobotClock>,
    lease: Option<Lease>,
    lease_lost: Option<String>,
    lease_claimed_by: Option<String>,
    powered: bool,
    robot_estopped: bool,
    /// The robot was E-stopped: no power-on until [`SpotDriver::reset`], even once released.
    estop_latched: bool,
    /// When we last powered and stood the robot.
    powered_at: Option<Instant>,
    endpoint: Option<EstopEndpoint>,
    /// The last check-in's challenge, answered by the next.
    challenge: Option<u64>,
    link_error: Option<String>,
    fault: Option<String>,
}

impl Flags {
    fn health(&self) -> SpotHealth {
        if let Some(f) = &self.fault {
            return SpotHealth::Faulted(f.clone());
        }
        if let Some(l) = &self.link_error {
            return SpotHealth::LinkLost(l.clone());
        }
        if !self.connected {
            return SpotHealth::Connecting;
        }
        if self.clock.is_none() {
            return SpotHealth::TimeSyncing;
        }
        if self.robot_estopped || self.estop_latched {
            return SpotHealth::Estopped;
        }
        if let Some(owner) = &self.lease_lost {
            return SpotHealth::LeaseLost { owner: owner.clone() };
        }
        match (&self.lease, self.powered) {
            (None, _) => SpotHealth::Observing,
            (Some(_), false) => SpotHealth::Leased,
            (Some(_), true) => SpotHealth::Powered,
        }
    }
}

struct Shared {
    client: SpotClient,
    config: Arc<SpotConfig>,
    /// The latest body-frame velocity asked for, and when.
    desired: Mutex<((f64, f64, f64), Instant)>,
    flags: Mutex<Flags>,
    state: watch::Sender<Option<(SpotState, Instant)>>,
    image: watch::Sender<Option<SpotImage>>,
    health: watch::Sender<SpotHealth>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Shared {
    fn update(&self, f: impl FnOnce(&mut Flags)) {
        let health = {
            let mut flags = lock(&self.flags);
            f(&mut flags);
            flags.health()
        };
        self.health.send_if_modified(|h| {
            if *h != health {
                tracing::info!("spot: {health}");
                *h = health;
                true
            } else {
                false
            }
        });
    }

    /// Records how a call went: a link error until a call succeeds again.
    fn outcome<T>(&self, r: Result<T, SpotError>) -> Option<T> {
        match r {
            Ok(v) => {
                if lock(&self.flags).link_error.is_some() {
                    self.update(|f| f.link_error = None);
                }
                Some(v)
            }
            Err(e) if e.is_link() => {
                self.update(|f| f.link_error = Some(e.to_string()));
                None
            }
            Err(e) => {
                tracing::warn!("spot: {e}");
                None
            }
        }
    }

    fn lose_lease(&self, owner: String) {
        tracing::warn!("spot: lease lost to {owner}: commands stop");
        self.update(|f| {
            f.lease = None;
            f.powered = false;
            f.powered_at = None;
            f.lease_lost = Some(owner);
        });
    }
}

/// A running Spot session.
pub struct SpotDriver {
    shared: Arc<Shared>,
    shutdown: CancellationToken,
    done: watch::Receiver<bool>,
}

impl std::fmt::Debug for SpotDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpotDriver").field("health", &self.health()).finish()
    }
}

/// Waits for a driver's session to end (lease returned, E-stop endpoint removed).
#[derive(Debug, Clone)]
pub struct Closed(watch::Receiver<bool>);

impl Closed {
    pub async fn wait(mut self) {
        let _ = self.0.wait_for(|done| *done).await;
    }
}

impl SpotDriver {
    /// Starts the session on the current Tokio runtime.
    pub fn start(config: SpotConfig) -> Result<Self, crate::client::SpotError> {
        let config = Arc::new(config);
        let client = SpotClient::new(config.clone())?;
        let (state, _) = watch::channel(None);
        let (image, _) = watch::channel(None);
        let (health, _) = watch::channel(SpotHealth::Connecting);
        let shared = Arc::new(Shared {
            client,
            config,
            desired: Mutex::new(((0.0, 0.0, 0.0), Instant::now())),
            flags: Mutex::new(Flags::default()),
            state,
            image,
            health,
        });
        let shutdown = CancellationToken::new();
        let (done_tx, done) = watch::channel(false);
        tokio::spawn(session(shared.clone(), shutdown.clone(), done_tx));
        Ok(Self { shared, shutdown, done })
    }

    /// Settings check before starting.
    pub fn validate(config: &SpotConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    /// After an E-stop: allows the motors to be powered on again at the next motion command
    /// (once the robot's E-stop is released). The robot service calls it on its own reset.
    pub fn reset(&self) {
        self.shared.update(|f| f.estop_latched = f.robot_estopped);
    }

    /// Asks for a body-frame velocity (already through the safety gate). Commands older than
    /// 0.3 s count as a stop.
    pub fn command(&self, v: (f64, f64, f64)) {
        let v = if v.0.is_finite() && v.1.is_finite() && v.2.is_finite() { v } else { (0.0, 0.0, 0.0) };
        *lock(&self.shared.desired) = (v, Instant::now());
    }

    pub fn health(&self) -> SpotHealth {
        self.shared.health.borrow().clone()
    }

    pub fn watch_health(&self) -> watch::Receiver<SpotHealth> {
        self.shared.health.subscribe()
    }

    /// The latest robot state and when it arrived.
    pub fn state(&self) -> Option<(SpotState, Instant)> {
        self.shared.state.borrow().clone()
    }

    pub fn watch_state(&self) -> watch::Receiver<Option<(SpotState, Instant)>> {
        self.shared.state.subscribe()
    }

    /// The latest capture.
    pub fn image(&self) -> Option<SpotImage> {
        self.shared.image.borrow().clone()
    }

    /// The robot clock, once synced.
    pub fn clock(&self) -> Option<RobotClock> {
        lock(&self.shared.flags).clock.clone()
    }

    /// A handle that resolves when the session has closed.
    pub fn closed(&self) -> Closed {
        Closed(self.done.clone())
    }

    /// Ends the session: stop, sit if we hold the E-stop endpoint, return the lease, remove the
    /// endpoint.
    pub async fn shutdown(self) {
        let closed = self.closed();
        self.shutdown.cancel();
        closed.wait().await;
    }
}

impl Drop for SpotDriver {
    fn drop(&mut self) {
        self.shutdown.cancel();
    }
}

/// Waits for the next tick; `false` once `shutdown` is cancelled.
async fn tick(interval: &mut tokio::time::Interval, shutdown: &CancellationToken) -> bool {
    tokio::select! {
        _ = shutdown.cancelled() => false,
        _ = interval.tick() => true,
    }
}

fn interval(period: Duration) -> tokio::time::Interval {
    let mut i = tokio::time::interval(period);
    i.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    i
}

async fn session(shared: Arc<Shared>, shutdown: CancellationToken, done: watch::Sender<bool>) {
    tokio::select! {
        _ = shutdown.cancelled() => {}
        _ = connect(&shared) => {
            let tasks = [
                tokio::spawn(state_loop(shared.clone(), shutdown.clone())),
                tokio::spawn(image_loop(shared.clone(), shutdown.clone())),
                tokio::spawn(token_loop(shared.clone(), shutdown.clone())),
                tokio::spawn(lease_loop(shared.clone(), shutdown.clone())),
                tokio::spawn(estop_loop(shared.clone(), shutdown.clone())),
            ];
            command_loop(&shared, &shutdown).await;
            for t in tasks {
                let _ = t.await;
            }
        }
    }
    close(&shared).await;
    let _ = done.send(true);
}

/// Auth, directory and time sync, retried with backoff until they work.
async fn connect(shared: &Shared) {
    let mut backoff = Duration::from_millis(200);
    loop {
        let step = async {
            shared.client.authenticate().await?;
            shared.client.check_directory().await?;
            shared.update(|f| {
                f.connected = true;
                f.fault = None;
                f.link_error = None;
            });
            shared.client.time_sync(shared.config.time_sync_rounds).await
        };
        match step.await {
            Ok(clock) => {
                tracing::info!(
                    skew_ms = clock.skew_ns as f64 / 1e6,
                    rtt_ms = clock.round_trip.as_secs_f64() * 1e3,
                    "spot: time synced"
                );
                shared.update(|f| f.clock = Some(clock));
                return;
            }
            Err(e) if e.is_link() => shared.update(|f| f.link_error = Some(e.to_string())),
            Err(e) => shared.update(|f| f.fault = Some(e.to_string())),
        }
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(Duration::from_secs(5));
    }
}

async fn resync(shared: &Shared) {
    match shared.client.time_sync(shared.config.time_sync_rounds).await {
        Ok(clock) => shared.update(|f| f.clock = Some(clock)),
        Err(e) => {
            let _ = shared.outcome::<()>(Err(e));
        }
    }
}

/// Lease, E-stop endpoint, power, stand.
async fn take_control(shared: &Shared) -> Result<(), SpotError> {
    let lease = shared.client.acquire_lease().await?;
    shared.update(|f| {
        f.lease = Some(lease.clone());
        f.lease_lost = None;
        f.lease_claimed_by = None;
    });
    if lock(&shared.flags).endpoint.is_none() {
        let endpoint = shared.client.register_estop(shared.config.estop_timeout).await?;
        // The first check-in releases our endpoint; the loop keeps it released.
        let challenge = shared.client.estop_check_in(&endpoint, None, EstopStopLevel::EstopLevelNone).await?;
        shared.update(|f| {
            f.endpoint = Some(endpoint);
            f.challenge = Some(challenge);
        });
    }
    power_and_stand(shared, &lease).await
}

async fn power_and_stand(shared: &Shared, lease: &Lease) -> Result<(), SpotError> {
    shared.client.power(lease, true, Duration::from_secs(20)).await?;
    match shared.client.stand(lease).await? {
        CommandOutcome::Accepted => {
            shared.update(|f| {
                f.powered = true;
                f.powered_at = Some(Instant::now());
            });
            Ok(())
        }
        CommandOutcome::LeaseLost { owner } => Err(SpotError::LeaseLost { owner }),
        other => Err(SpotError::Command(format!("stand: {other:?}"))),
    }
}

fn speed(v: (f64, f64, f64)) -> f64 {
    v.0.hypot(v.1)
}

fn moving(v: (f64, f64, f64)) -> bool {
    speed(v) > 1e-3 || v.2.abs() > 1e-3
}

/// The odom pose `ahead` from `pose` at body velocity `v`.
fn integrate(pose: (f64, f64, f64), v: (f64, f64, f64), ahead: f64) -> (f64, f64, f64) {
    let mid = pose.2 + v.2 * ahead / 2.0;
    (
        pose.0 + (v.0 * mid.cos() - v.1 * mid.sin()) * ahead,
        pose.1 + (v.0 * mid.sin() + v.1 * mid.cos()) * ahead,
        pose.2 + v.2 * ahead,
    )
}

async fn command_loop(shared: &Shared, shutdown: &CancellationToken) {
    let mut every = interval(Duration::from_secs_f64(1.0 / shared.config.command_hz));
    let mut was_moving = false;
    let mut still_since = Instant::now();
    let mut next_try = Instant::now();
    while tick(&mut every, shutdown).await {
        let (asked, at) = *lock(&shared.desired);
        let v = if at.elapsed() > Duration::from_millis(300) { (0.0, 0.0, 0.0) } else { asked };
        let now_moving = moving(v);
        if !now_moving && was_moving {
            still_since = Instant::now();
        }
        let stopping = was_moving && !now_moving;
        was_moving = now_moving;
        let (lease, powered, clock, lost, estopped) = {
            let f = lock(&shared.flags);
            (f.lease.clone(), f.powered, f.clock.clone(), f.lease_lost.is_some(), f.robot_estopped || f.estop_latched)
        };
        // Nothing is commanded before time sync has converged.
        let Some(clock) = clock else { continue };
        let Some(lease) = lease else {
            // Observe only until motion is asked for; after a lost lease, only once the commands
            // have been still for 2 s (a new drive), and never by taking it.
            let fresh_request = !lost || still_since.elapsed() > Duration::from_secs(2);
            if now_moving && fresh_request && !estopped && Instant::now() >= next_try {
                if let Err(e) = take_control(shared).await {
                    control_failed(shared, e);
                    next_try = Instant::now() + Duration::from_secs(1);
                }
            }
            continue;
        };
        if !powered {
            if now_moving && !estopped && Instant::now() >= next_try {
                if let Err(e) = power_and_stand(shared, &lease).await {
                    control_failed(shared, e);
                    next_try = Instant::now() + Duration::from_secs(1);
                }
            }
            continue;
        }
        let outcome = if now_moving && speed(v) >= shared.config.slow_speed_mps {
            shared.client.velocity(&lease, &clock, v, shared.config.command_horizon).await
        } else if now_moving || stopping {
            // Slow motion and stops go as trajectories (a Spot shakes under slow velocity
            // commands): to where the velocity takes the body in a second, or where it is.
            let Some(pose) = shared.state.borrow().as_ref().map(|(s, _)| s.odom_body) else { continue };
            let (goal, arrive) = if now_moving { (integrate(pose, v, 1.0), 1.0) } else { (pose, 0.3) };
            shared
                .client
                .trajectory(&lease, &clock, goal, Duration::from_secs_f64(arrive), Duration::from_millis(200))
                .await
        } else {
            continue;
        };
        match shared.outcome(outcome) {
            None | Some(CommandOutcome::Accepted) => {}
            Some(CommandOutcome::LeaseLost { owner }) => shared.lose_lease(owner),
            Some(CommandOutcome::Expired | CommandOutcome::NoTimeSync) => {
                tracing::warn!("spot: the robot refused a command's time: syncing again");
                shared.update(|f| f.clock = None);
                resync(shared).await;
            }
            Some(CommandOutcome::NotPoweredOn) => {
                // Power lost under a drive: latched as an E-stop is, until reset.
                tracing::warn!("spot: the robot says its motors are off: motor power cut while driving");
                shared.update(|f| {
                    f.powered = false;
                    f.powered_at = None;
                    f.estop_latched = true;
                });
            }
            Some(CommandOutcome::Refused(why)) => tracing::warn!("spot: command refused: {why}"),
        }
    }
}

fn control_failed(shared: &Shared, e: SpotError) {
    match e {
        SpotError::LeaseClaimed { owner } => {
            tracing::info!("spot: the body lease is held by {owner}: observing");
            shared.update(|f| f.lease_claimed_by = Some(owner));
        }
        SpotError::LeaseLost { owner } => shared.lose_lease(owner),
        e => {
            let _ = shared.outcome::<()>(Err(e));
        }
    }
}

async fn state_loop(shared: Arc<Shared>, shutdown: CancellationToken) {
    let mut every = interval(Duration::from_secs_f64(1.0 / shared.config.state_hz.max(1.0)));
    while tick(&mut every, &shutdown).await {
        let asked_at = Instant::now();
        let Some(state) = shared.outcome(shared.client.robot_state().await) else { continue };
        let (estopped, motors_on) = (state.estopped, state.motors_on);
        shared.state.send_replace(Some((state, Instant::now())));
        let (was_estopped, powered_before) = {
            let f = lock(&shared.flags);
            (f.robot_estopped, f.powered_at.is_some_and(|at| at <= asked_at))
        };
        // Motors that went off under us (an E-stop endpoint that timed out and checked in again
        // before we saw it, another client, a fault) are a motor lockout as much as an E-stop.
        let cut = powered_before && !motors_on;
        if estopped != was_estopped || cut {
            if estopped && !was_estopped {
                tracing::warn!("spot: E-stopped: motor power cut");
            } else if cut {
                tracing::warn!("spot: motor power cut while driving");
            }
            shared.update(|f| {
                f.robot_estopped = estopped;
                f.estop_latched |= estopped || cut;
                if cut {
                    f.powered = false;
                    f.powered_at = None;
                }
            });
        }
    }
}

async fn image_loop(shared: Arc<Shared>, shutdown: CancellationToken) {
    if shared.config.image_hz <= 0.0 {
        return;
    }
    let mut every = interval(Duration::from_secs_f64(1.0 / shared.config.image_hz));
    while tick(&mut every, &shutdown).await {
        if let Some(image) = shared.outcome(shared.client.image().await) {
            shared.image.send_replace(Some(image));
        }
    }
}

async fn token_loop(shared: Arc<Shared>, shutdown: CancellationToken) {
    let period = shared.config.token_refresh.max(Duration::from_secs(1));
    let mut every = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
    while tick(&mut every, &shutdown).await {
        if shared.outcome(shared.client.authenticate().await).is_some() {
            tracing::debug!("spot: auth token re-minted");
        }
    }
}

async fn lease_loop(shared: Arc<Shared>, shutdown: CancellationToken) {
    let mut every = interval(Duration::from_secs(2));
    while tick(&mut every, &shutdown).await {
        let lease = lock(&shared.flags).lease.clone();
        let Some(lease) = lease else { continue };
        match shared.client.retain_lease(&lease).await {
            Err(SpotError::LeaseLost { owner }) => shared.lose_lease(owner),
            other => {
                let _ = shared.outcome(other);
            }
        }
    }
}

async fn estop_loop(shared: Arc<Shared>, shutdown: CancellationToken) {
    let mut every = interval(shared.config.estop_timeout / 3);
    while tick(&mut every, &shutdown).await {
        let (endpoint, challenge) = {
            let f = lock(&shared.flags);
            (f.endpoint.clone(), f.challenge)
        };
        let Some(endpoint) = endpoint else { continue };
        match shared.client.estop_check_in(&endpoint, challenge, EstopStopLevel::EstopLevelNone).await {
            Ok(next) => {
                lock(&shared.flags).challenge = Some(next);
                let _ = shared.outcome::<()>(Ok(()));
            }
            Err(e) if e.is_link() => {
                let _ = shared.outcome::<()>(Err(e));
            }
            Err(e) => {
                // The robot no longer knows our endpoint (rebooted, reconfigured): register anew
                // at the next drive.
                tracing::warn!("spot: {e}: the E-stop endpoint will be registered again");
                shared.update(|f| {
                    f.endpoint = None;
                    f.powered = false;
                    f.powered_at = None;
                });
            }
        }
    }
}

/// Stop, sit if we hold the E-stop endpoint, return the lease, remove the endpoint: each bounded
/// by the RPC timeout.
async fn close(shared: &Shared) {
    let (lease, endpoint, powered) = {
        let f = lock(&shared.flags);
        (f.lease.clone(), f.endpoint.clone(), f.powered)
    };
    if let Some(lease) = &lease {
        if powered && endpoint.is_some() {
            if let Err(e) = shared.client.sit(lease).await {
                tracing::warn!("spot: sitting before exit: {e}");
            } else {
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
        }
        if let Err(e) = shared.client.return_lease(lease).await {
            tracing::warn!("spot: returning the lease: {e}");
        }
    }
    if let Some(endpoint) = &endpoint {
        if let Err(e) = shared.client.deregister_estop(endpoint).await {
            tracing::warn!("spot: removing the E-stop endpoint: {e}");
        }
    }
    shared.update(|f| {
        f.lease = None;
        f.endpoint = None;
        f.powered = false;
        f.powered_at = None;
    });
    tracing::info!("spot: session closed");
}
