//! The paper's state grid: the robot's pose in the person's frame and its speed.
//!
//! The person stands at the origin facing +x. A state is `(x, y, θ, v)`: the robot's position
//! and heading in that frame, and its speed. The inducing points are the full grid of
//! [`StateGrid::paper`] (24 × 13 × 8 × 3 = 7488 per gaze value). Values are stored row-major
//! with `x` slowest and `v` fastest.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

/// One axis of the grid: evenly spaced values; `periodic` for headings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    pub values: Vec<f64>,
    pub periodic: bool,
    /// Kernels see `scale · value`: distances on this axis are multiplied by it.
    #[serde(default = "unit")]
    pub scale: f64,
}

fn unit() -> f64 {
    1.0
}

impl Axis {
    pub fn linear(start: f64, step: f64, count: usize) -> Self {
        Self { values: (0..count).map(|i| start + step * i as f64).collect(), periodic: false, scale: 1.0 }
    }

    /// `count` headings from −π, step 2π / count.
    pub fn headings(count: usize) -> Self {
        Self {
            values: (0..count).map(|i| -PI + 2.0 * PI * i as f64 / count as f64).collect(),
            periodic: true,
            scale: 1.0,
        }
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    fn step(&self) -> f64 {
        if self.periodic {
            2.0 * PI / self.len() as f64
        } else if self.len() > 1 {
            self.values[1] - self.values[0]
        } else {
            1.0
        }
    }

    /// Squared distance between two values on this axis (the chord for headings, so that an RBF
    /// kernel on it stays positive definite: it is the Gaussian kernel of the point on the unit
    /// circle).
    pub fn sq_dist(&self, a: f64, b: f64) -> f64 {
        let d2 = if self.periodic { 2.0 - 2.0 * (a - b).cos() } else { (a - b) * (a - b) };
        d2 * self.scale * self.scale
    }

    /// Index of the nearest value (wrapping for headings, clamping otherwise).
    pub fn nearest(&self, value: f64) -> usize {
        let n = self.len();
        let step = self.step();
        if self.periodic {
            let t = (value - self.values[0]).rem_euclid(2.0 * PI);
            ((t / step).round() as usize) % n
        } else {
            let t = ((value - self.values[0]) / step).round();
            t.clamp(0.0, (n - 1) as f64) as usize
        }
    }

    /// The two neighbouring indices and the weight of the second, for linear interpolation.
    /// Outside a linear axis the edge value is held.
    pub fn bracket(&self, value: f64) -> (usize, usize, f64) {
        let n = self.len();
        let step = self.step();
        if self.periodic {
            let t = (value - self.values[0]).rem_euclid(2.0 * PI) / step;
            let i = (t.floor() as usize) % n;
            (i, (i + 1) % n, t - t.floor())
        } else {
            let t = ((value - self.values[0]) / step).clamp(0.0, (n - 1) as f64);
            let i = (t.floor() as usize).min(n.saturating_sub(2));
            let w = t - i as f64;
            (i, (i + 1).min(n - 1), w)
        }
    }

    /// True when `value` lies within the axis (half a step of slack at the ends).
    pub fn contains(&self, value: f64) -> bool {
        if self.periodic {
            return value.is_finite();
        }
        let half = self.step() / 2.0;
        value >= self.values[0] - half && value <= self.values[self.len() - 1] + half
    }
}

/// The four axes x, y, θ, v.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateGrid {
    pub axes: [Axis; 4],
}

/// One state in the person's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub v: f64,
}

impl State {
    pub fn as_array(&self) -> [f64; 4] {
        [self.x, self.y, self.theta, self.v]
    }
}

/// The paper's speeds, m/s.
pub const SPEEDS: [f64; 3] = [0.15, 0.4, 0.65];

/// Kernels measure speed in units of the speed grid's step (0.25 m/s). In m/s, a σ = 1 kernel
/// is nearly flat across 0.15–0.65 and every cell's best speed becomes the average one; see
/// `docs/approach.md`.
pub const SPEED_SCALE: f64 = 4.0;

