//! A fake Spot: the nine API services socrates uses, served over TLS on 127.0.0.1 with a
//! certificate for `*.spot.robot`, and stricter than the real robot where the real one forgives:
//!
//! - every service but auth wants a Bearer token, and tokens expire (`token_lifetime`);
//! - the robot's clock is `clock_skew` away from the local one, commands need the time-sync
//!   clock identifier and an `end_time` in robot time, and one already past is `STATUS_EXPIRED`;
//! - the body lease is granted to one owner; a stale one (no use for `lease_stale_after`) may be
//!   acquired by another; [`FakeSpot::tablet_takes_lease`] takes it as a tablet does;
//! - an E-stop endpoint that misses its timeout cuts motor power, and a check-in must answer the
//!   previous challenge;
//! - motion comes only from commands inside their `end_time`, moving a [`Body`];
//! - [`FakeSpot::black_hole`] drops the link: every RPC hangs until it ends.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime};

use tonic::transport::{Identity, Server, ServerTlsConfig};
use tonic::{Request, Response, Status};

use crate::api::*;
use crate::client::SERVICES;
use crate::time::{duration_ns, local_ns, ns_of, timestamp};

/// The authorities the fake's certificate names (the real robot's are `*.spot.robot` too).
pub const AUTHORITIES: [&str; 2] = ["auth.spot.robot", "api.spot.robot"];

/// The image sources the fake serves.
pub const COLOR_SOURCE: &str = "hand_color_image";
pub const DEPTH_SOURCE: &str = "hand_depth_in_hand_color_frame";

/// What the fake robot moves.
pub trait Body: Send + 'static {
    /// Moves by body-frame velocity `(vx, vy, wz)` for `dt` seconds.
    fn step(&mut self, vx: f64, vy: f64, wz: f64, dt: f64);
    /// `(x, y, yaw)` of the body in the odom frame.
    fn pose(&self) -> (f64, f64, f64);
}

/// What the fake robot sees: a colour JPEG and depth aligned with it, from a body pose. Called
/// off the fake's lock (rendering takes milliseconds).
pub trait Camera: Send + Sync + 'static {
    fn capture(&self, pose: (f64, f64, f64)) -> FakeImage;
}

/// One camera capture.
#[derive(Debug, Clone)]
pub struct FakeImage {
    pub jpeg: Vec<u8>,
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Millimetres, row-major, 0 = no return.
    pub depth_mm: Option<Vec<u16>>,
}

/// A body on an open floor with no camera: integrates the commanded velocity.
#[derive(Debug, Default, Clone)]
pub struct OpenFloor {
    pub pose: (f64, f64, f64),
}

impl Body for OpenFloor {
    fn step(&mut self, vx: f64, vy: f64, wz: f64, dt: f64) {
        let (x, y, yaw) = self.pose;
        let mid = yaw + wz * dt / 2.0;
        self.pose =
            (x + (vx * mid.cos() - vy * mid.sin()) * dt, y + (vx * mid.sin() + vy * mid.cos()) * dt, yaw + wz * dt);
    }
    fn pose(&self) -> (f64, f64, f64) {
        self.pose
    }
}

/// How the fake behaves.
#[derive(Debug, Clone)]
pub struct FakeSpotConfig {
    pub username: String,
    pub password: String,
    /// Robot clock minus local clock, nanoseconds.
    pub clock_skew_ns: i128,
    pub token_lifetime: Duration,
    /// Time-sync round trips before the estimate is `STATUS_OK`.
    pub time_sync_samples: usize,
    /// A lease nobody retained or used for this long may be acquired by someone else.
    pub lease_stale_after: Duration,
    pub power_on_time: Duration,
    /// Fastest the body moves, m/s and rad/s.
    pub max_speed: f64,
    pub max_turn: f64,
}

impl Default for FakeSpotConfig {
    fn default() -> Self {
        Self {
            username: "operator".into(),
            password: "fake-spot-password".into(),
            clock_skew_ns: 4_321_000_000,
            token_lifetime: Duration::from_secs(3600),
            time_sync_samples: 3,
            lease_stale_after: Duration::from_secs(5),
            power_on_time: Duration::from_millis(300),
            max_speed: 1.6,
            max_turn: 1.5,
        }
    }
}

/// What the fake has seen and what it is doing, for the tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FakeStatus {
    pub motors_on: bool,
    pub standing: bool,
    /// An E-stop endpoint timed out (or stopped) and cut power.
    pub estopped: bool,
    pub lease_owner: Option<String>,
    /// Body-frame velocity in the last physics step.
    pub velocity: (f64, f64, f64),
    pub pose: (f64, f64, f64),
    pub tokens_minted: u32,
    pub unauthenticated: u32,
    pub velocity_commands: u32,
    /// Velocity commands slower than 0.3 m/s that were not a stop.
    pub slow_velocity_commands: u32,
    pub trajectory_commands: u32,
    pub expired_commands: u32,
    pub no_timesync_commands: u32,
    pub lease_refused_commands: u32,
    pub take_lease_calls: u32,
    pub estop_checkins: u32,
}

#[derive(Debug, Clone)]
struct LeaseRecord {
    epoch: String,
    sequence: Vec<u32>,
    owner: String,
    last_use: Instant,
}

#[derive(Debug)]
struct Endpoint {
    unique_id: String,
    timeout: Duration,
    last_checkin: Instant,
    challenge: Option<u64>,
    level: i32,
}

#[derive(Debug, Clone, Copy)]
enum Active {
    /// Body-frame velocity until a robot time.
    Velocity { v: (f64, f64, f64), end_ns: i128 },
    /// To an odom pose by a robot time (and hold it until `end_ns`).
    Trajectory { goal: (f64, f64, f64), arrive_ns: i128, end_ns: i128 },
}

#[derive(Debug)]
enum Motor {
    Off,
    PoweringOn(Instant),
    On,
}

