//! Benchmarks of the solver and the planner, written out so that the Python references in
//! `bench/approach/` can solve the same problems and compare (`bench/approach/run.sh`).

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use serde_json::json;

use crate::demo::{training_samples, DemoSet, TrainingSamples};
use crate::exec::{choose_goal, ApproachConfig, ApproachProblem};
use crate::fmt::{plan, Bounds, DiscWorld, FmtConfig, Metric, Problem, Se2};
use crate::grid::StateGrid;
use crate::kdmrl::{solve, KdmrlParams, KroneckerKernel};
use crate::reward::{ApproachReward, W_R};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Every demonstration state of both gaze values as one problem (~700 states, like the
/// paper's ~720).
pub fn all_samples(set: &DemoSet, grid: &StateGrid, delta: f64) -> TrainingSamples {
    let mut all = TrainingSamples { states: Vec::new(), weights: Vec::new(), off_grid: 0 };
    for gaze in 0..2 {
        if let Ok(s) = training_samples(set, grid, gaze, delta) {
            all.states.extend(s.states);
            all.weights.extend(s.weights);
            all.off_grid += s.off_grid;
        }
    }
    all
}

#[derive(Debug, Clone, Serialize)]
pub struct KdmrlTiming {
    pub inducing_points: usize,
    pub samples: usize,
    /// Median of `repeats` full solves (eigendecompositions, K_D g, both spectral applies).
    pub solve_ms: f64,
    /// Median with the eigendecompositions cached (the service reuses them).
    pub solve_cached_ms: f64,
    pub repeats: usize,
}

/// Times the Kronecker solve and writes the problem (`kdmrl_problem.json`) and α
/// (`kdmrl_alpha.f64`, little-endian) for the reference.
pub fn kdmrl(set: &DemoSet, out: &Path, repeats: usize) -> std::io::Result<KdmrlTiming> {
    let grid = StateGrid::paper();
    let p = KdmrlParams::default();
    let samples = all_samples(set, &grid, p.delta);
    let mut full = Vec::new();
    let mut cached = Vec::new();
    let mut alpha = Vec::new();
    let kernel = KroneckerKernel::new(&grid, p.sigma_reward);
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let k = KroneckerKernel::new(&grid, p.sigma_reward);
        let s = solve(&grid, &k, &samples, &p);
        full.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        let s2 = solve(&grid, &kernel, &samples, &p);
        cached.push(t.elapsed().as_secs_f64() * 1e3);
        debug_assert_eq!(s.alpha.len(), s2.alpha.len());
        alpha = s.alpha;
    }
    let problem = json!({
        "grid": grid.axes.iter().map(|a| json!({"values": a.values, "periodic": a.periodic, "scale": a.scale})).collect::<Vec<_>>(),
        "params": p,
        "states": samples.states.iter().map(|s| s.as_array()).collect::<Vec<_>>(),
        "weights": samples.weights,
    });
    std::fs::write(out.join("kdmrl_problem.json"), problem.to_string())?;
    let bytes: Vec<u8> = alpha.iter().flat_map(|a| a.to_le_bytes()).collect();
    std::fs::write(out.join("kdmrl_alpha.f64"), bytes)?;
    Ok(KdmrlTiming {
        inducing_points: grid.len(),
        samples: samples.states.len(),
        solve_ms: median(full),
        solve_cached_ms: median(cached),
        repeats: repeats.max(1),
    })
}

/// The planner comparison problem: the paper grid's box with three discs, start and goal 10 m
/// apart.
pub fn disc_world() -> DiscWorld {
    DiscWorld {
        bounds: Bounds { x: (-6.0, 6.0), y: (-3.0, 3.0) },
        discs: vec![(-2.0, 0.5, 1.0), (1.5, -0.8, 1.0), (3.5, 1.8, 0.7)],
        goal: Se2::new(5.0, 0.0, 0.0),
        goal_tolerance: 0.05,
        metric: Metric::default(),
        resolution: 0.05,
    }
}

pub const START: Se2 = Se2::new(-5.0, 0.0, 0.0);

#[derive(Debug, Clone, Serialize)]
pub struct FmtRow {
    pub samples: usize,
    /// Median over seeds, milliseconds.
    pub time_ms: f64,
    pub mean_length: f64,
    pub solved: usize,
    pub seeds: usize,
}

