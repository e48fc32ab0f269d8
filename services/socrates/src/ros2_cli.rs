//! `socrates ros2` (the ROS 2 bridge alone), `socrates replay` (a recording's timeline), and the
//! bridge and recorder that `socrates run --ros2 --record` starts beside a mission.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use socrates_map::AnnotatedMap;
use socrates_proto::{Keys, MissionEvent};
use socrates_ros2::recording::{self, Counts};
use socrates_ros2_bridge::record::{self, RecordConfig};
use socrates_ros2_bridge::{BridgeConfig, BridgeStats};
use socrates_runtime::CancellationToken;
use tokio::task::JoinHandle;

use crate::cli::{keys, ReplayArgs, Ros2Args, Ros2Options};

/// The bridge's settings from the command line.
pub fn bridge_config(opts: &Ros2Options, map: Option<Arc<AnnotatedMap>>) -> Result<BridgeConfig> {
    let mut cfg = BridgeConfig::new(opts.domain);
    cfg.distro = opts.distro.parse()?;
    cfg.namespace = opts.namespace.clone();
    cfg.map = map;
    cfg.teleop = !opts.no_teleop;
    Ok(cfg)
}

/// `socrates ros2`: the bridge alone, until Ctrl-C.
pub async fn ros2(args: Ros2Args) -> Result<()> {
    let keys = keys(&args.net)?;
    let map = match &args.map {
        Some(m) => Some(Arc::new(AnnotatedMap::load(crate::cli::resolve_map(m)?)?)),
        None => None,
    };
    let cfg = bridge_config(&args.ros2, map)?;
    let session = args.net.open_session().await?;
    println!(
        "ROS 2 bridge: domain {} ({}), namespace {}, node {}; /cmd_vel teleop {}",
        cfg.domain,
        cfg.distro,
        cfg.namespace,
        cfg.node_name,
        if cfg.teleop { "on" } else { "off" }
    );
    let stats = Arc::new(BridgeStats::default());
    socrates_ros2_bridge::run(session, keys, cfg, stats, socrates_runtime::shutdown_signal()).await?;
    Ok(())
}

/// A bridge running beside a mission.
#[derive(Debug)]
pub struct Running {
    stop: CancellationToken,
    task: JoinHandle<Result<()>>,
}

impl Running {
    pub async fn stop(self) -> Result<()> {
        self.stop.cancel();
        self.task.await.context("the ROS 2 bridge task")?
    }
}

pub fn spawn_bridge(session: zenoh::Session, keys: Keys, cfg: BridgeConfig) -> Running {
    let stop = CancellationToken::new();
    let token = stop.clone();
    let stats = Arc::new(BridgeStats::default());
    let task = tokio::spawn(async move { Ok(socrates_ros2_bridge::run(session, keys, cfg, stats, token).await?) });
    Running { stop, task }
}

/// Starts recording the robot's keys to `path` (every subscription is in place on return).
pub async fn start_recorder(
    session: zenoh::Session,
    keys: Keys,
    path: PathBuf,
    map: Option<Arc<AnnotatedMap>>,
) -> Result<record::Recorder> {
    let cfg = RecordConfig { path: path.clone(), map };
    record::start(session, keys, cfg).await.with_context(|| format!("recording to {}", path.display()))
}

/// Ends a recording once what is in flight has arrived, and reports it.
pub async fn finish_recorder(recorder: record::Recorder) -> Result<Counts> {
    tokio::time::sleep(Duration::from_millis(300)).await;
    let path = recorder.path().to_owned();
    let counts = recorder.finish().await?;
    let total: u64 = counts.values().sum();
    println!(
        "recorded {total} messages on {} topics ({} mission events) -> {}",
        counts.len(),
        counts.get("/socrates/mission_events").copied().unwrap_or(0),
        path.display()
    );
    Ok(counts)
}

/// `socrates replay`: a recording's timeline: every mission event (every message with
/// `--all`), then each topic's count and rate.
pub fn replay(args: ReplayArgs) -> Result<()> {
    let entries = recording::read_file(&args.file)?;
    let Some(first) = entries.iter().map(|e| e.log_time_ns).min() else {
        println!("{}: no messages", args.file.display());
        return Ok(());
    };
    let last = entries.iter().map(|e| e.log_time_ns).max().unwrap_or(first);
    let span_s = (last - first) as f64 / 1e9;
    println!("{}: {} messages over {span_s:.1} s", args.file.display(), entries.len());
    let mut per_topic: BTreeMap<&str, (&str, u64, usize)> = BTreeMap::new();
    for e in &entries {
        let t = (e.log_time_ns - first) as f64 / 1e9;
        let row = per_topic.entry(&e.topic).or_insert((&e.schema, 0, 0));
        row.1 += 1;
        row.2 += e.data.len();
        if e.topic == "/socrates/mission_events" {
            match serde_json::from_slice::<MissionEvent>(&e.data) {
                Ok(ev) => println!("{t:8.2} s  {:<18} {}", ev.kind.to_string(), ev.message),
                Err(err) => println!("{t:8.2} s  (an event that does not decode: {err})"),
            }
        } else if args.all {
            println!("{t:8.2} s  {:<28} {} ({} bytes)", e.topic, e.schema, e.data.len());
        }
    }
    println!("{:<30} {:<40} {:>8} {:>9} {:>10}", "topic", "schema", "messages", "rate Hz", "bytes");
    for (topic, (schema, n, bytes)) in per_topic {
        let rate = if span_s > 0.0 { n as f64 / span_s } else { 0.0 };
        println!("{topic:<30} {schema:<40} {n:>8} {rate:>9.1} {bytes:>10}");
    }
    Ok(())
}