/// The speed axis.
pub fn speed_axis() -> Axis {
    Axis { values: SPEEDS.to_vec(), periodic: false, scale: SPEED_SCALE }
}

impl StateGrid {
    /// x: 24 values from −6 step 0.5; y: −3..3 step 0.5; θ: 8 headings; v: 0.15, 0.4, 0.65.
    pub fn paper() -> Self {
        Self { axes: [Axis::linear(-6.0, 0.5, 24), Axis::linear(-3.0, 0.5, 13), Axis::headings(8), speed_axis()] }
    }

    pub fn shape(&self) -> [usize; 4] {
        [self.axes[0].len(), self.axes[1].len(), self.axes[2].len(), self.axes[3].len()]
    }

    pub fn len(&self) -> usize {
        self.shape().iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn index(&self, i: [usize; 4]) -> usize {
        let s = self.shape();
        ((i[0] * s[1] + i[1]) * s[2] + i[2]) * s[3] + i[3]
    }

    /// The grid coordinates of flat index `k`.
    pub fn unravel(&self, mut k: usize) -> [usize; 4] {
        let s = self.shape();
        let mut out = [0; 4];
        for d in (0..4).rev() {
            out[d] = k % s[d];
            k /= s[d];
        }
        out
    }

    pub fn state(&self, k: usize) -> State {
        let i = self.unravel(k);
        State {
            x: self.axes[0].values[i[0]],
            y: self.axes[1].values[i[1]],
            theta: self.axes[2].values[i[2]],
            v: self.axes[3].values[i[3]],
        }
    }

    /// Index of the grid point nearest to `s`.
    pub fn nearest(&self, s: &State) -> usize {
        let a = s.as_array();
        self.index([
            self.axes[0].nearest(a[0]),
            self.axes[1].nearest(a[1]),
            self.axes[2].nearest(a[2]),
            self.axes[3].nearest(a[3]),
        ])
    }

    /// True when the position lies on the grid (headings always do; speeds are not checked).
    pub fn covers(&self, x: f64, y: f64) -> bool {
        self.axes[0].contains(x) && self.axes[1].contains(y)
    }
}

/// `p` (map frame) in the frame of `person` (origin at the person, +x where they face), as
/// `(x, y, theta)`.
pub fn person_frame(person: socrates_proto::Pose2D, p: socrates_proto::Pose2D) -> (f64, f64, f64) {
    let (dx, dy) = (p.x - person.x, p.y - person.y);
    let (s, c) = person.theta.sin_cos();
    (c * dx + s * dy, -s * dx + c * dy, wrap(p.theta - person.theta))
}

/// Wraps an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = (a + PI).rem_euclid(2.0 * PI);
    if t == 0.0 {
        PI
    } else {
        t - PI
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_grid_has_7488_points_and_round_trips_indices() {
        let g = StateGrid::paper();
        assert_eq!(g.len(), 7488);
        assert_eq!(g.axes[0].values[23], 5.5);
        assert_eq!(g.axes[1].values[12], 3.0);
        for k in [0, 1, 77, 4000, 7487] {
            assert_eq!(g.index(g.unravel(k)), k);
            assert_eq!(g.nearest(&g.state(k)), k);
        }
    }

    #[test]
    fn headings_wrap_and_positions_clamp() {
        let g = StateGrid::paper();
        assert_eq!(g.axes[2].nearest(PI), 0, "π is −π");
        assert_eq!(g.axes[2].nearest(-PI / 4.0 + 0.1), 3);
        assert_eq!(g.axes[0].nearest(-100.0), 0);
        assert_eq!(g.axes[0].nearest(100.0), 23);
        let (i, j, w) = g.axes[2].bracket(PI - 0.1);
        assert_eq!((i, j), (7, 0));
        assert!(w > 0.8 && w < 1.0);
        assert!(g.covers(0.0, 0.0) && !g.covers(0.0, 4.0) && !g.covers(7.0, 0.0));
    }
}
