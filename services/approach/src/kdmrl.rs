//! Kernel density matching reward learning (KDMRL, paper section IV-C), solved exactly through
//! the Kronecker structure of the grid kernel.
//!
//! The objective over the inducing-point weights α is
//!
//! ```text
//! V(α) = (1/Z) αᵀ K_U K_D g − (λ/2) αᵀ K_U α − (β/2) αᵀ α
//! ```
//!
//! Its gradient vanishes where `(λ K_U + β I) α = (1/Z) K_U K_D g`. (The paper prints
//! `(β K_U + λ I)`; the derivation puts λ on the Hilbert-norm term K_U and β on the plain norm,
//! and this code follows the derivation — `docs/approach.md` has the working.) The reward at the
//! inducing points is `R = K_U α`.
//!
//! The inducing points are a full grid and the kernels are products of one-dimensional RBF
//! kernels, so `K_U = K_x ⊗ K_y ⊗ K_θ ⊗ K_v`. With each factor's eigendecomposition
//! `K_d = Q_d Λ_d Q_dᵀ`, `K_U = Q Λ Qᵀ` with `Q = ⊗ Q_d` and `Λ = ⊗ Λ_d`, hence
//!
//! ```text
//! α = Q diag(μ / (λ μ + β)) Qᵀ b,   R = Q diag(μ² / (λ μ + β)) Qᵀ b,   b = (1/Z) K_D g
//! ```
//!
//! where μ runs over the products of the factors' eigenvalues. Applying `Q` or `Qᵀ` is four
//! small mode products; `b` is one matrix product because the density kernel factors too.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::demo::{training_samples, DemoError, DemoSet, TrainingSamples};
use crate::grid::{Axis, State, StateGrid};

/// The paper's hyper-parameters (appendix).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KdmrlParams {
    pub beta: f64,
    pub lambda: f64,
    pub z: f64,
    /// Leverage base δ: γ = δ^(T − t).
    pub delta: f64,
    /// Reward kernel k(·,·) width.
    pub sigma_reward: f64,
    /// Density kernel k_μ(·,·) width.
    pub sigma_density: f64,
}

impl Default for KdmrlParams {
    fn default() -> Self {
        Self { beta: 0.2, lambda: 0.01, z: 200.0, delta: 0.8, sigma_reward: 1.0, sigma_density: 0.5 }
    }
}

/// One axis's kernel matrix and its eigendecomposition.
#[derive(Debug, Clone)]
struct Factor {
    q: DMatrix<f64>,
    mu: DVector<f64>,
}

fn kernel_matrix(axis: &Axis, sigma: f64) -> DMatrix<f64> {
    let n = axis.len();
    DMatrix::from_fn(n, n, |i, j| (-axis.sq_dist(axis.values[i], axis.values[j]) / (2.0 * sigma * sigma)).exp())
}

/// The normaliser that makes the 1-D density kernel integrate to one over its axis (the real
/// line, or the circle for headings).
fn density_normaliser(axis: &Axis, sigma: f64) -> f64 {
    if axis.periodic {
        // ∫_{−π}^{π} exp(−(2 − 2 cos t) / 2σ²) dt, by the trapezoid rule (periodic: spectrally exact).
        let n = 4096;
        let h = 2.0 * std::f64::consts::PI / n as f64;
        let sum: f64 = (0..n).map(|i| (-axis.sq_dist(0.0, i as f64 * h) / (2.0 * sigma * sigma)).exp()).sum();
        1.0 / (sum * h)
    } else {
        axis.scale / ((2.0 * std::f64::consts::PI).sqrt() * sigma)
    }
}

