//! The mission recorder ([`start`], [`Recorder::finish`]): every message of a robot's system, as it arrives, into one MCAP file.
//!
//! | socrates key | MCAP topic | encoding |
//! |---|---|---|
//! | robot state | `/tf` (`tf2_msgs/msg/TFMessage`) and `/socrates/robot_state` | CDR, JSON |
//! | scan | `/scan` (`sensor_msgs/msg/LaserScan`) | CDR |
//! | camera | `/camera/image/compressed` (`sensor_msgs/msg/CompressedImage`) | CDR |
//! | velocity commands | `/socrates/cmd_velocity` | JSON |
//! | E-stop and reset | `/socrates/cmd_control` | JSON |
//! | mission status (prior, plan) | `/socrates/mission_status`, and with a map `/socrates/search_prior` (`visualization_msgs/msg/MarkerArray`, redrawn too when an event tells of a person) | JSON, CDR |
//! | mission events (questions, answers, …) | `/socrates/mission_events` | JSON |
//! | the map, once | `/map` (`nav_msgs/msg/OccupancyGrid`) and `/tf_static` | CDR |
//!
//! Operator questions and answers are queries between two services, not broadcasts: the
//! recording has them as the mission events the search publishes for each (`OperatorQuestion`,
//! `OperatorAnswer`, `FalseDetection`, `OperatorTimeout`). Log times are this machine's clock at
//! reception; the stamps inside the ROS messages are the robot's.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Serialize;
use socrates_map::AnnotatedMap;
use socrates_proto::{Keys, Message, MissionStatus, Service};
use socrates_ros2::convert;
use socrates_ros2::recording::{Counts, McapRecorder, RecordingError};
use socrates_ros2::types::RosType;
use socrates_ros2::RosMessage;
use socrates_runtime::{CancellationToken, Node, Subscriber, Topic};
use tokio::sync::mpsc;

