//! The scripted expert behind the shipped (synthetic) demonstration set.
//!
//! No person drove these. The script encodes the behaviour the paper's demonstrators showed:
//! when the person looks at the robot, come in from the front, lining up on the person's facing
//! axis and slowing down over the last couple of metres; when they do not, stay out of their
//! back, come round to their side and close in laterally, slowing down the same way. Four
//! "demonstrators" differ in cruise speed, where they start slowing and how wide they swing,
//! like the paper's four people. The robot faces where it drives, so at the end it faces the
//! person.

use rand::{rngs::StdRng, Rng, SeedableRng};

use crate::demo::{DemoSet, Demonstration};
use crate::grid::{wrap, State};

/// One demonstrator's habits.
#[derive(Debug, Clone, Copy)]
pub struct Style {
    pub name: &'static str,
    pub cruise: f64,
    /// Distance to the person at which slowing down starts, metres.
    pub slow_from: f64,
    /// Final speed, m/s.
    pub final_speed: f64,
    /// How far out the side approach swings, metres.
    pub swing: f64,
}

pub const STYLES: [Style; 4] = [
    Style { name: "expert-a", cruise: 0.65, slow_from: 1.8, final_speed: 0.15, swing: 1.8 },
    Style { name: "expert-b", cruise: 0.55, slow_from: 1.5, final_speed: 0.15, swing: 1.5 },
    Style { name: "expert-c", cruise: 0.6, slow_from: 2.2, final_speed: 0.12, swing: 2.0 },
    Style { name: "expert-d", cruise: 0.5, slow_from: 1.6, final_speed: 0.15, swing: 1.6 },
];

/// Where the approach ends: this far from the person's centre.
pub const STOP_DISTANCE_M: f64 = 0.55;

const DT_S: f64 = 0.22;

/// Drives along the polyline `waypoints` from `start`, facing where it goes, with the style's
/// speed profile, sampling every [`DT_S`].
fn drive(start: (f64, f64), waypoints: &[(f64, f64)], style: &Style) -> Vec<State> {
    let mut p = start;
    let mut states = Vec::new();
    let mut heading = (waypoints[0].1 - p.1).atan2(waypoints[0].0 - p.0);
    let mut target = 0;
    for _ in 0..400 {
        let d_person = p.0.hypot(p.1);
        let v = if d_person >= style.slow_from {
            style.cruise
        } else {
            let t = ((d_person - STOP_DISTANCE_M) / (style.slow_from - STOP_DISTANCE_M)).clamp(0.0, 1.0);
            style.final_speed + (style.cruise - style.final_speed) * t
        };
        let goal = waypoints[target];
        let (dx, dy) = (goal.0 - p.0, goal.1 - p.1);
        let dist = dx.hypot(dy);
        if target + 1 == waypoints.len() && dist < v * DT_S {
            states.push(State { x: goal.0, y: goal.1, theta: heading, v: style.final_speed });
            break;
        }
        // Turn toward the target at a bounded rate, as a joystick driver would.
        let wanted = dy.atan2(dx);
        heading = wrap(heading + wrap(wanted - heading).clamp(-0.5, 0.5));
        states.push(State { x: p.0, y: p.1, theta: heading, v });
        p = (p.0 + v * DT_S * heading.cos(), p.1 + v * DT_S * heading.sin());
        if target + 1 < waypoints.len() && dist < 0.4 {
            target += 1;
        }
    }
    states
}

/// One demonstration from `start` (person frame) with `gaze`.
pub fn demonstrate(id: &str, start: (f64, f64), gaze: bool, style: &Style) -> Demonstration {
    let waypoints: Vec<(f64, f64)> = if gaze {
        // Line up on the facing axis a little way out, then come straight in.
        let line_up = (start.0.clamp(1.5, 2.5), 0.0);
        vec![line_up, (STOP_DISTANCE_M, 0.0)]
    } else {
        // Round to the near side, clear of the back, then close in sideways.
        let side = if start.1 >= 0.0 { 1.0 } else { -1.0 };
        vec![(-0.6, side * style.swing), (0.0, side * (style.swing - 0.4).max(1.0)), (0.0, side * STOP_DISTANCE_M)]
    };
    Demonstration {
        id: id.to_owned(),
        demonstrator: style.name.to_owned(),
        gaze: u8::from(gaze),
        dt_s: DT_S,
        states: drive(start, &waypoints, style),
    }
}

/// The shipped set: `per_gaze` demonstrations for each gaze value (rounded up to even: they
/// come in mirrored pairs, starting at (x, y) and (x, −y), since a person's left and right are
/// alike and an unbalanced set would teach a side preference nobody showed), the styles taking
/// turns. Starts with gaze lie in front of the person (x 3..5.5), starts without gaze behind or
/// beside them (x −5.5..0.5); all within the paper's grid.
pub fn demonstration_set(per_gaze: usize, seed: u64) -> DemoSet {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut demos = Vec::new();
    for gaze in [true, false] {
        for pair in 0..per_gaze.div_ceil(2) {
            let style = &STYLES[pair % STYLES.len()];
            let (x, y) = if gaze {
                (rng.random_range(3.0..5.5), rng.random_range(0.2..2.5))
            } else {
                (rng.random_range(-5.5..0.5), rng.random_range(0.3..2.8))
            };
            for (k, start) in [(x, y), (x, -y)].into_iter().enumerate() {
                let id = format!("{}-{:02}", if gaze { "gaze" } else { "nogaze" }, 2 * pair + k);
                demos.push(demonstrate(&id, start, gaze, style));
            }
        }
    }
    DemoSet::new(
        format!(
            "SYNTHETIC: scripted expert (socrates_approach::expert, seed {seed}), {} demonstrations in mirrored pairs, {} styles; no person drove these",
            demos.len(),
            STYLES.len()
        ),
        true,
        demos,
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn the_expert_ends_close_slow_and_on_the_expected_side() {
        let set = demonstration_set(9, 7);
        assert_eq!(set.demonstrations.len(), 20, "nine per gaze rounds up to five pairs");
        set.validate().unwrap();
        let total: usize = set.demonstrations.iter().map(|d| d.states.len()).sum();
        assert!((400..1100).contains(&total), "{total} states");
        for d in &set.demonstrations {
            let last = d.states.last().unwrap();
            assert!(last.x.hypot(last.y) < 0.6, "{} ends at {:?}", d.id, last);
            assert!(last.v <= 0.15);
            let bearing = last.y.atan2(last.x).abs();
            if d.gaze == 1 {
                assert!(bearing < 0.3, "{} ends off the front: {bearing}", d.id);
            } else {
                assert!((bearing - std::f64::consts::FRAC_PI_2).abs() < 0.4, "{} ends off the side: {bearing}", d.id);
            }
            // Facing the person at the end.
            let to_person = (-last.y).atan2(-last.x);
            assert!(wrap(to_person - last.theta).abs() < 0.5, "{} faces {} at the end", d.id, last.theta);
        }
    }
}
