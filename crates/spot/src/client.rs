//! One call per RPC, with the session's auth token, the request header and typed errors.
//!
//! Channels are TLS to the robot's address with the server name (and `:authority`) of the
//! service's authority (`auth.spot.robot`, `api.spot.robot`): the robot's certificate names the
//! authorities, not its IP. Channels connect lazily and reconnect by themselves after a reset.

use std::sync::{Arc, RwLock};
use std::time::{Duration, SystemTime};

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Uri};
use tonic::{Code, Request, Status};

use crate::api::*;
use crate::config::SpotConfig;
use crate::time::{local_ns, ns_of, round_trip_estimate, timestamp, RobotClock};

/// The services socrates uses, by directory name and type (the directory itself first).
pub const SERVICES: [(&str, &str); 8] = [
    ("directory", "bosdyn.api.DirectoryService"),
    ("time-sync", "bosdyn.api.TimeSyncService"),
    ("lease", "bosdyn.api.LeaseService"),
    ("estop", "bosdyn.api.EstopService"),
    ("power", "bosdyn.api.PowerService"),
    ("robot-command", "bosdyn.api.RobotCommandService"),
    ("robot-state", "bosdyn.api.RobotStateService"),
    ("image", "bosdyn.api.ImageService"),
];

/// Why a Spot call failed.
#[derive(Debug, thiserror::Error)]
pub enum SpotError {
    #[error("Spot address {0}: {1}")]
    Address(String, String),
    #[error("{rpc}: the link is down or the robot does not answer ({status})")]
    Link { rpc: &'static str, status: Status },
    #[error("{rpc}: {status}")]
    Rpc { rpc: &'static str, status: Status },
    #[error("login refused: {0}")]
    Login(String),
    #[error("the robot has no {0} service")]
    NoService(&'static str),
    #[error("time sync did not converge in {0} round trips")]
    TimeSync(usize),
    #[error("the body lease is held by {owner}")]
    LeaseClaimed { owner: String },
    #[error("lease lost to {owner}")]
    LeaseLost { owner: String },
    #[error("E-stop: {0}")]
    Estop(String),
    #[error("power: {0}")]
    Power(String),
    #[error("the robot refused the command: {0}")]
    Command(String),
    #[error("the robot's reply lacks {0}")]
    Reply(&'static str),
}

impl SpotError {
    /// A dropped link or a robot that does not answer (as opposed to a refusal).
    pub fn is_link(&self) -> bool {
        matches!(self, SpotError::Link { .. })
    }
}

fn rpc_error(rpc: &'static str, status: Status) -> SpotError {
    match status.code() {
        Code::Unavailable | Code::DeadlineExceeded | Code::Cancelled | Code::Unknown => SpotError::Link { rpc, status },
        _ => SpotError::Rpc { rpc, status },
    }
}

/// Adds `authorization: Bearer <token>` to every call but auth's.
#[derive(Clone, Default)]
pub struct BearerToken(Arc<RwLock<Option<MetadataValue<Ascii>>>>);

impl std::fmt::Debug for BearerToken {
    // The token never reaches a log.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("BearerToken(***)")
    }
}

impl tonic::service::Interceptor for BearerToken {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        let token = self.0.read().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
        if let Some(token) = token {
            request.metadata_mut().insert("authorization", token);
        }
        Ok(request)
    }
}

type Authed = InterceptedService<Channel, BearerToken>;

/// How a velocity or trajectory command ended.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandOutcome {
    Accepted,
    /// `STATUS_EXPIRED`: the `end_time` was already past in robot time (the clock estimate is off).
    Expired,
    /// `STATUS_NO_TIMESYNC`: the robot does not know our clock.
    NoTimeSync,
    NotPoweredOn,
    /// The lease is not the robot's current one.
    LeaseLost {
        owner: String,
    },
    Refused(String),
}

/// The robot's state as socrates uses it.
#[derive(Debug, Clone, PartialEq)]
pub struct SpotState {
    /// `odom → body`: x, y, yaw.
    pub odom_body: (f64, f64, f64),
    /// Body-frame velocity: vx, vy, wz.
    pub velocity: (f64, f64, f64),
    pub motors_on: bool,
    pub estopped: bool,
    /// Robot time of the state.
    pub robot_time_ns: i128,
}

/// A camera capture.
#[derive(Debug, Clone)]
pub struct SpotImage {
    pub jpeg: Vec<u8>,
    pub width: u32,
    pub height: u32,
    pub intrinsics: (f64, f64, f64, f64),
    pub depth_mm: Option<Vec<u16>>,
    /// Robot time of capture and the body's odom pose then.
    pub robot_time_ns: i128,
    pub odom_body: Option<(f64, f64, f64)>,
}

/// The API clients of one Spot.
#[derive(Clone)]
pub struct SpotClient {
    auth: Channel,
    api: Channel,
    /// The lease is retained on a channel of its own, so a queue of commands cannot starve it.
    lease: Channel,
    token: BearerToken,
    config: Arc<SpotConfig>,
}

impl std::fmt::Debug for SpotClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpotClient").field("hostname", &self.config.hostname).finish()
    }
}