struct State {
    config: FakeSpotConfig,
    body: Box<dyn Body>,
    tokens: HashMap<String, Instant>,
    next_token: u32,
    clock_id: String,
    sync_samples: HashMap<String, usize>,
    lease: Option<LeaseRecord>,
    endpoints: Vec<Endpoint>,
    estop_config: String,
    estopped: bool,
    motor: Motor,
    standing: bool,
    active: Option<Active>,
    next_command: u32,
    power_commands: HashMap<u32, bool>,
    black_hole_until: Option<Instant>,
    stats: FakeStatus,
}

impl State {
    fn robot_now_ns(&self) -> i128 {
        local_ns(SystemTime::now()) + self.config.clock_skew_ns
    }

    fn powered(&mut self) -> bool {
        if let Motor::PoweringOn(done) = self.motor {
            if Instant::now() >= done {
                self.motor = Motor::On;
            }
        }
        matches!(self.motor, Motor::On)
    }

    fn cut_power(&mut self) {
        self.motor = Motor::Off;
        self.standing = false;
        self.active = None;
    }

    /// Checks a lease against the body lease; on success records its use.
    fn use_lease(&mut self, lease: Option<&Lease>) -> LeaseUseResult {
        let owner = |r: &LeaseRecord| Some(LeaseOwner { client_name: r.owner.clone(), user_name: String::new() });
        let Some(current) = self.lease.as_mut() else {
            return LeaseUseResult { status: lease_use_result::Status::Unmanaged as i32, ..Default::default() };
        };
        let status = match lease {
            None => lease_use_result::Status::InvalidLease,
            Some(l) if l.resource != "body" => lease_use_result::Status::InvalidLease,
            Some(l) if l.epoch != current.epoch => lease_use_result::Status::WrongEpoch,
            Some(l) if l.sequence < current.sequence => lease_use_result::Status::Older,
            Some(l) if l.sequence == current.sequence => lease_use_result::Status::Ok,
            Some(_) => lease_use_result::Status::InvalidLease,
        };
        if status == lease_use_result::Status::Ok {
            current.last_use = Instant::now();
        }
        LeaseUseResult {
            status: status as i32,
            owner: owner(current),
            attempted_lease: lease.cloned(),
            latest_known_lease: Some(Lease {
                resource: "body".into(),
                epoch: current.epoch.clone(),
                sequence: current.sequence.clone(),
                client_names: vec![current.owner.clone()],
            }),
            ..Default::default()
        }
    }

    fn physics(&mut self, dt: f64) {
        let now = Instant::now();
        // An endpoint that missed its timeout cuts power, as the robot's E-stop does.
        if self.endpoints.iter().any(|e| now.duration_since(e.last_checkin) > e.timeout) && !self.estopped {
            tracing::warn!("fake spot: an E-stop endpoint missed its timeout: cutting motor power");
            self.estopped = true;
            self.cut_power();
        }
        let robot_now = self.robot_now_ns();
        let moving = self.powered() && self.standing;
        let v = match self.active {
            _ if !moving => (0.0, 0.0, 0.0),
            Some(Active::Velocity { v, end_ns }) if robot_now < end_ns => v,
            Some(Active::Trajectory { goal, arrive_ns, end_ns }) if robot_now < end_ns => {
                let (x, y, yaw) = self.body.pose();
                let left = ((arrive_ns - robot_now) as f64 / 1e9).max(dt.max(0.05));
                let (dx, dy) = (goal.0 - x, goal.1 - y);
                let (c, s) = (yaw.cos(), yaw.sin());
                let dyaw = wrap(goal.2 - yaw);
                ((dx * c + dy * s) / left, (-dx * s + dy * c) / left, dyaw / left)
            }
            _ => (0.0, 0.0, 0.0),
        };
        let speed = v.0.hypot(v.1);
        let scale = if speed > self.config.max_speed { self.config.max_speed / speed } else { 1.0 };
        let v = (v.0 * scale, v.1 * scale, v.2.clamp(-self.config.max_turn, self.config.max_turn));
        self.body.step(v.0, v.1, v.2, dt);
        self.stats.velocity = v;
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[derive(Clone)]
struct Fake(Arc<Mutex<State>>, Option<Arc<dyn Camera>>);

impl Fake {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A test that panicked mid-call leaves a state that is still a state.
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    async fn capture(&self, pose: (f64, f64, f64)) -> Option<FakeImage> {
        let camera = self.1.clone()?;
        tokio::task::spawn_blocking(move || camera.capture(pose)).await.ok()
    }

    /// Every RPC passes here first: while the link is a black hole nothing answers.
    async fn link(&self) -> Result<(), Status> {
        let until = self.lock().black_hole_until;
        if let Some(until) = until {
            let now = Instant::now();
            if until > now {
                tokio::time::sleep(until - now).await;
                return Err(Status::unavailable("fake spot: link down"));
            }
        }
        Ok(())
    }
}

fn header(request: Option<&RequestHeader>) -> Option<ResponseHeader> {
    let now = timestamp(local_ns(SystemTime::now()));
    Some(ResponseHeader {
        request_header: request.cloned(),
        request_received_timestamp: Some(now),
        response_timestamp: Some(now),
        error: Some(CommonError { code: common_error::Code::Ok as i32, ..Default::default() }),
        request: None,
    })
}

fn se3(x: f64, y: f64, yaw: f64) -> Se3Pose {
    Se3Pose {
        position: Some(Vec3 { x, y, z: 0.0 }),
        rotation: Some(Quaternion { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() }),
    }
}

/// The frame tree a Spot reports: odom is the root, body is a child of odom.
fn frame_tree(pose: (f64, f64, f64)) -> FrameTreeSnapshot {
    let mut edges = HashMap::new();
    edges.insert(
        "odom".to_owned(),
        frame_tree_snapshot::ParentEdge { parent_frame_name: String::new(), parent_tform_child: None },
    );
    edges.insert(
        "body".to_owned(),
        frame_tree_snapshot::ParentEdge {
            parent_frame_name: "odom".into(),
            parent_tform_child: Some(se3(pose.0, pose.1, pose.2)),
        },
    );
    FrameTreeSnapshot { child_to_parent_edge_map: edges }
}

#[tonic::async_trait]
impl auth_service_server::AuthService for Fake {
    async fn get_auth_token(
        &self,
        request: Request<GetAuthTokenRequest>,
    ) -> Result<Response<GetAuthTokenResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let now = Instant::now();
        let by_password = r.username == s.config.username && r.password == s.config.password;
        // A still-valid token may be exchanged for a fresh one, as the SDK's refresh does.
        let by_token = !r.token.is_empty() && s.tokens.get(&r.token).is_some_and(|exp| *exp > now);
        let status = if by_password || by_token {
            get_auth_token_response::Status::Ok
        } else if r.token.is_empty() {
            get_auth_token_response::Status::InvalidLogin
        } else {
            get_auth_token_response::Status::InvalidToken
        };
        let token = if status == get_auth_token_response::Status::Ok {
            s.next_token += 1;
            let token = format!("fake-token-{}", s.next_token);
            let expiry = now + s.config.token_lifetime;
            s.tokens.insert(token.clone(), expiry);
            s.stats.tokens_minted += 1;
            token
        } else {
            String::new()
        };
        Ok(Response::new(GetAuthTokenResponse { header: header(r.header.as_ref()), status: status as i32, token }))
    }
}

fn entry(name: &str, kind: &str) -> ServiceEntry {
    ServiceEntry {
        name: name.into(),
        service_type: Some(service_entry::ServiceType::Type(kind.into())),
        authority: "api.spot.robot".into(),
        user_token_required: true,
        ..Default::default()
    }
}

#[tonic::async_trait]
impl directory_service_server::DirectoryService for Fake {
    async fn get_service_entry(
        &self,
        request: Request<GetServiceEntryRequest>,
    ) -> Result<Response<GetServiceEntryResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let found = SERVICES.iter().find(|(n, _)| *n == r.service_name);
        Ok(Response::new(GetServiceEntryResponse {
            header: header(r.header.as_ref()),
            status: if found.is_some() {
                get_service_entry_response::Status::Ok
            } else {
                get_service_entry_response::Status::NonexistentService
            } as i32,
            service_entry: found.map(|(n, k)| entry(n, k)),
        }))
    }

