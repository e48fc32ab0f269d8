//! The command mux: one driver at a time, in the only process that moves the robot.
//!
//! Every velocity command names its [`CommandSource`]; sources rank teleop > approach >
//! navigation > other (the E-stop is above them all, in the [`crate::SafetyGate`]). The sender
//! of an accepted command holds a lease on the robot while its commands keep coming and for
//! [`CommandMux::hold`] after the last one. While a lease is live, a command from a higher
//! source takes the robot over at once; one from a lower source, or from another sender of the
//! same source (a second console), is refused and counted.
//!
//! Time is passed in (`now` since an arbitrary start), so the mux is tested without clocks.

use std::time::Duration;

use socrates_proto::CommandSource;

/// Who holds the robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    pub source: CommandSource,
    /// The sender's id (`Meta::source_id`): two consoles are two senders.
    pub sender: String,
    /// When its last accepted command arrived.
    pub last: Duration,
}

/// Why a command was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{offered} command from {sender} refused: {holder} ({holder_sender}) drives the robot")]
pub struct Refused {
    /// The refused command's source (not named `source`: thiserror keeps that for causes).
    pub offered: CommandSource,
    pub sender: String,
    pub holder: CommandSource,
    pub holder_sender: String,
}

/// The mux's state.
#[derive(Debug, Clone)]
pub struct CommandMux {
    hold: Duration,
    lease: Option<Lease>,
    refused: u64,
}

impl CommandMux {
    /// A mux whose leases last `hold` after their sender's last command.
    pub fn new(hold: Duration) -> Self {
        Self { hold, lease: None, refused: 0 }
    }

    pub fn hold(&self) -> Duration {
        self.hold
    }

    /// Offers a command from `sender` as `source`, arrived at `now`: accepted (the sender then
    /// holds the lease) or refused.
    pub fn offer(&mut self, source: CommandSource, sender: &str, now: Duration) -> Result<(), Refused> {
        if let Some(l) = self.live(now) {
            let same_sender = l.source == source && l.sender == sender;
            if !same_sender && source <= l.source {
                let refused = Refused {
                    offered: source,
                    sender: sender.to_owned(),
                    holder: l.source,
                    holder_sender: l.sender.clone(),
                };
                self.refused += 1;
                return Err(refused);
            }
        }
        self.lease = Some(Lease { source, sender: sender.to_owned(), last: now });
        Ok(())
    }

    /// The live lease at `now`, if any.
    pub fn live(&self, now: Duration) -> Option<&Lease> {
        self.lease.as_ref().filter(|l| now < l.last + self.hold)
    }

    /// The source that drives at `now`, if any.
    pub fn driver(&self, now: Duration) -> Option<CommandSource> {
        self.live(now).map(|l| l.source)
    }

    /// Commands refused since start.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Drops the lease (an E-stop): after a reset, whoever commands first drives.
    pub fn release(&mut self) {
        self.lease = None;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use CommandSource::*;

    const MS: fn(u64) -> Duration = Duration::from_millis;

    #[test]
    fn teleop_takes_over_navigation_at_once_and_navigation_resumes_after_the_hold() {
        let mut m = CommandMux::new(MS(1000));
        assert!(m.offer(Navigation, "search/1", MS(0)).is_ok());
        assert_eq!(m.driver(MS(10)), Some(Navigation));
        assert!(m.offer(Teleop, "console/1", MS(100)).is_ok(), "a higher source takes over at once");
        assert_eq!(m.driver(MS(100)), Some(Teleop));
        // While teleop keeps sending and for the hold after, navigation is refused.
        for t in (200..2000).step_by(100) {
            let r = m.offer(Navigation, "search/1", MS(t));
            assert!(r.is_err(), "navigation at {t} ms");
            if t <= 1000 {
                m.offer(Teleop, "console/1", MS(t)).unwrap();
            }
        }
        let err = m.offer(Navigation, "search/1", MS(1999)).unwrap_err();
        assert_eq!(err.to_string(), "navigation command from search/1 refused: teleop (console/1) drives the robot");
        assert_eq!(m.refused(), 19);
        // Teleop's last command was at 1000 ms: its lease ends at 2000 ms.
        assert!(m.offer(Navigation, "search/1", MS(2000)).is_ok());
        assert_eq!(m.driver(MS(2000)), Some(Navigation));
    }

    #[test]
    fn a_second_sender_of_the_same_source_is_refused_while_the_first_drives() {
        let mut m = CommandMux::new(MS(500));
        m.offer(Teleop, "console/a", MS(0)).unwrap();
        assert!(m.offer(Teleop, "console/b", MS(100)).is_err(), "two consoles: the first one drives");
        m.offer(Teleop, "console/a", MS(200)).unwrap();
        assert!(m.offer(Teleop, "console/b", MS(699)).is_err());
        assert!(m.offer(Teleop, "console/b", MS(700)).is_ok(), "after the hold, anyone");
    }

    #[test]
    fn the_priority_order_is_teleop_approach_navigation_other() {
        for (low, high) in [(Other, Navigation), (Navigation, Approach), (Approach, Teleop)] {
            let mut m = CommandMux::new(MS(500));
            m.offer(high, "h", MS(0)).unwrap();
            assert!(m.offer(low, "l", MS(1)).is_err(), "{low} under {high}");
            let mut m = CommandMux::new(MS(500));
            m.offer(low, "l", MS(0)).unwrap();
            assert!(m.offer(high, "h", MS(1)).is_ok(), "{high} over {low}");
        }
    }

    #[test]
    fn release_drops_the_lease() {
        let mut m = CommandMux::new(MS(500));
        m.offer(Teleop, "console/1", MS(0)).unwrap();
        m.release();
        assert_eq!(m.driver(MS(1)), None);
        assert!(m.offer(Other, "script", MS(2)).is_ok());
    }
}