/// `out = (M along mode `mode`) · t` for a row-major tensor of `shape`; `transpose` applies Mᵀ.
fn mode_product(t: &[f64], shape: [usize; 4], mode: usize, m: &DMatrix<f64>, transpose: bool, out: &mut [f64]) {
    let n = shape[mode];
    let outer: usize = shape[..mode].iter().product();
    let inner: usize = shape[mode + 1..].iter().product();
    out.iter_mut().for_each(|v| *v = 0.0);
    for o in 0..outer {
        let base = o * n * inner;
        for i in 0..n {
            let dst = &mut out[base + i * inner..base + (i + 1) * inner];
            for j in 0..n {
                let w = if transpose { m[(j, i)] } else { m[(i, j)] };
                let src = &t[base + j * inner..base + (j + 1) * inner];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += w * s;
                }
            }
        }
    }
}

/// `K_U = ⊗ K_d` on a grid, kept as its factors' eigendecompositions.
#[derive(Debug, Clone)]
pub struct KroneckerKernel {
    shape: [usize; 4],
    factors: Vec<Factor>,
    /// `Q_θ ⊗ Q_v`: the last two modes applied as one small matrix product.
    q_tv: DMatrix<f64>,
    /// Products of the factors' eigenvalues, one per grid point (flat order).
    mu: Vec<f64>,
}

impl KroneckerKernel {
    pub fn new(grid: &StateGrid, sigma: f64) -> Self {
        let factors: Vec<Factor> = grid
            .axes
            .iter()
            .map(|axis| {
                let eig = SymmetricEigen::new(kernel_matrix(axis, sigma));
                Factor { q: eig.eigenvectors, mu: eig.eigenvalues }
            })
            .collect();
        let shape = grid.shape();
        let mut mu = Vec::with_capacity(grid.len());
        for k in 0..grid.len() {
            let i = grid.unravel(k);
            mu.push((0..4).map(|d| factors[d].mu[i[d]]).product());
        }
        let q_tv = factors[2].q.kronecker(&factors[3].q);
        Self { shape, factors, q_tv, mu }
    }

    /// `Qᵀ v` (`transpose`) or `Q v`: mode products along x and y, then one (θ·v) × (θ·v)
    /// matrix product for the last two (their inner loops would be 3 and 1 long).
    fn rotate(&self, v: &[f64], transpose: bool) -> Vec<f64> {
        let mut a = v.to_vec();
        let mut b = vec![0.0; v.len()];
        for d in 0..2 {
            mode_product(&a, self.shape, d, &self.factors[d].q, transpose, &mut b);
            std::mem::swap(&mut a, &mut b);
        }
        let ntv = self.shape[2] * self.shape[3];
        // Row-major [xy][θv] data is the column-major (θv) × (xy) matrix.
        let m = nalgebra::DMatrixView::from_slice(&a, ntv, a.len() / ntv);
        let out = if transpose { self.q_tv.tr_mul(&m) } else { &self.q_tv * m };
        out.as_slice().to_vec()
    }

    /// `Q diag(f(μ)) Qᵀ v`.
    pub fn apply_spectral(&self, v: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
        let mut c = self.rotate(v, true);
        for (c, &mu) in c.iter_mut().zip(&self.mu) {
            *c *= f(mu);
        }
        self.rotate(&c, false)
    }

    /// `Q diag(f(μ)) Qᵀ v` and `Q diag(h(μ)) Qᵀ v`, sharing `Qᵀ v`.
    pub fn apply_spectral_pair(
        &self,
        v: &[f64],
        f: impl Fn(f64) -> f64,
        h: impl Fn(f64) -> f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let c = self.rotate(v, true);
        let cf: Vec<f64> = c.iter().zip(&self.mu).map(|(c, &mu)| c * f(mu)).collect();
        let ch: Vec<f64> = c.iter().zip(&self.mu).map(|(c, &mu)| c * h(mu)).collect();
        (self.rotate(&cf, false), self.rotate(&ch, false))
    }

    /// The smallest eigenvalue of K_U (positive: the kernel is positive definite).
    pub fn smallest_eigenvalue(&self) -> f64 {
        self.mu.iter().cloned().fold(f64::INFINITY, f64::min)
    }
}