    async fn list_service_entries(
        &self,
        request: Request<ListServiceEntriesRequest>,
    ) -> Result<Response<ListServiceEntriesResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        Ok(Response::new(ListServiceEntriesResponse {
            header: header(r.header.as_ref()),
            service_entries: SERVICES.iter().map(|(n, k)| entry(n, k)).collect(),
        }))
    }
}

#[tonic::async_trait]
impl time_sync_service_server::TimeSyncService for Fake {
    async fn time_sync_update(
        &self,
        request: Request<TimeSyncUpdateRequest>,
    ) -> Result<Response<TimeSyncUpdateResponse>, Status> {
        self.link().await?;
        let received = local_ns(SystemTime::now());
        let r = request.into_inner();
        let mut s = self.lock();
        let skew = s.config.clock_skew_ns;
        // One clock per robot: a request with another identifier (or none) starts counting anew.
        let id = s.clock_id.clone();
        let samples = if r.previous_round_trip.is_some() && r.clock_identifier == id {
            let n = s.sync_samples.entry(id.clone()).or_insert(0);
            *n += 1;
            *n
        } else {
            0
        };
        let ok = samples >= s.config.time_sync_samples;
        let estimate = TimeSyncEstimate {
            round_trip_time: Some(prost_types::Duration { seconds: 0, nanos: 1_000_000 }),
            clock_skew: Some(crate::time::proto_duration(skew)),
        };
        let mut header = header(r.header.as_ref());
        if let Some(h) = header.as_mut() {
            // The header's times are the robot's.
            h.request_received_timestamp = Some(timestamp(received + skew));
            h.response_timestamp = Some(timestamp(local_ns(SystemTime::now()) + skew));
        }
        Ok(Response::new(TimeSyncUpdateResponse {
            header,
            previous_estimate: None,
            state: Some(TimeSyncState {
                best_estimate: ok.then_some(estimate),
                status: if ok { time_sync_state::Status::Ok } else { time_sync_state::Status::MoreSamplesNeeded }
                    as i32,
                measurement_time: Some(timestamp(received + skew)),
            }),
            clock_identifier: id,
        }))
    }
}