/// Where to record and what map the mission runs on.
#[derive(Debug, Clone)]
pub struct RecordConfig {
    pub path: PathBuf,
    pub map: Option<Arc<AnnotatedMap>>,
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Runtime(#[from] socrates_runtime::RuntimeError),
    #[error("the recording thread stopped: {0}")]
    Thread(String),
}

/// One message on its way to the file.
#[derive(Debug)]
enum Item {
    Ros { topic: &'static str, ty: RosType, cdr: Vec<u8> },
    Json { topic: &'static str, kind: &'static str, json: Vec<u8> },
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

fn json<M: Message + Serialize>(topic: &'static str, msg: &M) -> Option<Item> {
    match serde_json::to_vec(msg) {
        Ok(json) => Some(Item::Json { topic, kind: M::KIND, json }),
        Err(e) => {
            tracing::warn!(kind = M::KIND, error = %e, "message not recorded");
            None
        }
    }
}

fn ros<M: RosMessage>(topic: &'static str, msg: &M) -> Item {
    Item::Ros { topic, ty: M::TYPE, cdr: msg.to_cdr() }
}

/// Forwards every message of `topic`, turned into items by `to_items`.
async fn forward<M, F>(
    node: &Node,
    topic: Topic<M>,
    tx: mpsc::Sender<Item>,
    stop: CancellationToken,
    to_items: F,
) -> Result<(), RecordError>
where
    M: Message + Send + 'static,
    F: Fn(&M) -> Vec<Item> + Send + 'static,
{
    // Deep enough for a burst of camera frames while the file catches up.
    let mut sub: Subscriber<M> = node.subscriber(topic, 1024).await?;
    tokio::spawn(async move {
        loop {
            let r = tokio::select! {
                () = stop.cancelled() => return,
                r = sub.recv() => match r { Some(r) => r, None => return },
            };
            for item in to_items(&r.msg) {
                if tx.send(item).await.is_err() {
                    return;
                }
            }
        }
    });
    Ok(())
}

/// A recording in progress.
#[derive(Debug)]
pub struct Recorder {
    path: PathBuf,
    stop: CancellationToken,
    writer: std::thread::JoinHandle<Result<Counts, RecordingError>>,
}

impl Recorder {
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// Stops recording, writes what is queued, completes the file and returns each topic's
    /// message count.
    pub async fn finish(self) -> Result<Counts, RecordError> {
        self.stop.cancel();
        // The forwarding tasks end with `stop` and drop their senders: the channel closes once
        // what is queued is written.
        let writer = self.writer;
        let joined = tokio::task::spawn_blocking(move || writer.join())
            .await
            .map_err(|e| RecordError::Thread(e.to_string()))?
            .map_err(|_| RecordError::Thread("the recording thread panicked".into()))?;
        Ok(joined?)
    }
}

/// Starts recording: every subscription is declared when this returns.
pub async fn start(session: zenoh::Session, keys: Keys, cfg: RecordConfig) -> Result<Recorder, RecordError> {
    let shutdown = CancellationToken::new();
    let mut recorder = McapRecorder::create(&cfg.path)?;
    let t0 = now_ns();
    recorder.ros("/tf_static", t0, &convert::static_tf(0))?;
    if let Some(map) = &cfg.map {
        recorder.ros("/map", t0, &convert::occupancy_grid(&map.grid, 0))?;
    }
    let (tx, mut rx) = mpsc::channel::<Item>(4096);
    // The file is written on its own thread: a slow disk never stalls the runtime.
    let writer = std::thread::Builder::new()
        .name("mcap-recorder".into())
        .spawn(move || -> Result<Counts, RecordingError> {
            while let Some(item) = rx.blocking_recv() {
                let t = now_ns();
                match item {
                    Item::Ros { topic, ty, cdr } => recorder.ros_cdr(topic, &ty, t, &cdr)?,
                    Item::Json { topic, kind, json } => recorder.json(topic, kind, t, &json)?,
                }
            }
            recorder.finish()
        })
        .map_err(|e| RecordError::Thread(e.to_string()))?;

    let node = Node::new(session, keys.clone(), Service::Cli);
    // The candidates the events have told of so far: confirmed people are TF frames, and the
    // prior markers show them all.
    let candidates = Arc::new(Mutex::new(convert::Candidates::default()));
    let known = candidates.clone();
    forward(&node, keys.robot_state(), tx.clone(), shutdown.clone(), move |s| {
        let people = known.lock().map(|c| c.confirmed()).unwrap_or_default();
        [Some(ros("/tf", &convert::robot_tf(s, &people))), json("/socrates/robot_state", s)]
            .into_iter()
            .flatten()
            .collect()
    })
    .await?;
    forward(&node, keys.scan(), tx.clone(), shutdown.clone(), |s| vec![ros("/scan", &convert::laser_scan(s))]).await?;
    forward(&node, keys.camera(), tx.clone(), shutdown.clone(), |f| match convert::compressed_image(f) {
        Ok(img) => vec![ros("/camera/image/compressed", &img)],
        Err(e) => {
            tracing::warn!(error = %e, "camera frame not recorded");
            Vec::new()
        }
    })
    .await?;
    forward(&node, keys.cmd_velocity(), tx.clone(), shutdown.clone(), |c| {
        json("/socrates/cmd_velocity", c).into_iter().collect()
    })
    .await?;
    forward(&node, keys.cmd_control(), tx.clone(), shutdown.clone(), |c| {
        json("/socrates/cmd_control", c).into_iter().collect()
    })
    .await?;
    // The last status, for the prior markers an event about a person redraws.
    let last_status: Arc<Mutex<Option<MissionStatus>>> = Arc::default();
    let (map, seen, latest) = (cfg.map.clone(), candidates.clone(), last_status.clone());
    forward(&node, keys.mission_status(), tx.clone(), shutdown.clone(), move |s| {
        let mut items: Vec<Item> = json("/socrates/mission_status", s).into_iter().collect();
        if let (Some(map), Ok(c)) = (&map, seen.lock()) {
            items.push(ros("/socrates/search_prior", &convert::prior_markers(map, s, &c, s.stamp_ns)));
        }
        if let Ok(mut last) = latest.lock() {
            *last = Some(s.clone());
        }
        items
    })
    .await?;
    let map = cfg.map.clone();
    forward(&node, keys.mission_events(), tx.clone(), shutdown.clone(), move |e| {
        let mut items: Vec<Item> = json("/socrates/mission_events", e).into_iter().collect();
        if let (Ok(mut c), Ok(last)) = (candidates.lock(), last_status.lock()) {
            if let (true, Some(map), Some(s)) = (c.observe(e), &map, last.as_ref()) {
                items.push(ros("/socrates/search_prior", &convert::prior_markers(map, s, &c, e.stamp_ns)));
            }
        }
        items
    })
    .await?;
    drop(tx);
    tracing::info!(path = %cfg.path.display(), "recording the mission");
    Ok(Recorder { path: cfg.path, stop: shutdown, writer })
}