/// The step of an evenly spaced linear axis.
fn even_step(axis: &Axis) -> Option<f64> {
    if axis.periodic || axis.len() < 3 {
        return None;
    }
    let h = axis.values[1] - axis.values[0];
    let even = axis.values.windows(2).all(|w| ((w[1] - w[0]) - h).abs() <= 1e-12 * h.abs().max(1.0));
    even.then_some(h)
}

/// `exp(−s² (u₀ + i h − c)² · inv)` for every grid value i and coordinate c, with two `exp`s per
/// coordinate instead of one per grid value: the exponent is E₀ + i·r + i²·w, so the value is
/// exp(E₀) · exp(r)^i · exp(w i²) (the last factor shared by every coordinate).
fn gaussian_columns(u0: f64, h: f64, count: usize, scale: f64, coords: &[f64], inv: f64) -> Vec<Vec<f64>> {
    let (hs, k) = (h * scale, scale * scale * inv);
    let w: Vec<f64> = (0..count).map(|i| (-(i as f64 * hs).powi(2) * inv).exp()).collect();
    let mut out = vec![Vec::with_capacity(coords.len()); count];
    for &c in coords {
        let d0 = u0 - c;
        let mut v = (-d0 * d0 * k).exp();
        let ratio = (-2.0 * hs * scale * d0 * inv).exp();
        for (i, col) in out.iter_mut().enumerate() {
            col.push(v * w[i]);
            v *= ratio;
        }
    }
    out
}

/// `b = (1/Z) K_D g`: the leverage-weighted kernel density of the samples at every grid point.
/// The density kernel factors over the axes, so this is one (θ·v) × N_D × (x·y) matrix product.
/// (Two threads, each with half the samples, measured no faster on a 2-vCPU machine.)
pub fn density(grid: &StateGrid, samples: &TrainingSamples, sigma: f64, z: f64) -> Vec<f64> {
    let shape = grid.shape();
    let n = samples.states.len();
    let norm: f64 = grid.axes.iter().map(|a| density_normaliser(a, sigma)).product::<f64>() / z;
    let (nxy, ntv) = (shape[0] * shape[1], shape[2] * shape[3]);
    let states = &samples.states;
    // Per-axis kernel values: one column per grid value, samples down the column, so that the
    // factor matrices are built column by column (nalgebra's layout) without zero-filling.
    let inv = 1.0 / (2.0 * sigma * sigma);
    let columns = |d: usize| -> Vec<Vec<f64>> {
        let axis = &grid.axes[d];
        let coords: Vec<f64> = states.iter().map(|s| s.as_array()[d]).collect();
        if let Some(h) = even_step(axis) {
            return gaussian_columns(axis.values[0], h, axis.len(), axis.scale, &coords, inv);
        }
        axis.values.iter().map(|&u| coords.iter().map(|&c| (-axis.sq_dist(u, c) * inv).exp()).collect()).collect()
    };
    let gw: Vec<f64> = samples.weights.iter().map(|g| g * norm).collect();
    let (ex, ey, et, ev) = (columns(0), columns(1), columns(2), columns(3));
    let mut av = Vec::with_capacity(n * nxy);
    for x in &ex {
        for y in &ey {
            av.extend(x.iter().zip(y).zip(&gw).map(|((x, y), g)| g * x * y));
        }
    }
    let a = DMatrix::from_vec(n, nxy, av);
    let mut bv = Vec::with_capacity(n * ntv);
    for t in &et {
        for v in &ev {
            bv.extend(t.iter().zip(v).map(|(t, v)| t * v));
        }
    }
    let b = DMatrix::from_vec(n, ntv, bv);
    // (Bᵀ A) is (θ·v) × (x·y); column-major storage of it is exactly the row-major flat order.
    b.tr_mul(&a).as_slice().to_vec()
}

