//! The SOCRATES wire protocol: messages ([`messages`]), key expressions ([`keys`]) and the one
//! codec ([`codec`]).
//!
//! ```
//! use socrates_proto::{decode, encode, Meta, Pose2D, Twist2D, VelocityCommand, CommandSource};
//! let cmd = VelocityCommand { twist: Twist2D { vx: 0.3, vy: 0.0, omega: 0.1 }, ttl_ms: 200, source: CommandSource::Teleop };
//! let wire = encode(&cmd, &Meta::new::<VelocityCommand>("teleop/1", 0)).unwrap();
//! let (back, meta) = decode::<VelocityCommand>(&wire.payload, Some(&wire.attachment)).unwrap();
//! assert_eq!(back, cmd);
//! assert_eq!(meta.seq, 0);
//! ```

pub mod codec;
pub mod keys;
pub mod messages;

pub use codec::{decode, encode, DecodeError, EncodeError, Encoded, Message, Meta, WIRE_VERSION};
pub use keys::{Keys, Qos, Rpc, Service, Topic};
pub use messages::*;

/// Wall-clock time, nanoseconds since the Unix epoch (0 if the clock is before 1970).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}