#[tonic::async_trait]
impl lease_service_server::LeaseService for Fake {
    async fn acquire_lease(
        &self,
        request: Request<AcquireLeaseRequest>,
    ) -> Result<Response<AcquireLeaseResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let client = r.header.as_ref().map(|h| h.client_name.clone()).unwrap_or_default();
        let mut s = self.lock();
        let stale_after = s.config.lease_stale_after;
        let (status, lease, owner) = if r.resource != "body" {
            (acquire_lease_response::Status::InvalidResource, None, None)
        } else {
            match s.lease.as_mut() {
                Some(l) if l.owner != client && l.last_use.elapsed() < stale_after => (
                    acquire_lease_response::Status::ResourceAlreadyClaimed,
                    None,
                    Some(LeaseOwner { client_name: l.owner.clone(), user_name: String::new() }),
                ),
                existing => {
                    let record = match existing {
                        Some(l) => {
                            l.sequence[0] += 1;
                            l.owner = client.clone();
                            l.last_use = Instant::now();
                            l.clone()
                        }
                        None => LeaseRecord {
                            epoch: "fake-epoch".into(),
                            sequence: vec![1],
                            owner: client.clone(),
                            last_use: Instant::now(),
                        },
                    };
                    s.lease = Some(record.clone());
                    let lease = Lease {
                        resource: "body".into(),
                        epoch: record.epoch,
                        sequence: record.sequence,
                        client_names: vec![client.clone()],
                    };
                    (
                        acquire_lease_response::Status::Ok,
                        Some(lease),
                        Some(LeaseOwner { client_name: client, user_name: String::new() }),
                    )
                }
            }
        };
        s.stats.lease_owner = s.lease.as_ref().map(|l| l.owner.clone());
        Ok(Response::new(AcquireLeaseResponse {
            header: header(r.header.as_ref()),
            status: status as i32,
            lease,
            lease_owner: owner,
        }))
    }

    async fn take_lease(&self, request: Request<TakeLeaseRequest>) -> Result<Response<TakeLeaseResponse>, Status> {
        self.link().await?;
        // socrates must never take a lease from someone else; the fake counts any attempt.
        self.lock().stats.take_lease_calls += 1;
        Err(Status::permission_denied(format!(
            "fake spot: TakeLease is not for socrates ({:?})",
            request.get_ref().resource
        )))
    }

    async fn return_lease(
        &self,
        request: Request<ReturnLeaseRequest>,
    ) -> Result<Response<ReturnLeaseResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let result = s.use_lease(r.lease.as_ref());
        let ok = result.status == lease_use_result::Status::Ok as i32;
        if ok {
            s.lease = None;
            s.stats.lease_owner = None;
        }
        Ok(Response::new(ReturnLeaseResponse {
            header: header(r.header.as_ref()),
            status: if ok { return_lease_response::Status::Ok } else { return_lease_response::Status::NotActiveLease }
                as i32,
        }))
    }

    async fn list_leases(&self, request: Request<ListLeasesRequest>) -> Result<Response<ListLeasesResponse>, Status> {
        self.link().await?;
        Ok(Response::new(ListLeasesResponse {
            header: header(request.get_ref().header.as_ref()),
            ..Default::default()
        }))
    }

    async fn retain_lease(
        &self,
        request: Request<RetainLeaseRequest>,
    ) -> Result<Response<RetainLeaseResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let result = s.use_lease(r.lease.as_ref());
        Ok(Response::new(RetainLeaseResponse { header: header(r.header.as_ref()), lease_use_result: Some(result) }))
    }
}

#[tonic::async_trait]
impl estop_service_server::EstopService for Fake {
    async fn register_estop_endpoint(
        &self,
        request: Request<RegisterEstopEndpointRequest>,
    ) -> Result<Response<RegisterEstopEndpointResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let status = match &r.new_endpoint {
            _ if r.target_config_id != s.estop_config => register_estop_endpoint_response::Status::ConfigMismatch,
            Some(e) if e.timeout.as_ref().is_some_and(|t| duration_ns(t) > 0) => {
                register_estop_endpoint_response::Status::Success
            }
            _ => register_estop_endpoint_response::Status::InvalidEndpoint,
        };
        let mut new_endpoint = None;
        if status == register_estop_endpoint_response::Status::Success {
            if let Some(mut e) = r.new_endpoint.clone() {
                e.unique_id = format!("endpoint-{}", s.endpoints.len() + 1);
                let timeout = e
                    .timeout
                    .as_ref()
                    .map_or(Duration::from_secs(5), |t| Duration::from_nanos(duration_ns(t).max(0) as u64));
                s.endpoints.push(Endpoint {
                    unique_id: e.unique_id.clone(),
                    timeout,
                    last_checkin: Instant::now(),
                    challenge: None,
                    level: EstopStopLevel::EstopLevelCut as i32,
                });
                new_endpoint = Some(e);
            }
        }
        Ok(Response::new(RegisterEstopEndpointResponse {
            header: header(r.header.as_ref()),
            request: Some(r),
            new_endpoint,
            status: status as i32,
        }))
    }

    async fn deregister_estop_endpoint(
        &self,
        request: Request<DeregisterEstopEndpointRequest>,
    ) -> Result<Response<DeregisterEstopEndpointResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let id = r.target_endpoint.as_ref().map(|e| e.unique_id.clone()).unwrap_or_default();
        let before = s.endpoints.len();
        s.endpoints.retain(|e| e.unique_id != id);
        let status = if s.endpoints.len() < before {
            deregister_estop_endpoint_response::Status::Success
        } else {
            deregister_estop_endpoint_response::Status::EndpointMismatch
        };
        Ok(Response::new(DeregisterEstopEndpointResponse {
            header: header(r.header.as_ref()),
            request: Some(r),
            status: status as i32,
        }))
    }

    async fn estop_check_in(
        &self,
        request: Request<EstopCheckInRequest>,
    ) -> Result<Response<EstopCheckInResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        s.stats.estop_checkins += 1;
        let id = r.endpoint.as_ref().map(|e| e.unique_id.clone()).unwrap_or_default();
        let challenge: u64 = rand::random();
        let (status, release) = match s.endpoints.iter_mut().find(|e| e.unique_id == id) {
            None => (estop_check_in_response::Status::EndpointUnknown, false),
            // The first check-in has nothing to answer; every later one answers the last challenge.
            Some(e) if e.challenge.is_some_and(|c| r.response != !c) => {
                (estop_check_in_response::Status::IncorrectChallengeResponse, false)
            }
            Some(e) => {
                e.challenge = Some(challenge);
                e.last_checkin = Instant::now();
                e.level = r.stop_level;
                (estop_check_in_response::Status::Ok, r.stop_level == EstopStopLevel::EstopLevelNone as i32)
            }
        };
        if status == estop_check_in_response::Status::Ok {
            let all_released = release && s.endpoints.iter().all(|e| e.level == EstopStopLevel::EstopLevelNone as i32);
            if all_released {
                // Released, not powered: motors stay off until someone powers them on again.
                s.estopped = false;
            } else if !release {
                if !s.estopped {
                    tracing::warn!("fake spot: E-stop asserted by endpoint {id}");
                }
                s.estopped = true;
                s.cut_power();
            }
        }
        Ok(Response::new(EstopCheckInResponse {
            header: header(r.header.as_ref()),
            request: Some(r),
            challenge: if status == estop_check_in_response::Status::Ok { challenge } else { 0 },
            status: status as i32,
        }))
    }

    async fn get_estop_config(
        &self,
        request: Request<GetEstopConfigRequest>,
    ) -> Result<Response<GetEstopConfigResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let s = self.lock();
        Ok(Response::new(GetEstopConfigResponse {
            header: header(r.header.as_ref()),
            request: Some(r),
            active_config: Some(EstopConfig { endpoints: Vec::new(), unique_id: s.estop_config.clone() }),
        }))
    }

    async fn set_estop_config(
        &self,
        request: Request<SetEstopConfigRequest>,
    ) -> Result<Response<SetEstopConfigResponse>, Status> {
        self.link().await?;
        Err(Status::unimplemented(format!("fake spot: SetEstopConfig ({:?})", request.get_ref().target_config_id)))
    }

    async fn get_estop_system_status(
        &self,
        request: Request<GetEstopSystemStatusRequest>,
    ) -> Result<Response<GetEstopSystemStatusResponse>, Status> {
        self.link().await?;
        let s = self.lock();
        Ok(Response::new(GetEstopSystemStatusResponse {
            header: header(request.get_ref().header.as_ref()),
            status: Some(EstopSystemStatus {
                endpoints: Vec::new(),
                stop_level: if s.estopped { EstopStopLevel::EstopLevelCut } else { EstopStopLevel::EstopLevelNone }
                    as i32,
                stop_level_details: String::new(),
            }),
        }))
    }
}