/// The learned weights and the reward they give at the grid points.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    pub alpha: Vec<f64>,
    pub reward: Vec<f64>,
}

/// The exact KDMRL solution for `samples` by the Kronecker eigendecomposition.
pub fn solve(grid: &StateGrid, kernel: &KroneckerKernel, samples: &TrainingSamples, p: &KdmrlParams) -> Solution {
    let b = density(grid, samples, p.sigma_density, p.z);
    let (lambda, beta) = (p.lambda, p.beta);
    let (alpha, reward) =
        kernel.apply_spectral_pair(&b, |mu| mu / (lambda * mu + beta), |mu| mu * mu / (lambda * mu + beta));
    Solution { alpha, reward }
}

/// The same solution by dense matrices: K_U and K_D built entry by entry and a Cholesky solve
/// of `(λ K_U + β I) α = (1/Z) K_U K_D g`. O(N³); for tests and benchmarks on small grids.
pub fn solve_dense(grid: &StateGrid, samples: &TrainingSamples, p: &KdmrlParams) -> Option<Solution> {
    let n = grid.len();
    let points: Vec<State> = (0..n).map(|k| grid.state(k)).collect();
    let sq = |a: &State, b: &State| -> [f64; 4] {
        let (a, b) = (a.as_array(), b.as_array());
        [0, 1, 2, 3].map(|d| grid.axes[d].sq_dist(a[d], b[d]))
    };
    let rbf = |d: [f64; 4], sigma: f64| (-d.iter().sum::<f64>() / (2.0 * sigma * sigma)).exp();
    let ku = DMatrix::from_fn(n, n, |i, j| rbf(sq(&points[i], &points[j]), p.sigma_reward));
    let norm: f64 = grid.axes.iter().map(|a| density_normaliser(a, p.sigma_density)).product();
    let kd = DMatrix::from_fn(n, samples.states.len(), |i, k| {
        norm * rbf(sq(&points[i], &samples.states[k]), p.sigma_density)
    });
    let g = DVector::from_column_slice(&samples.weights);
    let b = (&kd * g) / p.z;
    let rhs = &ku * &b;
    let system = &ku * p.lambda + DMatrix::identity(n, n) * p.beta;
    let alpha = system.cholesky()?.solve(&rhs);
    let reward = &ku * &alpha;
    Some(Solution { alpha: alpha.as_slice().to_vec(), reward: reward.as_slice().to_vec() })
}

/// The learned-reward file format this build reads and writes.
pub const REWARD_FORMAT: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum RewardFileError {
    #[error("cannot read or write rewards {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("rewards {path} are not valid JSON: {source}")]
    Parse { path: String, source: serde_json::Error },
    #[error("reward file format {found}, this build reads format {REWARD_FORMAT}")]
    WrongFormat { found: u32 },
    #[error("reward file is inconsistent: {0}")]
    Inconsistent(String),
}

/// Rewards learned from demonstrations, one table per gaze value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedReward {
    pub format: u32,
    pub grid: StateGrid,
    pub params: KdmrlParams,
    /// `[gaze 0, gaze 1]`, each in grid order, raw (not scaled).
    pub reward: [Vec<f64>; 2],
    /// Inducing-point weights α, same layout.
    pub alpha: [Vec<f64>; 2],
    /// Demonstration states used and left out (off the grid) per gaze value.
    pub samples: [usize; 2],
    pub off_grid: [usize; 2],
    /// The demonstrations' `source` and whether they were synthetic.
    pub source: String,
    pub synthetic: bool,
}

