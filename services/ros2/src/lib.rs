//! The ROS 2 bridge and the MCAP mission recorder.
//!
//! The bridge ([`run`]) shows a socrates robot to ROS 2 tools that use rmw_zenoh (RViz2,
//! `ros2 topic echo`, Foxglove through a ROS 2 bridge) on the same Zenoh network, without
//! linking ROS: it republishes the robot's state, scan and camera, the map and the search's
//! prior as ROS 2 topics in rmw_zenoh's key, attachment and liveliness formats, and turns
//! `/cmd_vel` twists into teleop velocity commands that go through the robot's command mux,
//! safety gate and collision monitor like any other driver's.
//!
//! The recorder ([`record::start`]) writes a mission to MCAP.

pub mod record;

use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use socrates_map::AnnotatedMap;
use socrates_proto::{CommandSource, Keys, Pose2D, Service, Twist2D, VelocityCommand};
use socrates_ros2::convert;
use socrates_ros2::msg::{OccupancyGrid, TfMessage, Twist};
use socrates_ros2::rmw::{self, Attachment, EndpointKind, NodeIdentity, QosProfile};
use socrates_ros2::types::{self, Distro, RosType};
use socrates_ros2::RosMessage;
use socrates_runtime::{CancellationToken, Node};
use zenoh::qos::CongestionControl;
use zenoh_ext::{AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};

/// Why the bridge stopped or could not start.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("ROS 2 name: {0}")]
    Name(#[from] rmw::BadName),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error(transparent)]
    Runtime(#[from] socrates_runtime::RuntimeError),
}

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> BridgeError {
    move |e| BridgeError::Zenoh(format!("{what}: {e}"))
}

/// What the bridge is and publishes.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    pub distro: Distro,
    /// The ROS namespace every topic is under (`/` for none).
    pub namespace: String,
    /// The ROS node's name (what `ros2 node list` shows).
    pub node_name: String,
    /// The map to publish on `/map` and to shade by prior on `/socrates/search_prior`.
    pub map: Option<Arc<AnnotatedMap>>,
    /// Drive the robot from `/cmd_vel`.
    pub teleop: bool,
    /// How long one twist keeps the robot moving: the robot stops this long after twists cease.
    pub teleop_ttl: Duration,
}

impl BridgeConfig {
    pub fn new(domain: u32) -> Self {
        Self {
            domain,
            distro: Distro::default(),
            namespace: "/".into(),
            node_name: "socrates".into(),
            map: None,
            teleop: true,
            teleop_ttl: Duration::from_millis(300),
        }
    }

    /// A topic's fully qualified name under the namespace.
    pub fn topic(&self, name: &str) -> String {
        let ns = self.namespace.trim_end_matches('/');
        format!("{ns}/{}", name.trim_start_matches('/'))
    }
}

/// The ROS 2 topics, relative to the namespace.
pub mod topics {
    pub const MAP: &str = "map";
    pub const TF: &str = "tf";
    pub const TF_STATIC: &str = "tf_static";
    pub const SCAN: &str = "scan";
    pub const IMAGE: &str = "camera/image/compressed";
    pub const PRIOR: &str = "socrates/search_prior";
    pub const CMD_VEL: &str = "cmd_vel";
}

/// Counters, for health and tests.
#[derive(Debug, Default)]
pub struct BridgeStats {
    /// Samples published, every topic together.
    pub published: AtomicU64,
    /// `/cmd_vel` twists turned into velocity commands.
    pub teleop_accepted: AtomicU64,
    /// `/cmd_vel` samples refused (no rmw_zenoh attachment, bad CDR, non-finite velocities).
    pub teleop_refused: AtomicU64,
}

fn now_ns() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