#[tonic::async_trait]
impl power_service_server::PowerService for Fake {
    async fn power_command(
        &self,
        request: Request<PowerCommandRequest>,
    ) -> Result<Response<PowerCommandResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let lease = s.use_lease(r.lease.as_ref());
        let mut status = PowerCommandStatus::StatusSuccess;
        let mut id = 0;
        if lease.status != lease_use_result::Status::Ok as i32 {
            status = PowerCommandStatus::StatusInternalError;
        } else if s.estopped {
            status = PowerCommandStatus::StatusEstopped;
        } else {
            s.next_command += 1;
            id = s.next_command;
            if r.request == power_numbers::REQUEST_ON_MOTORS {
                if !matches!(s.motor, Motor::On) {
                    s.motor = Motor::PoweringOn(Instant::now() + s.config.power_on_time);
                }
                s.power_commands.insert(id, true);
                status = PowerCommandStatus::StatusInProgress;
            } else {
                s.cut_power();
                s.power_commands.insert(id, false);
            }
        }
        Ok(Response::new(PowerCommandResponse {
            header: header(r.header.as_ref()),
            lease_use_result: Some(lease),
            status: status as i32,
            power_command_id: id,
            ..Default::default()
        }))
    }

    async fn power_command_feedback(
        &self,
        request: Request<PowerCommandFeedbackRequest>,
    ) -> Result<Response<PowerCommandFeedbackResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let status = match s.power_commands.get(&r.power_command_id).copied() {
            None => PowerCommandStatus::StatusUnknown,
            Some(_) if s.estopped => PowerCommandStatus::StatusEstopped,
            Some(true) if s.powered() => PowerCommandStatus::StatusSuccess,
            Some(true) => PowerCommandStatus::StatusInProgress,
            Some(false) => PowerCommandStatus::StatusSuccess,
        };
        Ok(Response::new(PowerCommandFeedbackResponse {
            header: header(r.header.as_ref()),
            status: status as i32,
            ..Default::default()
        }))
    }

    async fn fan_power_command(
        &self,
        _: Request<FanPowerCommandRequest>,
    ) -> Result<Response<FanPowerCommandResponse>, Status> {
        Err(Status::unimplemented("fake spot: fans"))
    }
    async fn fan_power_command_feedback(
        &self,
        _: Request<FanPowerCommandFeedbackRequest>,
    ) -> Result<Response<FanPowerCommandFeedbackResponse>, Status> {
        Err(Status::unimplemented("fake spot: fans"))
    }
    async fn get_fan_information(
        &self,
        _: Request<GetFanInformationRequest>,
    ) -> Result<Response<GetFanInformationResponse>, Status> {
        Err(Status::unimplemented("fake spot: fans"))
    }
    async fn reset_safety_stop(
        &self,
        _: Request<ResetSafetyStopRequest>,
    ) -> Result<Response<ResetSafetyStopResponse>, Status> {
        Err(Status::unimplemented("fake spot: safety stop"))
    }
}

/// What a robot command asks the body to do.
enum Asked {
    Stand,
    Sit,
    Stop,
    Velocity { v: (f64, f64, f64), end: Option<i128>, frame: String },
    Trajectory { goal: (f64, f64, f64), reference: Option<i128>, after: i128, end: Option<i128>, frame: String },
    Unsupported,
}

fn asked(command: Option<&RobotCommand>) -> Asked {
    use mobility_command::request::Command as M;
    let Some(robot_command::Command::SynchronizedCommand(sync)) = command.and_then(|c| c.command.as_ref()) else {
        return Asked::Unsupported;
    };
    let Some(mobility) = sync.mobility_command.as_ref().and_then(|m| m.command.as_ref()) else {
        return Asked::Unsupported;
    };
    match mobility {
        M::StandRequest(_) => Asked::Stand,
        M::SitRequest(_) => Asked::Sit,
        M::StopRequest(_) => Asked::Stop,
        M::Se2VelocityRequest(r) => {
            let v = r.velocity.as_ref();
            let lin = v.and_then(|v| v.linear.as_ref());
            Asked::Velocity {
                v: (lin.map_or(0.0, |l| l.x), lin.map_or(0.0, |l| l.y), v.map_or(0.0, |v| v.angular)),
                end: r.end_time.as_ref().map(ns_of),
                frame: r.se2_frame_name.clone(),
            }
        }
        M::Se2TrajectoryRequest(r) => {
            let traj = r.trajectory.as_ref();
            let last = traj.and_then(|t| t.points.last());
            let pose = last.and_then(|p| p.pose.as_ref());
            let pos = pose.and_then(|p| p.position.as_ref());
            Asked::Trajectory {
                goal: (
                    pos.map_or(f64::NAN, |p| p.x),
                    pos.map_or(f64::NAN, |p| p.y),
                    pose.map_or(f64::NAN, |p| p.angle),
                ),
                reference: traj.and_then(|t| t.reference_time.as_ref()).map(ns_of),
                after: last.and_then(|p| p.time_since_reference.as_ref()).map_or(0, duration_ns),
                end: r.end_time.as_ref().map(ns_of),
                frame: r.se2_frame_name.clone(),
            }
        }
        _ => Asked::Unsupported,
    }
}