impl LearnedReward {
    pub fn save(&self, path: &std::path::Path) -> Result<(), RewardFileError> {
        let io = |source| RewardFileError::Io { path: path.display().to_string(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let text = serde_json::to_string(self).map_err(|e| io(std::io::Error::other(e)))?;
        std::fs::write(path, text).map_err(io)
    }

    pub fn load(path: &std::path::Path) -> Result<Self, RewardFileError> {
        let p = || path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| RewardFileError::Io { path: p(), source })?;
        let head: serde_json::Value =
            serde_json::from_str(&text).map_err(|source| RewardFileError::Parse { path: p(), source })?;
        if let Some(found) = head.get("format").and_then(|f| f.as_u64()).filter(|&f| f != u64::from(REWARD_FORMAT)) {
            return Err(RewardFileError::WrongFormat { found: found as u32 });
        }
        let r: LearnedReward =
            serde_json::from_value(head).map_err(|source| RewardFileError::Parse { path: p(), source })?;
        let n = r.grid.len();
        if r.reward.iter().chain(&r.alpha).any(|v| v.len() != n) {
            return Err(RewardFileError::Inconsistent(format!("tables do not have the grid's {n} points")));
        }
        if r.reward.iter().flatten().any(|v| !v.is_finite()) {
            return Err(RewardFileError::Inconsistent("a reward is not finite".into()));
        }
        Ok(r)
    }
}

/// Learns both gaze values' rewards from `set` on `grid`.
pub fn learn(set: &DemoSet, grid: &StateGrid, p: &KdmrlParams) -> Result<LearnedReward, DemoError> {
    set.validate()?;
    let kernel = KroneckerKernel::new(grid, p.sigma_reward);
    let mut out = LearnedReward {
        format: REWARD_FORMAT,
        grid: grid.clone(),
        params: *p,
        reward: [Vec::new(), Vec::new()],
        alpha: [Vec::new(), Vec::new()],
        samples: [0; 2],
        off_grid: [0; 2],
        source: set.source.clone(),
        synthetic: set.synthetic,
    };
    for gaze in 0..2u8 {
        let samples = training_samples(set, grid, gaze, p.delta)?;
        let solution = solve(grid, &kernel, &samples, p);
        let g = gaze as usize;
        out.samples[g] = samples.states.len();
        out.off_grid[g] = samples.off_grid;
        out.reward[g] = solution.reward;
        out.alpha[g] = solution.alpha;
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn small_grid() -> StateGrid {
        StateGrid {
            axes: [
                Axis::linear(-2.0, 0.5, 7),
                Axis::linear(-1.0, 0.5, 5),
                Axis::headings(8),
                crate::grid::speed_axis(),
            ],
        }
    }

    fn samples() -> TrainingSamples {
        let states: Vec<State> = (0..40)
            .map(|i| {
                let t = i as f64 / 40.0;
                State { x: -2.0 + 2.5 * t, y: 0.8 * (3.0 * t).sin(), theta: 2.5 * t - 1.0, v: 0.65 - 0.5 * t }
            })
            .collect();
        let weights = (0..40).map(|i| (std::f64::consts::FRAC_PI_2 * (1.0 - 0.8f64.powi(39 - i))).cos()).collect();
        TrainingSamples { states, weights, off_grid: 0 }
    }

    fn max_rel(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs() / scale))
    }

    #[test]
    fn the_kronecker_solve_equals_the_dense_cholesky_solve() {
        let grid = small_grid();
        let p = KdmrlParams::default();
        let kernel = KroneckerKernel::new(&grid, p.sigma_reward);
        let fast = solve(&grid, &kernel, &samples(), &p);
        let dense = solve_dense(&grid, &samples(), &p).unwrap();
        assert!(max_rel(&fast.alpha, &dense.alpha) < 1e-9, "α differs by {}", max_rel(&fast.alpha, &dense.alpha));
        assert!(max_rel(&fast.reward, &dense.reward) < 1e-9);
    }

