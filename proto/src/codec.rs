//! The one encode/decode pair for everything on the wire.
//!
//! A message travels as two byte strings, mirroring a Zenoh sample:
//! - the **payload**: the message body, bincode 2 (serde, `config::standard()`);
//! - the **attachment**: [`Meta`] — wire version, message kind, sequence number, source time,
//!   source id and the W3C `traceparent` of the sending span.
//!
//! The attachment starts with the wire version as a little-endian `u16`, so a receiver can refuse
//! a message from an incompatible build before it tries to parse anything else.
//! [`decode`] rejects: a missing or malformed attachment, an unknown wire version, a message of
//! another kind than expected, an oversize payload, a payload that does not parse, trailing bytes
//! after the message, and a message whose values are invalid (NaN poses, empty required text).

use serde::{de::DeserializeOwned, Serialize};

/// Version of the wire format. Bump on any change to a message's layout. 5:
/// `AppearanceAnswer.signature`. 4: `MissionEvent.person`.
/// 3: `MissionEvent.kind` and
/// `ApproachResult.side` are enums. 2: `VelocityCommand.source`;
/// `RobotState.driver`, `refused_commands`, `blocked_m`.
pub const WIRE_VERSION: u16 = 5;

/// Largest payload any message may have (a 4K RGB frame with depth fits; a 30000x30000 image
/// does not). Individual message kinds lower this through [`Message::MAX_BYTES`].
pub const MAX_PAYLOAD_BYTES: usize = 64 * 1024 * 1024;

/// Largest attachment accepted (source ids and traceparents are short).
pub const MAX_ATTACHMENT_BYTES: usize = 4 * 1024;

/// The bincode configuration: standard (varint) encoding with a hard allocation limit, so that a
/// forged length prefix cannot make the decoder allocate gigabytes.
fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_PAYLOAD_BYTES>()
}

/// A type that may travel on the wire.
pub trait Message: Serialize + DeserializeOwned {
    /// Stable name of the message kind, carried in [`Meta::kind`] and used in errors.
    const KIND: &'static str;
    /// Largest accepted payload for this kind (no default: each kind says how big it may be).
    const MAX_BYTES: usize;

    /// Checks values that the type system cannot (finite numbers, non-empty text...).
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// Metadata that rides in the Zenoh attachment of every sample, query and reply.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Meta {
    /// Wire format version of the sender ([`WIRE_VERSION`]).
    pub wire_version: u16,
    /// The [`Message::KIND`] of the payload.
    pub kind: String,
    /// Per-publisher sequence number, starting at 0; lets receivers spot drops and reordering.
    pub seq: u64,
    /// Sender's wall-clock time at encoding, nanoseconds since the Unix epoch.
    pub source_time_ns: u64,
    /// Who sent it: `"<service>/<instance>"`.
    pub source_id: String,
    /// W3C trace context (`00-<trace id>-<span id>-<flags>`) of the sending span, if any.
    pub traceparent: Option<String>,
}

impl Meta {
    /// Metadata for a message of kind `M` from `source_id`, stamped now.
    pub fn new<M: Message>(source_id: impl Into<String>, seq: u64) -> Self {
        Self {
            wire_version: WIRE_VERSION,
            kind: M::KIND.to_owned(),
            seq,
            source_time_ns: crate::now_ns(),
            source_id: source_id.into(),
            traceparent: None,
        }
    }

    /// Attaches a W3C traceparent.
    pub fn with_traceparent(mut self, traceparent: Option<String>) -> Self {
        self.traceparent = traceparent;
        self
    }
}

/// An encoded message: what goes into a Zenoh payload and attachment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Encoded {
    /// Message body.
    pub payload: Vec<u8>,
    /// Encoded [`Meta`].
    pub attachment: Vec<u8>,
}

