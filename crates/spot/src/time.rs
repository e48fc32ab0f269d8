//! Robot time. Every `end_time` a Spot reads is in its own clock: a command stamped from local
//! (or simulated) time expires early or late by the clock skew (spot_ros2 #604).

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use prost_types::Timestamp;

/// Nanoseconds since the Unix epoch of a local instant (0 before the epoch).
pub fn local_ns(t: SystemTime) -> i128 {
    t.duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as i128).unwrap_or(0)
}

/// A protobuf timestamp from nanoseconds since the epoch.
pub fn timestamp(ns: i128) -> Timestamp {
    let seconds = ns.div_euclid(1_000_000_000) as i64;
    let nanos = ns.rem_euclid(1_000_000_000) as i32;
    Timestamp { seconds, nanos }
}

/// Nanoseconds since the epoch of a protobuf timestamp.
pub fn ns_of(t: &Timestamp) -> i128 {
    i128::from(t.seconds) * 1_000_000_000 + i128::from(t.nanos)
}

/// A signed duration in nanoseconds from a protobuf duration.
pub fn duration_ns(d: &prost_types::Duration) -> i128 {
    i128::from(d.seconds) * 1_000_000_000 + i128::from(d.nanos)
}

/// A protobuf duration from a signed nanosecond count.
pub fn proto_duration(ns: i128) -> prost_types::Duration {
    prost_types::Duration { seconds: (ns / 1_000_000_000) as i64, nanos: (ns % 1_000_000_000) as i32 }
}

/// A protobuf duration from a std one.
pub fn from_std(d: Duration) -> prost_types::Duration {
    proto_duration(d.as_nanos() as i128)
}

/// The robot's clock as estimated by time sync: robot = local + skew.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotClock {
    /// The robot's name for this time-sync session; sent with every command.
    pub clock_identifier: String,
    /// Robot clock minus local clock, nanoseconds.
    pub skew_ns: i128,
    /// The round trip of the best estimate.
    pub round_trip: Duration,
}

impl RobotClock {
    /// Robot time now.
    pub fn robot_now(&self) -> Timestamp {
        self.to_robot(SystemTime::now())
    }

    /// Robot time of a local instant.
    pub fn to_robot(&self, local: SystemTime) -> Timestamp {
        timestamp(local_ns(local) + self.skew_ns)
    }

    /// Robot time `ahead` from now.
    pub fn robot_in(&self, ahead: Duration) -> Timestamp {
        self.to_robot(SystemTime::now() + ahead)
    }

    /// Local nanoseconds since the epoch of a robot timestamp (0 before the epoch).
    pub fn to_local_ns(&self, robot: &Timestamp) -> u64 {
        (ns_of(robot) - self.skew_ns).max(0) as u64
    }
}

/// The NTP-style offset of one round trip: ((server_rx − client_tx) + (server_tx − client_rx)) / 2,
/// and the round trip less the server's time.
pub fn round_trip_estimate(client_tx: i128, server_rx: i128, server_tx: i128, client_rx: i128) -> (i128, i128) {
    let skew = ((server_rx - client_tx) + (server_tx - client_rx)) / 2;
    let rtt = (client_rx - client_tx) - (server_tx - server_rx);
    (skew, rtt.max(0))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_round_trip_and_skew_is_recovered() {
        for ns in [0i128, 1, 999_999_999, 1_700_000_000_123_456_789, -1_500_000_000] {
            assert_eq!(ns_of(&timestamp(ns)), ns);
        }
        assert!(timestamp(-1).nanos >= 0, "protobuf nanos are never negative");
        // Client at t, robot 3.2 s ahead, 10 ms each way, 1 ms in the server.
        let skew = 3_200_000_000i128;
        let t = 1_000_000_000_000i128;
        let (est, rtt) = round_trip_estimate(t, t + 10_000_000 + skew, t + 11_000_000 + skew, t + 21_000_000);
        assert_eq!(est, skew);
        assert_eq!(rtt, 20_000_000);
        let clock = RobotClock { clock_identifier: "c".into(), skew_ns: skew, round_trip: Duration::ZERO };
        let now = SystemTime::now();
        let robot = clock.to_robot(now);
        assert_eq!(clock.to_local_ns(&robot) as i128, local_ns(now));
    }
}