fn channel(config: &SpotConfig, authority: &str) -> Result<Channel, SpotError> {
    let address = format!("https://{}:{}", config.hostname, config.port);
    let bad = |e: &dyn std::fmt::Display| SpotError::Address(address.clone(), e.to_string());
    let origin: Uri =
        format!("https://{authority}").parse().map_err(|e: tonic::codegen::http::uri::InvalidUri| bad(&e))?;
    let tls = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(&config.ca_cert_pem)).domain_name(authority);
    let endpoint = Endpoint::from_shared(address.clone())
        .map_err(|e| bad(&e))?
        .origin(origin)
        .tls_config(tls)
        .map_err(|e| bad(&e))?
        .timeout(config.rpc_timeout)
        .connect_timeout(config.rpc_timeout)
        .tcp_nodelay(true);
    Ok(endpoint.connect_lazy())
}

fn quat_yaw(q: &Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// `odom → body` from a frame tree in which body's parent is odom.
pub fn odom_body(tree: &FrameTreeSnapshot) -> Option<(f64, f64, f64)> {
    let edge = tree.child_to_parent_edge_map.get("body")?;
    if edge.parent_frame_name != "odom" {
        return None;
    }
    let pose = edge.parent_tform_child.as_ref()?;
    let p = pose.position.as_ref()?;
    let yaw = pose.rotation.as_ref().map_or(0.0, quat_yaw);
    Some((p.x, p.y, yaw)).filter(|(x, y, t)| x.is_finite() && y.is_finite() && t.is_finite())
}

impl SpotClient {
    /// Channels to the robot (nothing is sent yet).
    pub fn new(config: Arc<SpotConfig>) -> Result<Self, SpotError> {
        Ok(Self {
            auth: channel(&config, "auth.spot.robot")?,
            api: channel(&config, "api.spot.robot")?,
            lease: channel(&config, "api.spot.robot")?,
            token: BearerToken::default(),
            config,
        })
    }

    pub fn config(&self) -> &SpotConfig {
        &self.config
    }

    fn header(&self) -> Option<RequestHeader> {
        Some(RequestHeader {
            request_timestamp: Some(timestamp(local_ns(SystemTime::now()))),
            client_name: self.config.client_name.clone(),
            disable_rpc_logging: false,
        })
    }

    fn authed(&self) -> Authed {
        InterceptedService::new(self.api.clone(), self.token.clone())
    }

    /// Logs in with the credentials (or exchanges the current token for a fresh one).
    pub async fn authenticate(&self) -> Result<(), SpotError> {
        let mut client = auth_service_client::AuthServiceClient::new(self.auth.clone());
        let reply = client
            .get_auth_token(GetAuthTokenRequest {
                header: self.header(),
                username: self.config.credentials.username.clone(),
                password: self.config.credentials.password.clone(),
                token: String::new(),
            })
            .await
            .map_err(|s| rpc_error("GetAuthToken", s))?
            .into_inner();
        if reply.status != get_auth_token_response::Status::Ok as i32 {
            let why = get_auth_token_response::Status::try_from(reply.status)
                .map_or_else(|_| format!("status {}", reply.status), |s| s.as_str_name().to_owned());
            return Err(SpotError::Login(why));
        }
        let value: MetadataValue<Ascii> =
            format!("Bearer {}", reply.token).parse().map_err(|_| SpotError::Login("the token is not ASCII".into()))?;
        *self.token.0.write().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(value);
        Ok(())
    }

    /// Runs `call`; a call refused for its token mints a new one and runs once more.
    async fn with_auth<T, F, Fut>(&self, rpc: &'static str, call: F) -> Result<T, SpotError>
    where
        F: Fn() -> Fut,
        Fut: std::future::Future<Output = Result<T, Status>>,
    {
        match call().await {
            Err(s) if s.code() == Code::Unauthenticated => {
                tracing::info!("{rpc}: token refused ({}): minting a new one", s.message());
                self.authenticate().await?;
                call().await.map_err(|s| rpc_error(rpc, s))
            }
            other => other.map_err(|s| rpc_error(rpc, s)),
        }
    }

    /// Checks that the robot runs every service socrates needs.
    pub async fn check_directory(&self) -> Result<(), SpotError> {
        let reply = self
            .with_auth("ListServiceEntries", || {
                let mut c = directory_service_client::DirectoryServiceClient::new(self.authed());
                let header = self.header();
                async move { c.list_service_entries(ListServiceEntriesRequest { header }).await.map(|r| r.into_inner()) }
            })
            .await?;
        for &(name, kind) in &SERVICES[1..] {
            let found = reply.service_entries.iter().any(|e| {
                e.name == name || matches!(&e.service_type, Some(service_entry::ServiceType::Type(t)) if t == kind)
            });
            if !found {
                return Err(SpotError::NoService(name));
            }
        }
        Ok(())
    }

    /// Time sync: round trips until the robot's estimate is `STATUS_OK` (at least `rounds`).
    pub async fn time_sync(&self, rounds: usize) -> Result<RobotClock, SpotError> {
        let mut clock_id = String::new();
        let mut previous: Option<TimeSyncRoundTrip> = None;
        let mut own: Vec<(i128, i128)> = Vec::new();
        let limit = rounds.max(2) * 4;
        for round in 0..limit {
            let client_tx = local_ns(SystemTime::now());
            let request = TimeSyncUpdateRequest {
                header: self.header(),
                previous_round_trip: previous,
                clock_identifier: clock_id.clone(),
            };
            let reply = self
                .with_auth("TimeSyncUpdate", || {
                    let mut c = time_sync_service_client::TimeSyncServiceClient::new(self.authed());
                    let request = request.clone();
                    async move { c.time_sync_update(request).await.map(|r| r.into_inner()) }
                })
                .await?;
            let client_rx = local_ns(SystemTime::now());
            let header = reply.header.as_ref().ok_or(SpotError::Reply("a header"))?;
            let server_rx = header.request_received_timestamp.as_ref().ok_or(SpotError::Reply("a receive time"))?;
            let server_tx = header.response_timestamp.as_ref().ok_or(SpotError::Reply("a response time"))?;
            own.push(round_trip_estimate(client_tx, ns_of(server_rx), ns_of(server_tx), client_rx));
            previous = Some(TimeSyncRoundTrip {
                client_tx: Some(timestamp(client_tx)),
                server_rx: Some(*server_rx),
                server_tx: Some(*server_tx),
                client_rx: Some(timestamp(client_rx)),
            });
            clock_id = reply.clock_identifier.clone();
            let state = reply.state.as_ref();
            let ok = state.is_some_and(|s| s.status == time_sync_state::Status::Ok as i32);
            if ok && round + 1 >= rounds {
                let best = state.and_then(|s| s.best_estimate.as_ref());
                let skew = best.and_then(|b| b.clock_skew.as_ref()).map(crate::time::duration_ns);
                let rtt = best.and_then(|b| b.round_trip_time.as_ref()).map_or(0, crate::time::duration_ns);
                // The robot's estimate where it gives one, else the best of our own round trips.
                let (skew, rtt) = match skew {
                    Some(s) => (s, rtt),
                    None => own.iter().copied().min_by_key(|(_, rtt)| *rtt).ok_or(SpotError::TimeSync(round + 1))?,
                };
                return Ok(RobotClock {
                    clock_identifier: clock_id,
                    skew_ns: skew,
                    round_trip: Duration::from_nanos(rtt.max(0) as u64),
                });
            }
        }
        Err(SpotError::TimeSync(limit))
    }

    /// `AcquireLease` on the body (never `TakeLease`: a lease someone else holds stays theirs).
    pub async fn acquire_lease(&self) -> Result<Lease, SpotError> {
        let reply = self
            .with_auth("AcquireLease", || {
                let mut c = lease_service_client::LeaseServiceClient::new(self.authed());
                let header = self.header();
                async move {
                    c.acquire_lease(AcquireLeaseRequest { header, resource: "body".into() })
                        .await
                        .map(|r| r.into_inner())
                }
            })
            .await?;
        match acquire_lease_response::Status::try_from(reply.status) {
            Ok(acquire_lease_response::Status::Ok) => reply.lease.ok_or(SpotError::Reply("a lease")),
            Ok(acquire_lease_response::Status::ResourceAlreadyClaimed) => Err(SpotError::LeaseClaimed {
                owner: reply.lease_owner.map_or_else(|| "someone".into(), |o| o.client_name),
            }),
            other => {
                Err(SpotError::Rpc { rpc: "AcquireLease", status: Status::failed_precondition(format!("{other:?}")) })
            }
        }
    }

    /// `RetainLease`, on the lease's own channel. `Err(LeaseLost)` when it is no longer ours.
    pub async fn retain_lease(&self, lease: &Lease) -> Result<(), SpotError> {
        let token = self.token.clone();
        let reply = self
            .with_auth("RetainLease", || {
                let mut c = lease_service_client::LeaseServiceClient::new(InterceptedService::new(
                    self.lease.clone(),
                    token.clone(),
                ));
                let request = RetainLeaseRequest { header: self.header(), lease: Some(lease.clone()) };
                async move { c.retain_lease(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        lease_check(reply.lease_use_result.as_ref())
    }

    /// Gives the lease back.
    pub async fn return_lease(&self, lease: &Lease) -> Result<(), SpotError> {
        self.with_auth("ReturnLease", || {
            let mut c = lease_service_client::LeaseServiceClient::new(self.authed());
            let request = ReturnLeaseRequest { header: self.header(), lease: Some(lease.clone()) };
            async move { c.return_lease(request).await.map(|_| ()) }
        })
        .await
    }

    /// Registers our E-stop endpoint in the robot's active configuration.
    pub async fn register_estop(&self, timeout: Duration) -> Result<EstopEndpoint, SpotError> {
        let config = self
            .with_auth("GetEstopConfig", || {
                let mut c = estop_service_client::EstopServiceClient::new(self.authed());
                let request = GetEstopConfigRequest { header: self.header(), target_config_id: String::new() };
                async move { c.get_estop_config(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        let config_id = config.active_config.map(|c| c.unique_id).unwrap_or_default();
        let endpoint = EstopEndpoint {
            role: "PDB_rooted".into(),
            name: self.config.client_name.clone(),
            unique_id: String::new(),
            timeout: Some(crate::time::from_std(self.config.estop_timeout.max(timeout))),
            cut_power_timeout: Some(crate::time::from_std(
                self.config.estop_timeout.max(timeout) + Duration::from_secs(4),
            )),
        };
        let reply = self
            .with_auth("RegisterEstopEndpoint", || {
                let mut c = estop_service_client::EstopServiceClient::new(self.authed());
                let request = RegisterEstopEndpointRequest {
                    header: self.header(),
                    target_endpoint: None,
                    target_config_id: config_id.clone(),
                    new_endpoint: Some(endpoint.clone()),
                };
                async move { c.register_estop_endpoint(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        if reply.status != register_estop_endpoint_response::Status::Success as i32 {
            return Err(SpotError::Estop(format!("registering the endpoint: status {}", reply.status)));
        }
        reply.new_endpoint.ok_or(SpotError::Reply("the registered endpoint"))
    }

    /// Checks in at `level`, answering `challenge` (the last reply's); returns the next challenge.
    pub async fn estop_check_in(
        &self,
        endpoint: &EstopEndpoint,
        challenge: Option<u64>,
        level: EstopStopLevel,
    ) -> Result<u64, SpotError> {
        let reply = self
            .with_auth("EstopCheckIn", || {
                let mut c = estop_service_client::EstopServiceClient::new(self.authed());
                let request = EstopCheckInRequest {
                    header: self.header(),
                    endpoint: Some(endpoint.clone()),
                    challenge: challenge.unwrap_or(0),
                    response: challenge.map_or(0, |c| !c),
                    stop_level: level as i32,
                };
                async move { c.estop_check_in(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        match estop_check_in_response::Status::try_from(reply.status) {
            Ok(estop_check_in_response::Status::Ok) => Ok(reply.challenge),
            other => Err(SpotError::Estop(format!("check-in refused: {other:?}"))),
        }
    }

    /// Removes our E-stop endpoint.
    pub async fn deregister_estop(&self, endpoint: &EstopEndpoint) -> Result<(), SpotError> {
        self.with_auth("DeregisterEstopEndpoint", || {
            let mut c = estop_service_client::EstopServiceClient::new(self.authed());
            let request = DeregisterEstopEndpointRequest {
                header: self.header(),
                target_endpoint: Some(endpoint.clone()),
                target_config_id: String::new(),
            };
            async move { c.deregister_estop_endpoint(request).await.map(|_| ()) }
        })
        .await
    }

    /// Motor power on (or off), polling the feedback until it is done or `within` passes.
    pub async fn power(&self, lease: &Lease, on: bool, within: Duration) -> Result<(), SpotError> {
        let request = if on { power_numbers::REQUEST_ON_MOTORS } else { power_numbers::REQUEST_OFF_MOTORS };
        let reply = self
            .with_auth("PowerCommand", || {
                let mut c = power_service_client::PowerServiceClient::new(self.authed());
                let request = PowerCommandRequest { header: self.header(), lease: Some(lease.clone()), request };
                async move { c.power_command(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        lease_check(reply.lease_use_result.as_ref())?;
        let mut status = reply.status;
        let deadline = tokio::time::Instant::now() + within;
        loop {
            match PowerCommandStatus::try_from(status) {
                Ok(PowerCommandStatus::StatusSuccess) => return Ok(()),
                Ok(PowerCommandStatus::StatusInProgress) if tokio::time::Instant::now() < deadline => {}
                Ok(PowerCommandStatus::StatusEstopped) => {
                    return Err(SpotError::Power("the robot is E-stopped (motor lockout)".into()))
                }
                Ok(s) => return Err(SpotError::Power(s.as_str_name().to_owned())),
                Err(_) => return Err(SpotError::Power(format!("status {status}"))),
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
            let id = reply.power_command_id;
            status = self
                .with_auth("PowerCommandFeedback", || {
                    let mut c = power_service_client::PowerServiceClient::new(self.authed());
                    let request = PowerCommandFeedbackRequest { header: self.header(), power_command_id: id };
                    async move { c.power_command_feedback(request).await.map(|r| r.into_inner().status) }
                })
                .await?;
        }
    }

    async fn command(
        &self,
        lease: &Lease,
        clock: Option<&RobotClock>,
        mobility: mobility_command::request::Command,
    ) -> Result<CommandOutcome, SpotError> {
        let command = RobotCommand {
            command: Some(robot_command::Command::SynchronizedCommand(synchronized_command::Request {
                mobility_command: Some(mobility_command::Request { command: Some(mobility), params: None }),
                ..Default::default()
            })),
        };
        let reply = self
            .with_auth("RobotCommand", || {
                let mut c = robot_command_service_client::RobotCommandServiceClient::new(self.authed());
                let request = RobotCommandRequest {
                    header: self.header(),
                    lease: Some(lease.clone()),
                    command: Some(command.clone()),
                    clock_identifier: clock.map(|c| c.clock_identifier.clone()).unwrap_or_default(),
                };
                async move { c.robot_command(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        if let Err(SpotError::LeaseLost { owner }) = lease_check(reply.lease_use_result.as_ref()) {
            return Ok(CommandOutcome::LeaseLost { owner });
        }
        use robot_command_response::Status as S;
        Ok(match S::try_from(reply.status) {
            Ok(S::Ok) => CommandOutcome::Accepted,
            Ok(S::Expired) => CommandOutcome::Expired,
            Ok(S::NoTimesync) => CommandOutcome::NoTimeSync,
            Ok(S::NotPoweredOn) => CommandOutcome::NotPoweredOn,
            Ok(s) => CommandOutcome::Refused(format!("{} {}", s.as_str_name(), reply.message).trim().to_owned()),
            Err(_) => CommandOutcome::Refused(format!("status {}", reply.status)),
        })
    }

    /// Stand up.
    pub async fn stand(&self, lease: &Lease) -> Result<CommandOutcome, SpotError> {
        self.command(lease, None, mobility_command::request::Command::StandRequest(stand_command::Request {})).await
    }

    /// Sit down.
    pub async fn sit(&self, lease: &Lease) -> Result<CommandOutcome, SpotError> {
        self.command(lease, None, mobility_command::request::Command::SitRequest(sit_command::Request {})).await
    }

    /// Body-frame velocity until `clock`'s now + `horizon` (robot time).
    pub async fn velocity(
        &self,
        lease: &Lease,
        clock: &RobotClock,
        v: (f64, f64, f64),
        horizon: Duration,
    ) -> Result<CommandOutcome, SpotError> {
        let request = se2_velocity_command::Request {
            end_time: Some(clock.robot_in(horizon)),
            se2_frame_name: "body".into(),
            velocity: Some(Se2Velocity { linear: Some(Vec2 { x: v.0, y: v.1 }), angular: v.2 }),
            slew_rate_limit: None,
        };
        self.command(lease, Some(clock), mobility_command::request::Command::Se2VelocityRequest(request)).await
    }

    /// To `goal` in the odom frame, arriving `arrive` from now, held until `arrive + hold`.
    pub async fn trajectory(
        &self,
        lease: &Lease,
        clock: &RobotClock,
        goal: (f64, f64, f64),
        arrive: Duration,
        hold: Duration,
    ) -> Result<CommandOutcome, SpotError> {
        let request = se2_trajectory_command::Request {
            end_time: Some(clock.robot_in(arrive + hold)),
            se2_frame_name: "odom".into(),
            trajectory: Some(Se2Trajectory {
                points: vec![Se2TrajectoryPoint {
                    pose: Some(Se2Pose { position: Some(Vec2 { x: goal.0, y: goal.1 }), angle: goal.2 }),
                    time_since_reference: Some(crate::time::from_std(arrive)),
                }],
                reference_time: Some(clock.robot_now()),
                interpolation: 0,
            }),
        };
        self.command(lease, Some(clock), mobility_command::request::Command::Se2TrajectoryRequest(request)).await
    }

    /// The robot's state.
    pub async fn robot_state(&self) -> Result<SpotState, SpotError> {
        let reply = self
            .with_auth("GetRobotState", || {
                let mut c = robot_state_service_client::RobotStateServiceClient::new(self.authed());
                let header = self.header();
                async move { c.get_robot_state(RobotStateRequest { header }).await.map(|r| r.into_inner()) }
            })
            .await?;
        let state = reply.robot_state.ok_or(SpotError::Reply("a robot state"))?;
        let kin = state.kinematic_state.as_ref().ok_or(SpotError::Reply("a kinematic state"))?;
        let pose = kin
            .transforms_snapshot
            .as_ref()
            .and_then(odom_body)
            .ok_or(SpotError::Reply("odom → body in the frame tree"))?;
        let velocity = kin.velocity_of_body_in_odom.as_ref().map_or((0.0, 0.0, 0.0), |v| {
            let lin = v.linear.as_ref().map_or((0.0, 0.0), |l| (l.x, l.y));
            let (c, s) = (pose.2.cos(), pose.2.sin());
            (lin.0 * c + lin.1 * s, -lin.0 * s + lin.1 * c, v.angular.as_ref().map_or(0.0, |a| a.z))
        });
        let motors_on = state.power_state.as_ref().is_some_and(|p| p.motor_power_state == power_numbers::MOTORS_ON);
        let estopped = state.estop_states.iter().any(|e| e.state == e_stop_state::State::Estopped as i32);
        Ok(SpotState {
            odom_body: pose,
            velocity,
            motors_on,
            estopped,
            robot_time_ns: kin.acquisition_timestamp.as_ref().map_or(0, ns_of),
        })
    }

    /// One colour JPEG (and its aligned depth, if configured) in one request.
    pub async fn image(&self) -> Result<SpotImage, SpotError> {
        let mut requests = vec![ImageRequest {
            image_source_name: self.config.color_source.clone(),
            quality_percent: 75.0,
            image_format: image::Format::Jpeg as i32,
            ..Default::default()
        }];
        if let Some(depth) = &self.config.depth_source {
            requests.push(ImageRequest {
                image_source_name: depth.clone(),
                image_format: image::Format::Raw as i32,
                pixel_format: image::PixelFormat::DepthU16 as i32,
                ..Default::default()
            });
        }
        let reply = self
            .with_auth("GetImage", || {
                let mut c = image_service_client::ImageServiceClient::new(self.authed());
                let request = GetImageRequest { header: self.header(), image_requests: requests.clone() };
                async move { c.get_image(request).await.map(|r| r.into_inner()) }
            })
            .await?;
        let mut responses = reply.image_responses.into_iter();
        let color = responses.next().ok_or(SpotError::Reply("an image"))?;
        if color.status != image_response::Status::Ok as i32 {
            return Err(SpotError::Command(format!(
                "image source {:?}: status {}",
                self.config.color_source, color.status
            )));
        }
        let shot = color.shot.ok_or(SpotError::Reply("an image capture"))?;
        let img = shot.image.ok_or(SpotError::Reply("image data"))?;
        let intrinsics = match color.source.and_then(|s| s.camera_models) {
            Some(image_source::CameraModels::Pinhole(p)) => p.intrinsics.map(|i| {
                let f = i.focal_length.unwrap_or_default();
                let c = i.principal_point.unwrap_or_default();
                (f.x, f.y, c.x, c.y)
            }),
            _ => None,
        }
        .ok_or(SpotError::Reply("pinhole intrinsics"))?;
        let (width, height) = (img.cols.max(0) as u32, img.rows.max(0) as u32);
        let depth_mm = responses.next().filter(|d| d.status == image_response::Status::Ok as i32).and_then(|d| {
            let scale = d.source.as_ref().map_or(1000.0, |s| if s.depth_scale > 0.0 { s.depth_scale } else { 1000.0 });
            let data = d.shot?.image?;
            (data.cols.max(0) as u32 == width
                && data.rows.max(0) as u32 == height
                && data.data.len() == (width * height * 2) as usize)
                .then(|| {
                    data.data
                        .chunks_exact(2)
                        .map(|b| {
                            let raw = f64::from(u16::from_le_bytes([b[0], b[1]]));
                            (raw / scale * 1000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16
                        })
                        .collect()
                })
        });
        Ok(SpotImage {
            jpeg: img.data,
            width,
            height,
            intrinsics,
            depth_mm,
            robot_time_ns: shot.acquisition_time.as_ref().map_or(0, ns_of),
            odom_body: shot.transforms_snapshot.as_ref().and_then(odom_body),
        })
    }
}

/// `Ok` for a lease the robot accepted; `LeaseLost` with the new owner for one it did not.
fn lease_check(result: Option<&LeaseUseResult>) -> Result<(), SpotError> {
    let Some(r) = result else { return Ok(()) };
    match lease_use_result::Status::try_from(r.status) {
        Ok(lease_use_result::Status::Ok) => Ok(()),
        _ => Err(SpotError::LeaseLost {
            owner: r
                .owner
                .as_ref()
                .map(|o| o.client_name.clone())
                .filter(|n| !n.is_empty())
                .unwrap_or_else(|| "another client".into()),
        }),
    }
}