enum Inner {
    Plain(zenoh::pubsub::Publisher<'static>),
    /// TRANSIENT_LOCAL: a cache late subscribers query, as rmw_zenoh's publishers do.
    Advanced(zenoh_ext::AdvancedPublisher<'static>),
}

/// A ROS 2 publisher: its data key, liveliness token and attachment sequence.
struct RosPublisher {
    inner: Inner,
    gid: [u8; 16],
    sequence: AtomicI64,
    stats: Arc<BridgeStats>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl std::fmt::Debug for RosPublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosPublisher").field("sequence", &self.sequence).finish_non_exhaustive()
    }
}

impl RosPublisher {
    async fn put(&self, cdr: Vec<u8>) {
        let attachment = Attachment {
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed) + 1,
            source_timestamp_ns: now_ns(),
            gid: self.gid,
        }
        .encode()
        .to_vec();
        let sent = match &self.inner {
            Inner::Plain(p) => p.put(cdr).attachment(attachment).await,
            Inner::Advanced(p) => p.put(cdr).attachment(attachment).await,
        };
        match sent {
            Ok(()) => {
                self.stats.published.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => tracing::warn!(error = %e, "ROS 2 sample not sent"),
        }
    }

    async fn send<M: RosMessage>(&self, msg: &M) {
        self.put(msg.to_cdr()).await;
    }
}

/// Declares ROS 2 endpoints of one node.
struct Graph {
    session: zenoh::Session,
    cfg: BridgeConfig,
    node: NodeIdentity,
    next_entity: u32,
    stats: Arc<BridgeStats>,
}

impl Graph {
    async fn publisher(&mut self, name: &str, ty: &RosType, qos: QosProfile) -> Result<RosPublisher, BridgeError> {
        let topic = self.cfg.topic(name);
        let key = rmw::topic_key(self.cfg.domain, &topic, ty, self.cfg.distro)?;
        self.next_entity += 1;
        let token_key =
            self.node.endpoint_token(self.next_entity, EndpointKind::Publisher, &topic, ty, self.cfg.distro, qos)?;
        // As rmw_zenoh: reliable unless asked otherwise, and a slow reader never blocks the robot.
        let builder = self.session.declare_publisher(key).congestion_control(CongestionControl::Drop);
        let inner = if qos.durability == rmw::Durability::TransientLocal {
            let cache = CacheConfig::default().max_samples(qos.depth as usize);
            // Sequence numbers rather than timestamps: the cache needs no HLC in the session.
            let advanced =
                builder.cache(cache).sample_miss_detection(MissDetectionConfig::default()).publisher_detection();
            Inner::Advanced(advanced.await.map_err(zerr("declaring a publisher"))?)
        } else {
            Inner::Plain(builder.await.map_err(zerr("declaring a publisher"))?)
        };
        let token = self.session.liveliness().declare_token(&token_key).await.map_err(zerr("declaring a token"))?;
        Ok(RosPublisher {
            inner,
            gid: rmw::gid_of(&token_key),
            sequence: AtomicI64::new(0),
            stats: self.stats.clone(),
            _token: token,
        })
    }
}

/// A `/cmd_vel` sample as a teleop command, or why not.
fn teleop_command(payload: &[u8], attachment: Option<&[u8]>, ttl: Duration) -> Result<VelocityCommand, String> {
    let attachment = attachment.ok_or("no rmw_zenoh attachment")?;
    Attachment::decode(attachment).map_err(|e| e.to_string())?;
    let t = Twist::from_cdr(payload).map_err(|e| e.to_string())?;
    let twist = Twist2D { vx: t.linear.x, vy: t.linear.y, omega: t.angular.z };
    if !(twist.vx.is_finite() && twist.vy.is_finite() && twist.omega.is_finite()) {
        return Err(format!("non-finite twist {twist:?}"));
    }
    Ok(VelocityCommand::new(CommandSource::Teleop, twist, u32::try_from(ttl.as_millis()).unwrap_or(u32::MAX)))
}

/// Runs the bridge on `session` until `shutdown`.
pub async fn run(
    session: zenoh::Session,
    keys: Keys,
    cfg: BridgeConfig,
    stats: Arc<BridgeStats>,
    shutdown: CancellationToken,
) -> Result<(), BridgeError> {
    let node = NodeIdentity::new(cfg.domain, session.zid().to_string(), 0, &cfg.namespace, &cfg.node_name)?;
    let _node_token =
        session.liveliness().declare_token(node.node_token()).await.map_err(zerr("declaring the node token"))?;
    let mut graph = Graph { session: session.clone(), cfg: cfg.clone(), node, next_entity: 0, stats: stats.clone() };
    let map_pub = graph.publisher(topics::MAP, &types::OCCUPANCY_GRID, QosProfile::LATCHED).await?;
    let tf_static = graph.publisher(topics::TF_STATIC, &types::TF_MESSAGE, QosProfile::LATCHED).await?;
    let tf = graph.publisher(topics::TF, &types::TF_MESSAGE, QosProfile { depth: 100, ..QosProfile::DEFAULT }).await?;
    let scan_pub = graph.publisher(topics::SCAN, &types::LASER_SCAN, QosProfile::SENSOR_DATA).await?;
    let image_pub = graph.publisher(topics::IMAGE, &types::COMPRESSED_IMAGE, QosProfile::SENSOR_DATA).await?;
    let prior_pub = graph.publisher(topics::PRIOR, &types::MARKER_ARRAY, QosProfile::DEFAULT).await?;

    let socrates = Node::new(session.clone(), keys.clone(), Service::Cli);
    let mut states = socrates.latest(keys.robot_state()).await?;
    let mut scans = socrates.latest(keys.scan()).await?;
    let mut frames = socrates.latest(keys.camera()).await?;
    let mut statuses = socrates.latest(keys.mission_status()).await?;
    let mut events = socrates.subscriber(keys.mission_events(), 256).await?;

    tf_static.send(&convert::static_tf(0)).await;
    if let Some(map) = &cfg.map {
        map_pub.send(&convert::occupancy_grid(&map.grid, 0)).await;
    }

    // /cmd_vel → teleop commands through the robot's mux and safety gate.
    let _teleop = if cfg.teleop {
        let topic = cfg.topic(topics::CMD_VEL);
        let key = rmw::topic_key_any_hash(cfg.domain, &topic, &types::TWIST)?;
        graph.next_entity += 1;
        let token_key = graph.node.endpoint_token(
            graph.next_entity,
            EndpointKind::Subscription,
            &topic,
            &types::TWIST,
            cfg.distro,
            QosProfile::DEFAULT,
        )?;
        let token = session.liveliness().declare_token(&token_key).await.map_err(zerr("declaring a token"))?;
        let (tx, mut rx) = tokio::sync::mpsc::channel::<VelocityCommand>(16);
        let ttl = cfg.teleop_ttl;
        let counters = stats.clone();
        let sub = session
            .declare_subscriber(key)
            .callback(move |sample| {
                let attachment = sample.attachment().map(|a| a.to_bytes());
                match teleop_command(&sample.payload().to_bytes(), attachment.as_deref(), ttl) {
                    Ok(cmd) => {
                        if tx.try_send(cmd).is_ok() {
                            counters.teleop_accepted.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    Err(why) => {
                        counters.teleop_refused.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(key = %sample.key_expr(), %why, "/cmd_vel sample refused");
                    }
                }
            })
            .await
            .map_err(zerr("subscribing to /cmd_vel"))?;
        let velocity = socrates.publisher(keys.cmd_velocity()).await?;
        let forward = tokio::spawn(async move {
            while let Some(cmd) = rx.recv().await {
                if let Err(e) = velocity.put(&cmd).await {
                    tracing::warn!(error = %e, "teleop command not sent");
                }
            }
        });
        Some((sub, token, AbortOnDrop(forward)))
    } else {
        None
    };

    let mut candidates = convert::Candidates::default();
    let mut last_status = None;
    tracing::info!(domain = cfg.domain, distro = %cfg.distro, namespace = %cfg.namespace, "ROS 2 bridge up");
    loop {
        tokio::select! {
            () = shutdown.cancelled() => break,
            Some(s) = states.next() => tf.send(&convert::robot_tf(&s.msg, &candidates.confirmed())).await,
            Some(s) = scans.next() => scan_pub.send(&convert::laser_scan(&s.msg)).await,
            Some(f) = frames.next() => {
                let frame = f.clone();
                match tokio::task::spawn_blocking(move || convert::compressed_image(&frame.msg)).await {
                    Ok(Ok(img)) => image_pub.send(&img).await,
                    Ok(Err(e)) => tracing::warn!(error = %e, "camera frame not bridged"),
                    Err(e) => tracing::warn!(error = %e, "camera encoder failed"),
                }
            }
            Some(st) = statuses.next() => {
                if let Some(map) = &cfg.map {
                    prior_pub.send(&convert::prior_markers(map, &st.msg, &candidates, st.msg.stamp_ns)).await;
                }
                last_status = Some(st);
            }
            Some(e) = events.recv() => {
                // A new or changed candidate is shown at once, on the last status's prior.
                if candidates.observe(&e.msg) {
                    if let (Some(map), Some(st)) = (&cfg.map, &last_status) {
                        prior_pub.send(&convert::prior_markers(map, &st.msg, &candidates, e.msg.stamp_ns)).await;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Aborts a task when dropped (the bridge's forwarding task ends with the bridge).
#[derive(Debug)]
struct AbortOnDrop(tokio::task::JoinHandle<()>);

impl Drop for AbortOnDrop {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// What `/map` carries for `map` (for tests that compare it with an independent decoder).
pub fn map_message(map: &AnnotatedMap) -> OccupancyGrid {
    convert::occupancy_grid(&map.grid, 0)
}

/// What `/tf` carries for a pose (for tests).
pub fn tf_message(pose: &Pose2D, stamp_ns: u64) -> TfMessage {
    convert::pose_tf(pose, stamp_ns, &[])
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use socrates_ros2::msg::Vector3;

    #[test]
    fn twists_become_teleop_commands_and_bad_samples_are_refused() {
        let ttl = Duration::from_millis(300);
        let twist = Twist { linear: Vector3 { x: 0.4, y: 0.0, z: 0.0 }, angular: Vector3 { x: 0.0, y: 0.0, z: 0.2 } };
        let att = Attachment { sequence: 1, source_timestamp_ns: 0, gid: [1; 16] }.encode();
        let cmd = teleop_command(&twist.to_cdr(), Some(&att), ttl).unwrap();
        assert_eq!(cmd.source, CommandSource::Teleop);
        assert_eq!((cmd.twist.vx, cmd.twist.omega, cmd.ttl_ms), (0.4, 0.2, 300));
        assert!(teleop_command(&twist.to_cdr(), None, ttl).unwrap_err().contains("attachment"));
        assert!(teleop_command(&twist.to_cdr(), Some(&att[..20]), ttl).is_err());
        assert!(teleop_command(&twist.to_cdr()[..30], Some(&att), ttl).is_err());
        let nan = Twist { linear: Vector3 { x: f64::NAN, y: 0.0, z: 0.0 }, ..Twist::default() };
        assert!(teleop_command(&nan.to_cdr(), Some(&att), ttl).unwrap_err().contains("non-finite"));
    }

    #[test]
    fn topics_are_under_the_namespace() {
        let mut cfg = BridgeConfig::new(0);
        assert_eq!(cfg.topic(topics::IMAGE), "/camera/image/compressed");
        cfg.namespace = "/spot1".into();
        assert_eq!(cfg.topic(topics::MAP), "/spot1/map");
    }
}