#[tonic::async_trait]
impl robot_command_service_server::RobotCommandService for Fake {
    async fn robot_command(
        &self,
        request: Request<RobotCommandRequest>,
    ) -> Result<Response<RobotCommandResponse>, Status> {
        use robot_command_response::Status as S;
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let lease = s.use_lease(r.lease.as_ref());
        let robot_now = s.robot_now_ns();
        let synced = !r.clock_identifier.is_empty()
            && r.clock_identifier == s.clock_id
            && s.sync_samples.get(&r.clock_identifier).copied().unwrap_or(0) >= s.config.time_sync_samples;
        let asked = asked(r.command.as_ref());
        let mut message = String::new();
        let status = if lease.status != lease_use_result::Status::Ok as i32 {
            s.stats.lease_refused_commands += 1;
            S::Unknown
        } else if !s.powered() {
            S::NotPoweredOn
        } else {
            match asked {
                Asked::Stand => {
                    s.standing = true;
                    s.active = None;
                    S::Ok
                }
                Asked::Sit | Asked::Stop => {
                    s.active = None;
                    if matches!(asked, Asked::Sit) {
                        s.standing = false;
                    }
                    S::Ok
                }
                Asked::Velocity { .. } | Asked::Trajectory { .. } if !synced => {
                    s.stats.no_timesync_commands += 1;
                    S::NoTimesync
                }
                Asked::Velocity { v, end, frame } => {
                    s.stats.velocity_commands += 1;
                    let speed = v.0.hypot(v.1);
                    if speed > 1e-6 && speed < 0.3 {
                        s.stats.slow_velocity_commands += 1;
                    }
                    match end {
                        _ if frame != "body" => {
                            message = format!("unknown frame {frame:?}");
                            S::UnknownFrame
                        }
                        Some(end) if end > robot_now && v.0.is_finite() && v.1.is_finite() && v.2.is_finite() => {
                            s.active = Some(Active::Velocity { v, end_ns: end });
                            S::Ok
                        }
                        Some(_) if !(v.0.is_finite() && v.1.is_finite() && v.2.is_finite()) => S::InvalidRequest,
                        _ => {
                            s.stats.expired_commands += 1;
                            S::Expired
                        }
                    }
                }
                Asked::Trajectory { goal, reference, after, end, frame } => {
                    s.stats.trajectory_commands += 1;
                    match (end, reference) {
                        _ if frame != "odom" => {
                            message = format!("unknown frame {frame:?}");
                            S::UnknownFrame
                        }
                        _ if !(goal.0.is_finite() && goal.1.is_finite() && goal.2.is_finite()) => S::InvalidRequest,
                        (Some(end), Some(reference)) if end > robot_now => {
                            s.active = Some(Active::Trajectory { goal, arrive_ns: reference + after, end_ns: end });
                            S::Ok
                        }
                        _ => {
                            s.stats.expired_commands += 1;
                            S::Expired
                        }
                    }
                }
                Asked::Unsupported => S::Unsupported,
            }
        };
        s.next_command += 1;
        let id = s.next_command;
        Ok(Response::new(RobotCommandResponse {
            header: header(r.header.as_ref()),
            lease_use_result: Some(lease),
            status: status as i32,
            message,
            robot_command_id: if status == S::Ok { id } else { 0 },
        }))
    }

    async fn robot_command_feedback(
        &self,
        request: Request<RobotCommandFeedbackRequest>,
    ) -> Result<Response<RobotCommandFeedbackResponse>, Status> {
        self.link().await?;
        Ok(Response::new(RobotCommandFeedbackResponse {
            header: header(request.get_ref().header.as_ref()),
            ..Default::default()
        }))
    }

    async fn clear_behavior_fault(
        &self,
        _: Request<ClearBehaviorFaultRequest>,
    ) -> Result<Response<ClearBehaviorFaultResponse>, Status> {
        Err(Status::unimplemented("fake spot: behaviour faults"))
    }
}

#[tonic::async_trait]
impl robot_state_service_server::RobotStateService for Fake {
    async fn get_robot_state(
        &self,
        request: Request<RobotStateRequest>,
    ) -> Result<Response<RobotStateResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let mut s = self.lock();
        let robot_now = timestamp(s.robot_now_ns());
        let motor = match s.motor {
            Motor::Off => power_numbers::MOTORS_OFF,
            Motor::PoweringOn(_) => power_numbers::MOTORS_POWERING_ON,
            Motor::On => power_numbers::MOTORS_ON,
        };
        let powered = s.powered();
        let motor = if powered { power_numbers::MOTORS_ON } else { motor };
        let (vx, vy, wz) = s.stats.velocity;
        let (_, _, yaw) = s.body.pose();
        let (c, si) = (yaw.cos(), yaw.sin());
        let state = RobotState {
            power_state: Some(PowerState {
                timestamp: Some(robot_now),
                motor_power_state: motor,
                ..Default::default()
            }),
            estop_states: vec![EStopState {
                timestamp: Some(robot_now),
                name: "software_estop".into(),
                r#type: e_stop_state::Type::Software as i32,
                state: if s.estopped { e_stop_state::State::Estopped } else { e_stop_state::State::NotEstopped } as i32,
                state_description: String::new(),
            }],
            kinematic_state: Some(KinematicState {
                acquisition_timestamp: Some(robot_now),
                transforms_snapshot: Some(frame_tree(s.body.pose())),
                velocity_of_body_in_odom: Some(Se3Velocity {
                    linear: Some(Vec3 { x: vx * c - vy * si, y: vx * si + vy * c, z: 0.0 }),
                    angular: Some(Vec3 { x: 0.0, y: 0.0, z: wz }),
                }),
                ..Default::default()
            }),
            ..Default::default()
        };
        Ok(Response::new(RobotStateResponse { header: header(r.header.as_ref()), robot_state: Some(state) }))
    }

    async fn get_robot_metrics(
        &self,
        _: Request<RobotMetricsRequest>,
    ) -> Result<Response<RobotMetricsResponse>, Status> {
        Err(Status::unimplemented("fake spot: metrics"))
    }
    async fn get_robot_hardware_configuration(
        &self,
        _: Request<RobotHardwareConfigurationRequest>,
    ) -> Result<Response<RobotHardwareConfigurationResponse>, Status> {
        Err(Status::unimplemented("fake spot: hardware configuration"))
    }
    async fn get_robot_link_model(
        &self,
        _: Request<RobotLinkModelRequest>,
    ) -> Result<Response<RobotLinkModelResponse>, Status> {
        Err(Status::unimplemented("fake spot: link model"))
    }
}