/// FMT* on the path-length objective over `seeds` seeds per sample count.
pub fn fmt_path_length(sample_counts: &[usize], seeds: u64) -> Vec<FmtRow> {
    let w = disc_world();
    sample_counts
        .iter()
        .map(|&n| {
            let mut times = Vec::new();
            let mut lengths = Vec::new();
            for seed in 0..seeds {
                let cfg = FmtConfig { samples: n, seed, ..FmtConfig::default() };
                let t = Instant::now();
                let r = plan(&w, START, w.bounds, &cfg);
                times.push(t.elapsed().as_secs_f64() * 1e3);
                if let Ok(p) = r {
                    lengths.push(p.length);
                }
            }
            FmtRow {
                samples: n,
                time_ms: median(times),
                mean_length: lengths.iter().sum::<f64>() / lengths.len().max(1) as f64,
                solved: lengths.len(),
                seeds: seeds as usize,
            }
        })
        .collect()
}

#[derive(Debug, Clone, Serialize)]
pub struct RewardRow {
    pub samples: usize,
    pub time_ms: f64,
    /// Mean over seeds of the path's c_m cost.
    pub mean_cost: f64,
    pub mean_length: f64,
    pub solved: usize,
}

/// FMT* on the paper's reward-weighted cost (the hybrid reward without advice: the learned
/// one, person not looking) from 5 m behind-left of the person.
pub fn fmt_paper_cost(reward: &ApproachReward, sample_counts: &[usize], seeds: u64) -> Vec<RewardRow> {
    let config = ApproachConfig::default();
    let person = socrates_proto::Pose2D::new(0.0, 0.0, 0.0);
    let start = Se2::new(-4.0, 2.5, -0.6);
    sample_counts
        .iter()
        .map(|&n| {
            let (mut times, mut costs, mut lengths) = (Vec::new(), Vec::new(), Vec::new());
            for seed in 0..seeds {
                let mut problem = ApproachProblem {
                    person,
                    goal: None,
                    reward: Some(reward),
                    free: |_, _| true,
                    config,
                    metric: Metric::default(),
                };
                problem.goal = choose_goal(reward, &start, |q| problem.valid(q), &config);
                let cfg = FmtConfig { samples: n, seed, ..FmtConfig::default() };
                let bounds = Bounds { x: (-5.5, 1.5), y: (-1.5, 4.0) };
                let t = Instant::now();
                let r = plan(&problem, start, bounds, &cfg);
                times.push(t.elapsed().as_secs_f64() * 1e3);
                if let Ok(p) = r {
                    costs.push(p.cost);
                    lengths.push(p.length);
                }
            }
            let k = costs.len().max(1) as f64;
            RewardRow {
                samples: n,
                time_ms: median(times),
                mean_cost: costs.iter().sum::<f64>() / k,
                mean_length: lengths.iter().sum::<f64>() / k,
                solved: costs.len(),
            }
        })
        .collect()
}

/// Writes `fmt_problem.json` for the OMPL reference.
pub fn write_fmt_problem(out: &Path, sample_counts: &[usize], seeds: u64) -> std::io::Result<()> {
    let w = disc_world();
    let problem = json!({
        "bounds": {"x": [w.bounds.x.0, w.bounds.x.1], "y": [w.bounds.y.0, w.bounds.y.1]},
        "discs": w.discs,
        "start": [START.x, START.y, START.theta],
        "goal": [w.goal.x, w.goal.y, w.goal.theta],
        "goal_tolerance": w.goal_tolerance,
        "resolution_m": w.resolution,
        "radius_multiplier": FmtConfig::default().radius_multiplier,
        "samples": sample_counts,
        "seeds": seeds,
    });
    std::fs::write(out.join("fmt_problem.json"), problem.to_string())
}

/// The learned reward for the person not looking, scaled, as the planner sees it.
pub fn learned_reward(set: &DemoSet) -> Result<ApproachReward, crate::demo::DemoError> {
    let learned = crate::kdmrl::learn(set, &StateGrid::paper(), &KdmrlParams::default())?;
    Ok(ApproachReward::combine(&learned, false, None, W_R))
}
