//! The approach reward the planner reads: learned (R_I), distilled (R_L) or both,
//! R_T = w_r R_I + (1 − w_r) R_L with each part scaled to [0, 1] first.

use serde::{Deserialize, Serialize};

use crate::grid::StateGrid;
use crate::kd::Distilled;
use crate::kdmrl::LearnedReward;

/// Weight of the learned reward in the combination (paper: 0.2).
pub const W_R: f64 = 0.2;

/// Scaled rewards below this say nothing about speed.
pub const UNINFORMED: f64 = 0.05;

/// Speeds whose scaled reward is this close to the best count as equally good, and the faster
/// is driven: the demonstrations sample time, not distance, so their slow last metres weigh
/// more than their cruise, and a hair's difference in reward would otherwise crawl the robot
/// from three metres out.
pub const SPEED_TIE: f64 = 0.05;

/// Which reward the approach plans on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Straight position control to the person, no reward (the paper's baseline).
    Baseline,
    /// KDMRL reward alone.
    Lfd,
    /// Distilled reward alone.
    Kd,
    /// The combination.
    Hybrid,
}

impl Method {
    pub const ALL: [Method; 4] = [Method::Baseline, Method::Lfd, Method::Kd, Method::Hybrid];

    pub fn name(self) -> &'static str {
        match self {
            Method::Baseline => "baseline",
            Method::Lfd => "lfd",
            Method::Kd => "kd",
            Method::Hybrid => "hybrid",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }

    pub fn needs_advice(self) -> bool {
        matches!(self, Method::Kd | Method::Hybrid)
    }
}