fn image_source(name: &str, img: &FakeImage, depth: bool) -> ImageSource {
    ImageSource {
        name: name.into(),
        cols: img.width as i32,
        rows: img.height as i32,
        depth_scale: if depth { 1000.0 } else { 0.0 },
        camera_models: Some(image_source::CameraModels::Pinhole(image_source::PinholeModel {
            intrinsics: Some(image_source::pinhole_model::CameraIntrinsics {
                focal_length: Some(Vec2 { x: img.fx, y: img.fy }),
                principal_point: Some(Vec2 { x: img.cx, y: img.cy }),
                skew: Some(Vec2 { x: 0.0, y: 0.0 }),
            }),
        })),
        image_type: if depth { image_source::ImageType::Depth } else { image_source::ImageType::Visual } as i32,
        ..Default::default()
    }
}

#[tonic::async_trait]
impl image_service_server::ImageService for Fake {
    async fn list_image_sources(
        &self,
        request: Request<ListImageSourcesRequest>,
    ) -> Result<Response<ListImageSourcesResponse>, Status> {
        self.link().await?;
        let pose = self.lock().body.pose();
        let sources = match self.capture(pose).await {
            Some(img) => vec![image_source(COLOR_SOURCE, &img, false), image_source(DEPTH_SOURCE, &img, true)],
            None => Vec::new(),
        };
        Ok(Response::new(ListImageSourcesResponse {
            header: header(request.get_ref().header.as_ref()),
            image_sources: sources,
            transforms_snapshot: None,
        }))
    }

    async fn get_image(&self, request: Request<GetImageRequest>) -> Result<Response<GetImageResponse>, Status> {
        self.link().await?;
        let r = request.into_inner();
        let (robot_now, pose) = {
            let s = self.lock();
            (timestamp(s.robot_now_ns()), s.body.pose())
        };
        let capture = self.capture(pose).await;
        let responses = r
            .image_requests
            .iter()
            .map(|q| {
                let depth = q.image_source_name == DEPTH_SOURCE;
                let known = depth || q.image_source_name == COLOR_SOURCE;
                let Some(img) = capture.as_ref().filter(|_| known) else {
                    return ImageResponse {
                        status: image_response::Status::UnknownCamera as i32,
                        ..Default::default()
                    };
                };
                let (data, format, pixel) = if depth {
                    let Some(mm) = img.depth_mm.as_ref() else {
                        return ImageResponse {
                            status: image_response::Status::UnknownCamera as i32,
                            ..Default::default()
                        };
                    };
                    (
                        mm.iter().flat_map(|d| d.to_le_bytes()).collect(),
                        image::Format::Raw,
                        image::PixelFormat::DepthU16,
                    )
                } else {
                    if q.image_format != image::Format::Jpeg as i32 && q.image_format != image::Format::Unknown as i32 {
                        return ImageResponse {
                            status: image_response::Status::UnsupportedImageFormatRequested as i32,
                            ..Default::default()
                        };
                    }
                    (img.jpeg.clone(), image::Format::Jpeg, image::PixelFormat::RgbU8)
                };
                ImageResponse {
                    shot: Some(ImageCapture {
                        acquisition_time: Some(robot_now),
                        transforms_snapshot: Some(frame_tree(pose)),
                        frame_name_image_sensor: "hand_color_image_sensor".into(),
                        image: Some(Image {
                            cols: img.width as i32,
                            rows: img.height as i32,
                            data,
                            format: format as i32,
                            pixel_format: pixel as i32,
                        }),
                        capture_params: None,
                    }),
                    source: Some(image_source(&q.image_source_name, img, depth)),
                    status: image_response::Status::Ok as i32,
                    custom_param_error: None,
                }
            })
            .collect();
        Ok(Response::new(GetImageResponse { header: header(r.header.as_ref()), image_responses: responses }))
    }
}

/// A running fake Spot.
pub struct FakeSpot {
    fake: Fake,
    addr: SocketAddr,
    ca_pem: Vec<u8>,
    shutdown: tokio_util::sync::CancellationToken,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl std::fmt::Debug for FakeSpot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FakeSpot").field("addr", &self.addr).finish()
    }
}

