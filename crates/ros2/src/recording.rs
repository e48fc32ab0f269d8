//! Mission recordings in MCAP: ROS 2 messages as CDR with their `ros2msg` schemas (what
//! Foxglove and rosbag2 read), socrates's own messages as JSON with a JSON schema naming their
//! kind, and a reader that lists a recording's timeline.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use crate::msg::RosMessage;
use crate::types::RosType;

/// A recording that cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("channel {topic:?} was opened as {first}, now written as {now}")]
    ChannelType { topic: String, first: String, now: String },
}

/// How many messages each channel got.
pub type Counts = BTreeMap<String, u64>;

/// Writes one MCAP file. Each topic is one channel of one type.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    /// Topic → (channel id, schema name).
    channels: HashMap<String, (u16, String)>,
    counts: Counts,
}

impl<W: Write + Seek> std::fmt::Debug for McapRecorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder").field("counts", &self.counts).finish_non_exhaustive()
    }
}

impl McapRecorder<BufWriter<File>> {
    /// Creates `path` (and its folder).
    pub fn create(path: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io { path: path.to_owned(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        Self::new(BufWriter::new(File::create(path).map_err(io)?))
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    pub fn new(out: W) -> Result<Self, RecordingError> {
        // Uncompressed chunks: every MCAP reader reads them, and no C compressor is built.
        let writer = mcap::WriteOptions::new().compression(None).profile("ros2").create(out)?;
        Ok(Self { writer, channels: HashMap::new(), counts: Counts::new() })
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: &str,
        encoding: &str,
        data: &[u8],
        message_encoding: &str,
    ) -> Result<u16, RecordingError> {
        if let Some((id, first)) = self.channels.get(topic) {
            if first != schema {
                return Err(RecordingError::ChannelType {
                    topic: topic.into(),
                    first: first.clone(),
                    now: schema.into(),
                });
            }
            return Ok(*id);
        }
        let schema_id = self.writer.add_schema(schema, encoding, data)?;
        let id = self.writer.add_channel(schema_id, topic, message_encoding, &BTreeMap::new())?;
        self.channels.insert(topic.to_owned(), (id, schema.to_owned()));
        Ok(id)
    }

    fn write(&mut self, channel_id: u16, topic: &str, log_time_ns: u64, data: &[u8]) -> Result<(), RecordingError> {
        let count = self.counts.entry(topic.to_owned()).or_default();
        *count += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: u32::try_from(*count).unwrap_or(u32::MAX),
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer.write_to_known_channel(&header, data)?;
        Ok(())
    }

    /// A ROS 2 message, already serialized, on `topic`.
    pub fn ros_cdr(&mut self, topic: &str, ty: &RosType, log_time_ns: u64, cdr: &[u8]) -> Result<(), RecordingError> {
        let id = self.channel(topic, ty.name, "ros2msg", ty.definition.as_bytes(), "cdr")?;
        self.write(id, topic, log_time_ns, cdr)
    }

    /// A ROS 2 message on `topic`.
    pub fn ros<M: RosMessage>(&mut self, topic: &str, log_time_ns: u64, msg: &M) -> Result<(), RecordingError> {
        self.ros_cdr(topic, &M::TYPE, log_time_ns, &msg.to_cdr())
    }

    /// A socrates message of `kind` (`MissionEvent`, …) as JSON on `topic`.
    pub fn json(&mut self, topic: &str, kind: &str, log_time_ns: u64, json: &[u8]) -> Result<(), RecordingError> {
        let schema = format!(r#"{{"title":"socrates.{kind}","type":"object"}}"#);
        let id = self.channel(topic, &format!("socrates.{kind}"), "jsonschema", schema.as_bytes(), "json")?;
        self.write(id, topic, log_time_ns, json)
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// Writes the summary and index; the file is complete only after this.
    pub fn finish(mut self) -> Result<Counts, RecordingError> {
        self.writer.finish()?;
        Ok(self.counts)
    }
}

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub log_time_ns: u64,
    pub topic: String,
    /// The schema's name (`tf2_msgs/msg/TFMessage`, `socrates.MissionEvent`).
    pub schema: String,
    /// `cdr` or `json`.
    pub encoding: String,
    pub data: Vec<u8>,
}

/// Every message of the recording in `bytes`, in file order (log time within a chunk).
pub fn read(bytes: &[u8]) -> Result<Vec<Entry>, RecordingError> {
    mcap::MessageStream::new(bytes)?
        .map(|m| {
            let m = m?;
            Ok(Entry {
                log_time_ns: m.log_time,
                topic: m.channel.topic.clone(),
                schema: m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                encoding: m.channel.message_encoding.clone(),
                data: m.data.into_owned(),
            })
        })
        .collect()
}

/// Reads the file at `path`.
pub fn read_file(path: &Path) -> Result<Vec<Entry>, RecordingError> {
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io { path: path.to_owned(), source })?;
    read(&bytes)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::msg::{Twist, Vector3};

    #[test]
    fn a_recording_reads_back_in_order_with_its_schemas() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/mission.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let t = Twist { linear: Vector3 { x: 0.3, y: 0.0, z: 0.0 }, ..Twist::default() };
        rec.ros("/cmd_vel", 10, &t).unwrap();
        rec.json("/socrates/mission_events", "MissionEvent", 20, br#"{"message":"found"}"#).unwrap();
        rec.ros("/cmd_vel", 30, &t).unwrap();
        assert!(matches!(rec.json("/cmd_vel", "MissionEvent", 40, b"{}"), Err(RecordingError::ChannelType { .. })));
        let counts = rec.finish().unwrap();
        assert_eq!(counts["/cmd_vel"], 2);
        let entries = read_file(&path).unwrap();
        let topics: Vec<_> = entries.iter().map(|e| (e.log_time_ns, e.topic.as_str(), e.encoding.as_str())).collect();
        assert_eq!(
            topics,
            [(10, "/cmd_vel", "cdr"), (20, "/socrates/mission_events", "json"), (30, "/cmd_vel", "cdr")]
        );
        assert_eq!(entries[0].schema, "geometry_msgs/msg/Twist");
        assert_eq!(Twist::from_cdr(&entries[2].data).unwrap(), t);
        assert_eq!(entries[1].schema, "socrates.MissionEvent");
    }

    #[test]
    fn a_file_that_is_not_mcap_is_an_error() {
        assert!(matches!(read(b"not an mcap file at all"), Err(RecordingError::Mcap(_))));
        let missing = read_file(Path::new("/nonexistent/x.mcap")).unwrap_err();
        assert!(missing.to_string().contains("/nonexistent/x.mcap"), "{missing}");
    }
}