impl From<socrates_proto::ApproachMethod> for Method {
    fn from(m: socrates_proto::ApproachMethod) -> Self {
        match m {
            socrates_proto::ApproachMethod::Baseline => Method::Baseline,
            socrates_proto::ApproachMethod::Lfd => Method::Lfd,
            socrates_proto::ApproachMethod::Kd => Method::Kd,
            socrates_proto::ApproachMethod::Hybrid => Method::Hybrid,
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Per (x, y, θ) cell of `values` (grid order, speed fastest-varying): the best value over
/// speeds and that speed's index.
fn best_per_cell(grid: &StateGrid, values: &[f64]) -> Vec<(f64, usize)> {
    values
        .chunks(grid.axes[3].len())
        .map(|speeds| {
            speeds.iter().enumerate().fold((f64::NEG_INFINITY, 0), |b, (i, &v)| if v > b.0 { (v, i) } else { b })
        })
        .collect()
}

fn scaled(values: &[f64]) -> Vec<f64> {
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return vec![0.0; values.len()];
    }
    values.iter().map(|v| (v - lo) / span).collect()
}

/// R_T on the grid for one gaze value, with per-cell lookups for the planner.
#[derive(Debug, Clone, PartialEq)]
pub struct ApproachReward {
    pub grid: StateGrid,
    /// In [0, 1], grid order.
    pub values: Vec<f64>,
    /// Per (x, y, θ) cell: the best value over speeds and that speed's index.
    best: Vec<(f64, usize)>,
    /// Per (x, y, θ) cell: the speed to drive there (see [`ApproachReward::speed`]).
    cell_speeds: Vec<f64>,
}

impl ApproachReward {
    /// R_T from its parts; `distilled` is `None` when no advice is available, and then the
    /// learned reward is used alone (and the caller says so).
    pub fn combine(learned: &LearnedReward, gaze: bool, distilled: Option<&Distilled>, w_r: f64) -> Self {
        let r_i = scaled(&learned.reward[usize::from(gaze)]);
        let Some(d) = distilled else { return Self::from_values(learned.grid.clone(), r_i) };
        let blend = |r_l: &[f64]| -> Vec<f64> { r_i.iter().zip(r_l).map(|(i, l)| w_r * i + (1.0 - w_r) * l).collect() };
        let values = blend(&scaled(&d.smoothed));
        // The advice's speed word is about the path it describes: within one cell of the
        // (x, y) cells Algorithm 1 wrote before the smoothing, the speed comes from R_T as
        // everywhere else; farther out, from the learned reward alone, so "approach slowly"
        // slows the advised last metre rather than the two metres the kernel blurs it over.
        let mut reward = Self::from_values(learned.grid.clone(), values);
        let learned_speeds = Self::cell_speeds(&reward.grid, &r_i);
        let [nx, ny, nt, nv] = reward.grid.shape();
        let written: Vec<bool> = d.raw.chunks(nt * nv).map(|counts| counts.iter().any(|&c| c > 0.0)).collect();
        for i in 0..nx {
            for j in 0..ny {
                let near = (i.saturating_sub(1)..=(i + 1).min(nx - 1))
                    .any(|a| (j.saturating_sub(1)..=(j + 1).min(ny - 1)).any(|b| written[a * ny + b]));
                if !near {
                    let cells = (i * ny + j) * nt..(i * ny + j + 1) * nt;
                    reward.cell_speeds[cells.clone()].copy_from_slice(&learned_speeds[cells]);
                }
            }
        }
        reward
    }

    /// R_L alone.
    pub fn distilled(grid: StateGrid, distilled: &Distilled) -> Self {
        Self::from_values(grid, scaled(&distilled.smoothed))
    }

    pub fn from_values(grid: StateGrid, values: Vec<f64>) -> Self {
        let best = best_per_cell(&grid, &values);
        let cell_speeds = Self::cell_speeds(&grid, &values);
        Self { grid, values, best, cell_speeds }
    }

    fn cell(&self, i: usize, j: usize, t: usize) -> usize {
        let s = self.grid.shape();
        (i * s[1] + j) * s[2] + t
    }

    /// max over v of R_T at a continuous pose (trilinear in x, y, θ; the edge value holds off
    /// the grid).
    pub fn value(&self, x: f64, y: f64, theta: f64) -> f64 {
        self.trilinear(x, y, theta, |cell| self.best[cell].0)
    }

    /// `per_cell` blended trilinearly in x, y, θ between the surrounding (x, y, θ) cells.
    fn trilinear(&self, x: f64, y: f64, theta: f64, per_cell: impl Fn(usize) -> f64) -> f64 {
        let (i0, i1, wx) = self.grid.axes[0].bracket(x);
        let (j0, j1, wy) = self.grid.axes[1].bracket(y);
        let (t0, t1, wt) = self.grid.axes[2].bracket(theta);
        let mut sum = 0.0;
        for (i, a) in [(i0, 1.0 - wx), (i1, wx)] {
            for (j, b) in [(j0, 1.0 - wy), (j1, wy)] {
                for (t, c) in [(t0, 1.0 - wt), (t1, wt)] {
                    sum += a * b * c * per_cell(self.cell(i, j, t));
                }
            }
        }
        sum
    }

    /// The speed to drive at a pose, m/s: in each grid cell, of the speeds whose reward is
    /// within [`SPEED_TIE`] of the best there, the fastest; blended between cells. Where the reward is under [`UNINFORMED`]
    /// nothing was learned about speed (the demonstrations' early states carry almost no
    /// leverage), and the fastest grid speed is used.
    pub fn speed(&self, x: f64, y: f64, theta: f64) -> f64 {
        // Blended between the surrounding cells as `value` is: a nearest-cell lookup steps the
        // speed every half metre.
        self.trilinear(x, y, theta, |cell| self.cell_speeds[cell])
    }

    /// Per (x, y, θ) cell: of the speeds within [`SPEED_TIE`] of the best, the fastest; where
    /// the best is under [`UNINFORMED`], the fastest grid speed.
    fn cell_speeds(grid: &StateGrid, values: &[f64]) -> Vec<f64> {
        let speeds = &grid.axes[3].values;
        let fastest = speeds.iter().cloned().fold(0.0, f64::max);
        values
            .chunks(speeds.len())
            .map(|at_cell| {
                let value = at_cell.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                if value < UNINFORMED {
                    return fastest;
                }
                speeds.iter().zip(at_cell).filter(|(_, &r)| r >= value - SPEED_TIE).map(|(&v, _)| v).fold(0.0, f64::max)
            })
            .collect()
    }

    /// Best heading and speed per (x, y) cell, for the reward plots: (x, y, θ, v, value).
    pub fn best_per_cell(&self) -> Vec<(f64, f64, f64, f64, f64)> {
        let s = self.grid.shape();
        let mut out = Vec::with_capacity(s[0] * s[1]);
        for i in 0..s[0] {
            for j in 0..s[1] {
                let (t, &(value, v)) = (0..s[2])
                    .map(|t| (t, &self.best[self.cell(i, j, t)]))
                    .fold((0, &(f64::NEG_INFINITY, 0)), |b, c| if c.1 .0 > b.1 .0 { c } else { b });
                out.push((
                    self.grid.axes[0].values[i],
                    self.grid.axes[1].values[j],
                    self.grid.axes[2].values[t],
                    self.grid.axes[3].values[v],
                    value,
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::State;

    #[test]
    fn the_advices_speed_holds_near_the_path_it_describes_and_the_learned_speed_elsewhere() {
        use std::f64::consts::PI;
        let grid = StateGrid::paper();
        let at = |x: f64, v: f64| grid.nearest(&State { x, y: 0.0, theta: PI, v });
        // The demonstrations say "fast" everywhere along the front line.
        let mut learned_values = vec![0.0; grid.len()];
        for x in [0.5, 1.0, 1.5, 2.0, 2.5, 3.0] {
            learned_values[at(x, 0.65)] = 1.0;
        }
        let learned = crate::kdmrl::LearnedReward {
            format: 1,
            grid: grid.clone(),
            params: crate::kdmrl::KdmrlParams::default(),
            reward: [learned_values.clone(), learned_values],
            alpha: [Vec::new(), Vec::new()],
            samples: [0, 0],
            off_grid: [0, 0],
            source: "test".into(),
            synthetic: true,
        };
        // The advice wrote "slow" at half a metre; the smoothing spread it along the line.
        let mut raw = vec![0.0; grid.len()];
        raw[at(0.5, 0.15)] = 1.0;
        let mut smoothed = vec![0.0; grid.len()];
        for x in [0.5, 1.0, 1.5, 2.0, 2.5, 3.0] {
            smoothed[at(x, 0.15)] = 1.0;
        }
        let d = Distilled { raw, smoothed, used_answers: 1, keywords: Vec::new() };
        let r = ApproachReward::combine(&learned, true, Some(&d), W_R);
        assert!((r.speed(0.5, 0.0, PI) - 0.15).abs() < 1e-12, "on the advised path: slow");
        assert!((r.speed(1.0, 0.0, PI) - 0.15).abs() < 1e-12, "a cell from it: slow");
        assert!((r.speed(2.0, 0.0, PI) - 0.65).abs() < 1e-12, "the blur alone does not slow the robot");
        // Where to go is still R_T's: the blurred advice counts for the value.
        assert!((r.value(2.0, 0.0, PI) - (1.0 - W_R)).abs() < 1e-12);
        let alone = ApproachReward::combine(&learned, true, None, W_R);
        assert!((alone.speed(1.0, 0.0, PI) - 0.65).abs() < 1e-12);
    }

    #[test]
    fn values_interpolate_and_speeds_come_from_the_best_cell() {
        use std::f64::consts::PI;
        let grid = StateGrid::paper();
        let mut values = vec![0.0; grid.len()];
        let k = grid.nearest(&State { x: 1.0, y: 0.0, theta: PI, v: 0.15 });
        values[k] = 1.0;
        let r = ApproachReward::from_values(grid.clone(), values.clone());
        assert!((r.value(1.0, 0.0, PI) - 1.0).abs() < 1e-12);
        assert!((r.value(1.25, 0.0, PI) - 0.5).abs() < 1e-12);
        assert_eq!(r.value(3.0, 0.0, 0.0), 0.0);
        assert!((r.speed(1.0, 0.0, PI) - 0.15).abs() < 1e-12, "the slow speed is the best there");
        // Half-way to an uninformed cell (the fastest speed): half-way in speed, no step.
        assert!((r.speed(1.25, 0.0, PI) - 0.4).abs() < 1e-12, "{}", r.speed(1.25, 0.0, PI));
        assert_eq!(r.speed(-4.0, 0.0, 0.0), 0.65, "no reward, no reason to crawl");
        // A near tie between speeds drives the faster; a clear preference the slower.
        let k04 = grid.nearest(&State { x: 1.0, y: 0.0, theta: PI, v: 0.4 });
        values[k04] = 1.0 - SPEED_TIE / 2.0;
        let tie = ApproachReward::from_values(grid.clone(), values.clone());
        assert!((tie.speed(1.0, 0.0, PI) - 0.4).abs() < 1e-12);
        values[k04] = 1.0 - 2.0 * SPEED_TIE;
        let clear = ApproachReward::from_values(grid, values);
        assert!((clear.speed(1.0, 0.0, PI) - 0.15).abs() < 1e-12);
        assert!(Method::parse("hybrid") == Some(Method::Hybrid) && Method::parse("x").is_none());
    }

    #[test]
    fn scaling_maps_to_the_unit_interval_and_flat_to_zero() {
        assert_eq!(scaled(&[2.0, 4.0, 3.0]), vec![0.0, 1.0, 0.5]);
        assert_eq!(scaled(&[1.0, 1.0]), vec![0.0, 0.0]);
    }
}