    #[test]
    fn the_solution_zeroes_the_objective_gradient_in_the_derived_order() {
        // (λ K_U + β I) α = K_U b, checked with K_U applied through its factors.
        let grid = small_grid();
        let p = KdmrlParams::default();
        let kernel = KroneckerKernel::new(&grid, p.sigma_reward);
        let s = samples();
        let sol = solve(&grid, &kernel, &s, &p);
        let b = density(&grid, &s, p.sigma_density, p.z);
        let ka = kernel.apply_spectral(&sol.alpha, |mu| mu);
        let kb = kernel.apply_spectral(&b, |mu| mu);
        let lhs: Vec<f64> = (0..grid.len()).map(|i| p.lambda * ka[i] + p.beta * sol.alpha[i]).collect();
        assert!(max_rel(&lhs, &kb) < 1e-10, "residual {}", max_rel(&lhs, &kb));
        // The printed order (β K_U + λ I) is a different vector.
        let printed = kernel.apply_spectral(&b, |mu| mu / (p.beta * mu + p.lambda));
        assert!(max_rel(&printed, &sol.alpha) > 0.1);
    }

    #[test]
    fn learned_rewards_round_trip_through_a_file_and_bad_files_are_refused() {
        let set = crate::expert::demonstration_set(4, 1);
        let learned = learn(&set, &StateGrid::paper(), &KdmrlParams::default()).unwrap();
        assert_eq!(
            learned.samples[0] + learned.off_grid[0],
            set.demonstrations.iter().filter(|d| d.gaze == 0).map(|d| d.states.len()).sum::<usize>()
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.json");
        learned.save(&path).unwrap();
        let back = LearnedReward::load(&path).unwrap();
        assert_eq!(
            (back.grid == learned.grid, back.samples, back.source == learned.source),
            (true, learned.samples, true)
        );
        let worst = back
            .reward
            .iter()
            .flatten()
            .zip(learned.reward.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // serde_json parses floats to within a few ulps (no `float_roundtrip`).
        assert!(worst < 1e-12, "{worst}");
        let mut text: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        text["format"] = 7.into();
        std::fs::write(&path, text.to_string()).unwrap();
        assert!(matches!(LearnedReward::load(&path), Err(RewardFileError::WrongFormat { found: 7 })));
        text["format"] = 1.into();
        text["reward"][0] = serde_json::json!([1.0]);
        std::fs::write(&path, text.to_string()).unwrap();
        assert!(matches!(LearnedReward::load(&path), Err(RewardFileError::Inconsistent(_))));
        assert!(matches!(LearnedReward::load(&dir.path().join("missing.json")), Err(RewardFileError::Io { .. })));
    }

    #[test]
    fn the_heading_kernel_is_positive_definite() {
        let kernel = KroneckerKernel::new(&StateGrid::paper(), 1.0);
        assert!(kernel.smallest_eigenvalue() > 0.0);
        // A plain wrapped-angle RBF on 8 headings is not: one eigenvalue is negative.
        let axis = Axis::headings(8);
        let wrapped = DMatrix::from_fn(8, 8, |i, j| {
            let d = crate::grid::wrap(axis.values[i] - axis.values[j]);
            (-d * d / 2.0).exp()
        });
        assert!(SymmetricEigen::new(wrapped).eigenvalues.min() < 0.0);
    }

    #[test]
    fn the_density_integrates_to_the_weights_over_z() {
        // On a fine, wide grid the KDE sums (times the cell volume) to Σg / Z.
        let grid = StateGrid {
            axes: [
                Axis::linear(-6.0, 0.1, 121),
                Axis::linear(-4.0, 0.1, 81),
                Axis::headings(32),
                Axis::linear(-2.0, 0.1, 45),
            ],
        };
        let s = TrainingSamples {
            states: vec![State { x: 0.0, y: 0.3, theta: 1.0, v: 0.4 }],
            weights: vec![0.7],
            off_grid: 0,
        };
        let b = density(&grid, &s, 0.5, 200.0);
        let cell = 0.1 * 0.1 * (2.0 * std::f64::consts::PI / 32.0) * 0.1;
        let total: f64 = b.iter().sum::<f64>() * cell;
        assert!((total - 0.7 / 200.0).abs() < 1e-6, "{total}");
    }
}