/// Why a message could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The message failed its own validation (for example a NaN pose).
    #[error("refusing to send an invalid {kind}: {reason}")]
    Invalid { kind: &'static str, reason: String },
    /// The encoded message is larger than its kind allows.
    #[error("{kind} is {size} bytes, over its {max}-byte limit")]
    Oversize { kind: &'static str, size: usize, max: usize },
    /// bincode could not serialise it (a serde error in a custom type).
    #[error("could not encode {kind}: {source}")]
    Serialize {
        kind: &'static str,
        #[source]
        source: bincode::error::EncodeError,
    },
}

/// Why received bytes were rejected.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DecodeError {
    /// No attachment: the sender is not speaking this protocol.
    #[error("message has no metadata attachment")]
    MissingMeta,
    /// The attachment could not be parsed.
    #[error("malformed metadata attachment: {0}")]
    MalformedMeta(String),
    /// The sender speaks another wire version.
    #[error("unsupported wire version {found} (this build speaks {expected})")]
    WireVersion { found: u16, expected: u16 },
    /// The payload is of another message kind than the key carries.
    #[error("expected a {expected} message, got {found}")]
    WrongKind { expected: &'static str, found: String },
    /// Payload larger than the kind allows.
    #[error("{kind} payload is {size} bytes, over its {max}-byte limit")]
    Oversize { kind: &'static str, size: usize, max: usize },
    /// The payload does not parse as this kind.
    #[error("malformed {kind} payload: {reason}")]
    Malformed { kind: &'static str, reason: String },
    /// The payload parsed but bytes were left over.
    #[error("{kind} payload has {extra} trailing bytes")]
    TrailingBytes { kind: &'static str, extra: usize },
    /// The payload parsed but its values are invalid.
    #[error("invalid {kind}: {reason}")]
    Invalid { kind: &'static str, reason: String },
}

impl DecodeError {
    /// A short, stable label for counting rejections per cause.
    pub fn label(&self) -> &'static str {
        match self {
            Self::MissingMeta => "missing_meta",
            Self::MalformedMeta(_) => "malformed_meta",
            Self::WireVersion { .. } => "wire_version",
            Self::WrongKind { .. } => "wrong_kind",
            Self::Oversize { .. } => "oversize",
            Self::Malformed { .. } => "malformed",
            Self::TrailingBytes { .. } => "trailing_bytes",
            Self::Invalid { .. } => "invalid",
        }
    }
}

/// Encodes `msg` with its metadata. The message is validated first: invalid values never leave
/// the sender.
pub fn encode<M: Message>(msg: &M, meta: &Meta) -> Result<Encoded, EncodeError> {
    msg.validate().map_err(|reason| EncodeError::Invalid { kind: M::KIND, reason })?;
    let payload = bincode::serde::encode_to_vec(msg, config())
        .map_err(|source| EncodeError::Serialize { kind: M::KIND, source })?;
    let max = M::MAX_BYTES.min(MAX_PAYLOAD_BYTES);
    if payload.len() > max {
        return Err(EncodeError::Oversize { kind: M::KIND, size: payload.len(), max });
    }
    Ok(Encoded { payload, attachment: encode_meta(meta) })
}

/// Decodes a payload and its attachment into a message of kind `M`, checking everything listed
/// in the module documentation.
pub fn decode<M: Message>(payload: &[u8], attachment: Option<&[u8]>) -> Result<(M, Meta), DecodeError> {
    let meta = decode_meta(attachment.ok_or(DecodeError::MissingMeta)?)?;
    if meta.kind != M::KIND {
        return Err(DecodeError::WrongKind { expected: M::KIND, found: meta.kind });
    }
    let max = M::MAX_BYTES.min(MAX_PAYLOAD_BYTES);
    if payload.len() > max {
        return Err(DecodeError::Oversize { kind: M::KIND, size: payload.len(), max });
    }
    let (msg, used): (M, usize) = bincode::serde::decode_from_slice(payload, config())
        .map_err(|e| DecodeError::Malformed { kind: M::KIND, reason: e.to_string() })?;
    if used != payload.len() {
        return Err(DecodeError::TrailingBytes { kind: M::KIND, extra: payload.len() - used });
    }
    msg.validate().map_err(|reason| DecodeError::Invalid { kind: M::KIND, reason })?;
    Ok((msg, meta))
}

fn encode_meta(meta: &Meta) -> Vec<u8> {
    let mut out = meta.wire_version.to_le_bytes().to_vec();
    // Meta holds only integers and short strings: encoding into a Vec cannot fail.
    if let Ok(body) = bincode::serde::encode_to_vec(meta, bincode::config::standard()) {
        out.extend_from_slice(&body);
    }
    out
}

fn decode_meta(bytes: &[u8]) -> Result<Meta, DecodeError> {
    if bytes.len() > MAX_ATTACHMENT_BYTES {
        return Err(DecodeError::MalformedMeta(format!("{} bytes is over the limit", bytes.len())));
    }
    let (version, body) = match bytes {
        [a, b, rest @ ..] => (u16::from_le_bytes([*a, *b]), rest),
        _ => return Err(DecodeError::MalformedMeta("shorter than the version field".into())),
    };
    if version != WIRE_VERSION {
        return Err(DecodeError::WireVersion { found: version, expected: WIRE_VERSION });
    }
    // The input is at most MAX_ATTACHMENT_BYTES already; bincode's limit counts the claimed
    // allocations on top of the bytes read, so at 1× an attachment just under the limit was
    // refused. 2× still stops a forged length prefix from allocating more than 8 KiB.
    let cfg = bincode::config::standard().with_limit::<{ 2 * MAX_ATTACHMENT_BYTES }>();
    let (meta, used): (Meta, usize) =
        bincode::serde::decode_from_slice(body, cfg).map_err(|e| DecodeError::MalformedMeta(e.to_string()))?;
    if used != body.len() {
        return Err(DecodeError::MalformedMeta(format!("{} trailing bytes", body.len() - used)));
    }
    if meta.wire_version != version {
        return Err(DecodeError::MalformedMeta("version prefix and body disagree".into()));
    }
    Ok(meta)
}
