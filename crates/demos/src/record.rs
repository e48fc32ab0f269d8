//! Recording a demonstration: robot poses (map frame) while someone drives, turned into states
//! in the person's frame with speeds, sampled at a fixed period.

use socrates_proto::Pose2D;

use crate::demo::Demonstration;
use crate::grid::{person_frame, State};

/// Accumulates one demonstration.
#[derive(Debug, Clone)]
pub struct Recorder {
    person: Pose2D,
    gaze: bool,
    dt_s: f64,
    stop_distance_m: f64,
    states: Vec<State>,
    last: Option<(f64, Pose2D)>,
}

impl Recorder {
    /// `dt_s`: the sampling period of the stored states.
    pub fn new(person: Pose2D, gaze: bool, dt_s: f64, stop_distance_m: f64) -> Self {
        Self { person, gaze, dt_s, stop_distance_m, states: Vec::new(), last: None }
    }

    /// Offers a robot pose at time `t_s`; returns true once the robot has reached the person
    /// (within the stop distance and nearly still), when the recording is complete.
    pub fn push(&mut self, t_s: f64, pose: Pose2D) -> bool {
        if !pose.is_finite() || !t_s.is_finite() {
            return false;
        }
        let Some((t0, p0)) = self.last else {
            self.last = Some((t_s, pose));
            return false;
        };
        if t_s - t0 < self.dt_s {
            return false;
        }
        let v = pose.distance(&p0) / (t_s - t0);
        let (x, y, theta) = person_frame(self.person, p0);
        self.states.push(State { x, y, theta, v });
        self.last = Some((t_s, pose));
        let (hx, hy, _) = person_frame(self.person, pose);
        hx.hypot(hy) <= self.stop_distance_m && v < 0.05
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The demonstration recorded so far.
    pub fn finish(self, id: &str, demonstrator: &str) -> Demonstration {
        Demonstration {
            id: id.to_owned(),
            demonstrator: demonstrator.to_owned(),
            gaze: u8::from(self.gaze),
            dt_s: self.dt_s,
            states: self.states,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn a_drive_to_the_person_becomes_states_in_their_frame_until_reach() {
        // The person at (2, 1) facing −y; the robot drives from (2, −3) up to them at 0.5 m/s.
        let person = Pose2D::new(2.0, 1.0, -std::f64::consts::FRAC_PI_2);
        let mut r = Recorder::new(person, true, 0.2, 0.6);
        let mut done = false;
        let mut t = 0.0;
        let mut y = -3.0;
        while !done && t < 30.0 {
            let pose = Pose2D::new(2.0, y, std::f64::consts::FRAC_PI_2);
            done = r.push(t, pose);
            t += 0.05;
            if y < 1.0 - 0.55 {
                y += 0.5 * 0.05;
            }
        }
        assert!(done, "the recording ends at the person");
        assert!(!r.push(f64::NAN, Pose2D::new(0.0, 0.0, 0.0)));
        let d = r.finish("d", "me");
        d.validate().unwrap();
        let first = d.states[0];
        assert!((first.x - 4.0).abs() < 1e-9 && first.y.abs() < 1e-9, "4 m in front: {first:?}");
        assert!((first.theta.abs() - std::f64::consts::PI).abs() < 1e-9, "facing the person");
        assert!((d.states[3].v - 0.5).abs() < 0.03, "{:?}", d.states[3]);
        assert!(d.states.last().unwrap().x < 0.7);
    }
}