/// Why the fake could not start.
#[derive(Debug, thiserror::Error)]
pub enum FakeError {
    #[error("fake spot certificates: {0}")]
    Certificate(#[from] rcgen::Error),
    #[error("fake spot socket: {0}")]
    Io(#[from] std::io::Error),
    #[error("fake spot TLS: {0}")]
    Transport(#[from] tonic::transport::Error),
}

impl FakeSpot {
    /// Serves on `bind` (port 0 for any) with a fresh CA and a certificate for the Spot
    /// authorities; physics at 100 Hz.
    pub async fn start(
        bind: SocketAddr,
        config: FakeSpotConfig,
        body: Box<dyn Body>,
        camera: Option<Arc<dyn Camera>>,
    ) -> Result<Self, FakeError> {
        let ca_key = rcgen::KeyPair::generate()?;
        let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new())?;
        ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        ca_params.distinguished_name.push(rcgen::DnType::CommonName, "fake spot CA");
        let ca = rcgen::CertifiedIssuer::self_signed(ca_params, ca_key)?;
        let key = rcgen::KeyPair::generate()?;
        let names: Vec<String> = AUTHORITIES.iter().map(|a| (*a).to_owned()).collect();
        let cert = rcgen::CertificateParams::new(names)?.signed_by(&key, &ca)?;
        let identity = Identity::from_pem(cert.pem(), key.serialize_pem());

        let state = State {
            clock_id: format!("fake-clock-{}", rand::random::<u32>()),
            config: config.clone(),
            body,
            tokens: HashMap::new(),
            next_token: 0,
            sync_samples: HashMap::new(),
            lease: None,
            endpoints: Vec::new(),
            estop_config: "fake-estop-config".into(),
            estopped: false,
            motor: Motor::Off,
            standing: false,
            active: None,
            next_command: 0,
            power_commands: HashMap::new(),
            black_hole_until: None,
            stats: FakeStatus::default(),
        };
        let fake = Fake(Arc::new(Mutex::new(state)), camera);
        let listener = tokio::net::TcpListener::bind(bind).await?;
        let addr = listener.local_addr()?;
        let shutdown = tokio_util::sync::CancellationToken::new();

        let auth = {
            let fake = fake.clone();
            move |request: Request<()>| -> Result<Request<()>, Status> {
                let token = request
                    .metadata()
                    .get("authorization")
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.strip_prefix("Bearer "))
                    .map(str::to_owned);
                let mut s = fake.lock();
                let now = Instant::now();
                match token.as_ref().and_then(|t| s.tokens.get(t)) {
                    Some(expiry) if *expiry > now => Ok(request),
                    _ => {
                        s.stats.unauthenticated += 1;
                        Err(Status::unauthenticated("fake spot: missing, unknown or expired token"))
                    }
                }
            }
        };
        let router = Server::builder()
            .tls_config(ServerTlsConfig::new().identity(identity))?
            .add_service(auth_service_server::AuthServiceServer::new(fake.clone()))
            .add_service(directory_service_server::DirectoryServiceServer::with_interceptor(fake.clone(), auth.clone()))
            .add_service(time_sync_service_server::TimeSyncServiceServer::with_interceptor(fake.clone(), auth.clone()))
            .add_service(lease_service_server::LeaseServiceServer::with_interceptor(fake.clone(), auth.clone()))
            .add_service(estop_service_server::EstopServiceServer::with_interceptor(fake.clone(), auth.clone()))
            .add_service(power_service_server::PowerServiceServer::with_interceptor(fake.clone(), auth.clone()))
            .add_service(robot_command_service_server::RobotCommandServiceServer::with_interceptor(
                fake.clone(),
                auth.clone(),
            ))
            .add_service(robot_state_service_server::RobotStateServiceServer::with_interceptor(
                fake.clone(),
                auth.clone(),
            ))
            .add_service(image_service_server::ImageServiceServer::with_interceptor(fake.clone(), auth));
        let incoming = tokio_stream::wrappers::TcpListenerStream::new(listener);
        let stop = shutdown.clone();
        let server = tokio::spawn(async move {
            if let Err(e) = router.serve_with_incoming_shutdown(incoming, stop.cancelled_owned()).await {
                tracing::error!("fake spot server: {e}");
            }
        });
        let physics = {
            let fake = fake.clone();
            let stop = shutdown.clone();
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(Duration::from_millis(10));
                tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
                let mut last = Instant::now();
                loop {
                    tokio::select! {
                        _ = stop.cancelled() => break,
                        _ = tick.tick() => {}
                    }
                    let now = Instant::now();
                    fake.lock().physics((now - last).as_secs_f64().min(0.1));
                    last = now;
                }
            })
        };
        tracing::info!(%addr, "fake spot serving");
        Ok(Self { fake, addr, ca_pem: ca.pem().into_bytes(), shutdown, tasks: vec![server, physics] })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The CA that signed the fake's certificate (PEM).
    pub fn ca_pem(&self) -> &[u8] {
        &self.ca_pem
    }

    /// What it has seen and does now.
    pub fn status(&self) -> FakeStatus {
        let mut s = self.fake.lock();
        let mut status = s.stats.clone();
        status.motors_on = s.powered();
        status.standing = s.standing;
        status.estopped = s.estopped;
        status.pose = s.body.pose();
        status.lease_owner = s.lease.as_ref().map(|l| l.owner.clone());
        status
    }

    /// The robot's clock now, nanoseconds since the epoch.
    pub fn robot_now_ns(&self) -> i128 {
        self.fake.lock().robot_now_ns()
    }

    /// A tablet takes the body lease (a higher sequence, another owner), as `TakeLease` does.
    pub fn tablet_takes_lease(&self) {
        let mut s = self.fake.lock();
        let record = match s.lease.take() {
            Some(mut l) => {
                l.sequence[0] += 1;
                l.owner = "tablet".into();
                l.last_use = Instant::now();
                l
            }
            None => LeaseRecord {
                epoch: "fake-epoch".into(),
                sequence: vec![1],
                owner: "tablet".into(),
                last_use: Instant::now(),
            },
        };
        s.lease = Some(record);
        // The tablet's first act: stop.
        s.active = None;
    }

    /// Drops the link for `d`: every RPC hangs until then and fails.
    pub fn black_hole(&self, d: Duration) {
        self.fake.lock().black_hole_until = Some(Instant::now() + d);
    }

    /// Every token minted so far stops working.
    pub fn expire_tokens(&self) {
        let now = Instant::now();
        for expiry in self.fake.lock().tokens.values_mut() {
            *expiry = now;
        }
    }

    /// Stops serving.
    pub async fn stop(self) {
        self.shutdown.cancel();
        for t in self.tasks {
            let _ = t.await;
        }
    }
}
