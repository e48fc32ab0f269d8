//! The safety gate between the network and the motors: velocity deadman, speed limits, E-stop.
//!
//! Every velocity command expires `min(ttl, deadman)` after it arrives; with no fresh command the
//! output is zero. An E-stop latches: only an explicit reset clears it, and a reset does not
//! revive the command that was active before the stop.
//!
//! Time is passed in (`now` since an arbitrary start), so the gate is tested without clocks.

use std::time::Duration;

use socrates_proto::Twist2D;

/// Speed limits applied to every command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimits {
    /// Forward/backward, m/s.
    pub max_vx: f64,
    /// Sideways, m/s.
    pub max_vy: f64,
    /// Turning, rad/s.
    pub max_omega: f64,
}

impl Default for SpeedLimits {
    /// Spot's default walking limits are about 1.6 m/s and 1.5 rad/s; indoors we stay lower.
    fn default() -> Self {
        Self { max_vx: 1.0, max_vy: 0.5, max_omega: 1.5 }
    }
}

/// What the gate lets through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateOutput {
    pub twist: Twist2D,
    /// A fresh command is being applied.
    pub fresh: bool,
    pub estopped: bool,
}

/// The gate's state.
#[derive(Debug, Clone)]
pub struct SafetyGate {
    deadman: Duration,
    limits: SpeedLimits,
    active: Option<(Twist2D, Duration)>,
    estop_reason: Option<String>,
}

impl SafetyGate {
    /// A gate whose commands never live longer than `deadman`.
    pub fn new(deadman: Duration, limits: SpeedLimits) -> Self {
        Self { deadman, limits, active: None, estop_reason: None }
    }

    /// Accepts a command received at `now`. Ignored (and reported false) while E-stopped or when
    /// a value is not finite.
    pub fn command(&mut self, twist: Twist2D, ttl: Duration, now: Duration) -> bool {
        if self.estop_reason.is_some() || !(twist.vx.is_finite() && twist.vy.is_finite() && twist.omega.is_finite()) {
            return false;
        }
        let l = &self.limits;
        let clamped = Twist2D {
            vx: twist.vx.clamp(-l.max_vx, l.max_vx),
            vy: twist.vy.clamp(-l.max_vy, l.max_vy),
            omega: twist.omega.clamp(-l.max_omega, l.max_omega),
        };
        self.active = Some((clamped, now + ttl.min(self.deadman)));
        true
    }

    /// Latches an E-stop.
    pub fn estop(&mut self, reason: impl Into<String>) {
        self.active = None;
        self.estop_reason = Some(reason.into());
    }

    /// Clears a latched E-stop. Motion resumes only with a new command.
    pub fn reset(&mut self) {
        self.estop_reason = None;
        self.active = None;
    }

    /// Why the robot is E-stopped, if it is.
    pub fn estop_reason(&self) -> Option<&str> {
        self.estop_reason.as_deref()
    }

    /// What to send to the motors at `now`.
    pub fn output(&mut self, now: Duration) -> GateOutput {
        let estopped = self.estop_reason.is_some();
        match self.active {
            Some((twist, expiry)) if !estopped && now < expiry => GateOutput { twist, fresh: true, estopped },
            _ => {
                self.active = None;
                GateOutput { twist: Twist2D::ZERO, fresh: false, estopped }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const MS: fn(u64) -> Duration = Duration::from_millis;

    fn fwd(v: f64) -> Twist2D {
        Twist2D { vx: v, vy: 0.0, omega: 0.0 }
    }

    #[test]
    fn commands_expire_at_the_deadman_or_their_ttl() {
        let mut g = SafetyGate::new(MS(300), SpeedLimits::default());
        assert!(g.command(fwd(0.5), MS(10_000), MS(0)));
        assert!(g.output(MS(299)).fresh);
        assert_eq!(g.output(MS(300)).twist, Twist2D::ZERO, "deadman caps a long ttl");
        g.command(fwd(0.5), MS(100), MS(1000));
        assert!(g.output(MS(1099)).fresh);
        assert!(!g.output(MS(1100)).fresh, "short ttl honoured");
    }

    #[test]
    fn limits_clamp_and_nan_is_ignored() {
        let mut g = SafetyGate::new(MS(300), SpeedLimits::default());
        g.command(Twist2D { vx: 9.0, vy: -9.0, omega: 9.0 }, MS(200), MS(0));
        assert_eq!(g.output(MS(1)).twist, Twist2D { vx: 1.0, vy: -0.5, omega: 1.5 });
        // Both signs of every axis, and a command inside the limits passes unchanged.
        g.command(Twist2D { vx: -9.0, vy: 9.0, omega: -9.0 }, MS(200), MS(1));
        assert_eq!(g.output(MS(1)).twist, Twist2D { vx: -1.0, vy: 0.5, omega: -1.5 });
        let inside = Twist2D { vx: -0.4, vy: 0.2, omega: -0.7 };
        g.command(inside, MS(200), MS(1));
        assert_eq!(g.output(MS(1)).twist, inside);
        g.command(Twist2D { vx: 9.0, vy: -9.0, omega: 9.0 }, MS(200), MS(1));
        assert!(!g.command(fwd(f64::NAN), MS(200), MS(2)));
        assert_eq!(g.output(MS(3)).twist.vx, 1.0, "a NaN command does not replace the last good one");
    }

    #[test]
    fn estop_latches_until_reset_and_reset_does_not_revive_motion() {
        let mut g = SafetyGate::new(MS(300), SpeedLimits::default());
        g.command(fwd(0.5), MS(200), MS(0));
        assert_eq!(g.estop_reason(), None);
        g.estop("operator");
        assert_eq!(g.estop_reason(), Some("operator"));
        let out = g.output(MS(1));
        assert!(out.estopped && out.twist == Twist2D::ZERO);
        assert!(!g.command(fwd(0.5), MS(200), MS(2)), "commands refused while stopped");
        assert_eq!(g.output(MS(3)).twist, Twist2D::ZERO);
        g.reset();
        assert_eq!(g.estop_reason(), None);
        assert_eq!(g.output(MS(4)).twist, Twist2D::ZERO, "reset alone does not move");
        assert!(g.command(fwd(0.2), MS(200), MS(5)));
        assert_eq!(g.output(MS(6)).twist.vx, 0.2);
    }
}
