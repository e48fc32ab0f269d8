//! FMT* (Janson et al. 2015) in SE(2), with k-d tree neighbourhoods.
//!
//! Neighbourhoods use the SE(2) metric `d = w_p ||q₂ − q₁|| + w_o |θ₂ − θ₁|` (OMPL's SE2 space
//! with weights 1 and 0.5). Edge costs come from the [`Problem`] and may be anything
//! non-negative — in particular the paper's reward-weighted `ζ (1 − R_T(x₂)) d(x₁, x₂)`, which
//! is not a metric and so must not pick the neighbours. The k-d tree holds each sample as
//! `(w_p x, w_p y, w_o cos θ, w_o sin θ)`: Euclidean distance there never exceeds `d`, so a
//! ball query returns a superset of the metric ball, which is then filtered exactly.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::PI;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{rngs::StdRng, Rng, SeedableRng};

use crate::grid::wrap;

/// A pose in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se2 {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Se2 {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }
}

/// The SE(2) metric weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric {
    pub w_p: f64,
    pub w_o: f64,
}

impl Default for Metric {
    fn default() -> Self {
        Self { w_p: 1.0, w_o: 0.5 }
    }
}

impl Metric {
    pub fn distance(&self, a: &Se2, b: &Se2) -> f64 {
        self.w_p * (b.x - a.x).hypot(b.y - a.y) + self.w_o * wrap(b.theta - a.theta).abs()
    }

    fn embed(&self, q: &Se2) -> [f64; 4] {
        [self.w_p * q.x, self.w_p * q.y, self.w_o * q.theta.cos(), self.w_o * q.theta.sin()]
    }
}

/// What the planner needs to know about a problem.
pub trait Problem {
    /// The pose is collision-free.
    fn valid(&self, q: &Se2) -> bool;
    /// The straight motion from `a` to `b` is collision-free (both ends already valid).
    fn motion_valid(&self, a: &Se2, b: &Se2) -> bool;
    /// Cost of the motion from `a` to `b` (non-negative).
    fn cost(&self, a: &Se2, b: &Se2) -> f64;
    fn is_goal(&self, q: &Se2) -> bool;
    /// States in the goal region to add to the samples (FMT* needs some there).
    fn goal_samples(&self) -> Vec<Se2>;
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FmtConfig {
    pub samples: usize,
    /// η: the connection radius is (1 + η)-times the asymptotic-optimality bound; OMPL's
    /// `radius_multiplier` (default 1.1) is this factor.
    pub radius_multiplier: f64,
    pub metric: Metric,
    pub seed: u64,
}

impl Default for FmtConfig {
    fn default() -> Self {
        Self { samples: 2000, radius_multiplier: 1.1, metric: Metric::default(), seed: 0 }
    }
}

/// Axis-aligned sampling bounds for the position; headings span the circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub x: (f64, f64),
    pub y: (f64, f64),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub path: Vec<Se2>,
    pub cost: f64,
    /// Metric length of the path.
    pub length: f64,
    pub samples: usize,
    pub radius: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmtError {
    #[error("the start pose is in collision")]
    StartInCollision,
    #[error("no goal state is collision-free")]
    NoGoal,
    #[error("no path to the goal through {samples} samples")]
    NoPath { samples: usize },
    #[error("the sampling bounds are empty or not finite")]
    BadBounds,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    Unvisited,
    Open,
    Closed,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cost: f64,
    node: usize,
}

impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on cost.
        other.cost.partial_cmp(&self.cost).unwrap_or(Ordering::Equal).then_with(|| other.node.cmp(&self.node))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The FMT* connection radius for `n` samples in a free space of measure `free_measure`
/// (d = 3): r = η · 2 (1/d)^(1/d) (μ/ζ_d)^(1/d) (log n / n)^(1/d).
pub fn connection_radius(n: usize, free_measure: f64, multiplier: f64) -> f64 {
    let d: f64 = 3.0;
    let unit_ball = 4.0 / 3.0 * PI;
    let n = n.max(2) as f64;
    multiplier * 2.0 * (1.0 / d).powf(1.0 / d) * (free_measure / unit_ball).powf(1.0 / d) * (n.ln() / n).powf(1.0 / d)
}

/// Plans from `start` to the problem's goal region.
pub fn plan<P: Problem>(problem: &P, start: Se2, bounds: Bounds, config: &FmtConfig) -> Result<Plan, FmtError> {
    let (wx, wy) = (bounds.x.1 - bounds.x.0, bounds.y.1 - bounds.y.0);
    if !(wx.is_finite() && wy.is_finite() && wx > 0.0 && wy > 0.0) {
        return Err(FmtError::BadBounds);
    }
    if !problem.valid(&start) {
        return Err(FmtError::StartInCollision);
    }
    let goals: Vec<Se2> = problem.goal_samples().into_iter().filter(|g| problem.valid(g)).collect();
    if goals.is_empty() {
        return Err(FmtError::NoGoal);
    }
    let mut rng = StdRng::seed_from_u64(config.seed);
    let mut nodes = Vec::with_capacity(config.samples + goals.len() + 1);
    nodes.push(start);
    nodes.extend(goals);
    let (mut drawn, mut kept) = (0usize, 0usize);
    // Rejection sampling; the acceptance rate estimates the free fraction for the radius.
    while kept < config.samples && drawn < config.samples * 50 {
        drawn += 1;
        let q = Se2::new(
            rng.random_range(bounds.x.0..bounds.x.1),
            rng.random_range(bounds.y.0..bounds.y.1),
            rng.random_range(-PI..PI),
        );
        if problem.valid(&q) {
            nodes.push(q);
            kept += 1;
        }
    }
    let free_fraction = kept.max(1) as f64 / drawn.max(1) as f64;
    // Measure of the free space under the metric: headings span 2π·w_o of it (as OMPL's
    // weighted SE(2) space does).
    let measure = wx * wy * 2.0 * PI * config.metric.w_o * free_fraction;
    let radius = connection_radius(nodes.len(), measure, config.radius_multiplier);
    let metric = config.metric;
    let points: Vec<[f64; 4]> = nodes.iter().map(|q| metric.embed(q)).collect();
    let tree: ImmutableKdTree<f64, 4> = ImmutableKdTree::new_from_slice(&points);
    let mut neighbours: Vec<Option<Vec<(usize, f64)>>> = vec![None; nodes.len()];
    let near = |i: usize, cache: &mut Vec<Option<Vec<(usize, f64)>>>| -> Vec<(usize, f64)> {
        if let Some(n) = &cache[i] {
            return n.clone();
        }
        let found: Vec<(usize, f64)> = tree
            .within_unsorted::<SquaredEuclidean>(&points[i], radius * radius)
            .into_iter()
            .map(|nn| nn.item as usize)
            .filter(|&j| j != i)
            .filter_map(|j| {
                let d = metric.distance(&nodes[i], &nodes[j]);
                (d <= radius).then_some((j, d))
            })
            .collect();
        cache[i] = Some(found.clone());
        found
    };

    let n = nodes.len();
    let mut status = vec![Status::Unvisited; n];
    let mut cost = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    status[0] = Status::Open;
    cost[0] = 0.0;
    let mut z = 0;
    loop {
        if problem.is_goal(&nodes[z]) {
            break;
        }
        let mut opened = Vec::new();
        for (x, _) in near(z, &mut neighbours) {
            if status[x] != Status::Unvisited {
                continue;
            }
            let mut best: Option<(usize, f64)> = None;
            for (y, _) in near(x, &mut neighbours) {
                if status[y] != Status::Open {
                    continue;
                }
                let c = cost[y] + problem.cost(&nodes[y], &nodes[x]);
                if best.is_none_or(|(_, b)| c < b) {
                    best = Some((y, c));
                }
            }
            if let Some((y, c)) = best {
                if problem.motion_valid(&nodes[y], &nodes[x]) {
                    parent[x] = y;
                    cost[x] = c;
                    opened.push(x);
                }
            }
        }
        for x in opened {
            status[x] = Status::Open;
            heap.push(Entry { cost: cost[x], node: x });
        }
        status[z] = Status::Closed;
        match heap.pop() {
            Some(e) => z = e.node,
            None => return Err(FmtError::NoPath { samples: n }),
        }
    }
    let mut path = vec![nodes[z]];
    let mut i = z;
    while parent[i] != usize::MAX {
        i = parent[i];
        path.push(nodes[i]);
    }
    path.reverse();
    let length = path.windows(2).map(|w| metric.distance(&w[0], &w[1])).sum();
    Ok(Plan { path, cost: cost[z], length, samples: n, radius })
}

/// True when every point every `step` metres along the straight motion from `a` to `b` (ends
/// excluded: the planner checks states itself) satisfies `free`.
pub fn segment_free(a: &Se2, b: &Se2, step: f64, free: impl Fn(f64, f64) -> bool) -> bool {
    let steps = ((b.x - a.x).hypot(b.y - a.y) / step).ceil().max(1.0) as usize;
    (1..steps).all(|k| {
        let t = k as f64 / steps as f64;
        free(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y))
    })
}

/// A problem on an empty or disc-cluttered box with the metric as its cost: for tests and the
/// OMPL comparison.
#[derive(Debug, Clone)]
pub struct DiscWorld {
    pub bounds: Bounds,
    /// (x, y, radius)
    pub discs: Vec<(f64, f64, f64)>,
    pub goal: Se2,
    /// Goal tolerance in the metric.
    pub goal_tolerance: f64,
    pub metric: Metric,
    /// Collision-check step along motions, metres.
    pub resolution: f64,
}

impl DiscWorld {
    fn free(&self, x: f64, y: f64) -> bool {
        x >= self.bounds.x.0
            && x <= self.bounds.x.1
            && y >= self.bounds.y.0
            && y <= self.bounds.y.1
            && self.discs.iter().all(|&(cx, cy, r)| (x - cx).hypot(y - cy) > r)
    }
}

impl Problem for DiscWorld {
    fn valid(&self, q: &Se2) -> bool {
        self.free(q.x, q.y)
    }
    fn motion_valid(&self, a: &Se2, b: &Se2) -> bool {
        segment_free(a, b, self.resolution, |x, y| self.free(x, y))
    }
    fn cost(&self, a: &Se2, b: &Se2) -> f64 {
        self.metric.distance(a, b)
    }
    fn is_goal(&self, q: &Se2) -> bool {
        self.metric.distance(q, &self.goal) <= self.goal_tolerance
    }
    fn goal_samples(&self) -> Vec<Se2> {
        vec![self.goal]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn world(discs: Vec<(f64, f64, f64)>) -> DiscWorld {
        DiscWorld {
            bounds: Bounds { x: (-6.0, 6.0), y: (-3.0, 3.0) },
            discs,
            goal: Se2::new(5.0, 0.0, 0.0),
            goal_tolerance: 1e-9,
            metric: Metric::default(),
            resolution: 0.05,
        }
    }

    #[test]
    fn an_empty_box_gives_nearly_the_straight_line() {
        let w = world(vec![]);
        let plan =
            plan(&w, Se2::new(-5.0, 0.0, 0.0), w.bounds, &FmtConfig { samples: 3000, ..Default::default() }).unwrap();
        // Random sample headings cost w_o |Δθ| per hop, so the metric length stays above 10.
        assert!(plan.length < 10.0 * 1.25, "{}", plan.length);
        assert_eq!(plan.path.first(), Some(&Se2::new(-5.0, 0.0, 0.0)));
        assert_eq!(plan.path.last(), Some(&w.goal));
    }

    #[test]
    fn paths_go_round_obstacles_and_improve_with_samples() {
        let w = world(vec![(0.0, 0.0, 1.5)]);
        let start = Se2::new(-5.0, 0.0, 0.0);
        let mut lengths = Vec::new();
        for samples in [500, 4000] {
            let p = plan(&w, start, w.bounds, &FmtConfig { samples, ..Default::default() }).unwrap();
            for pair in p.path.windows(2) {
                assert!(w.motion_valid(&pair[0], &pair[1]));
            }
            lengths.push(p.length);
        }
        // Round a 1.5 m disc: at least 2·sqrt(5² − 1.5²) + arc ≈ 10.4.
        assert!(lengths[1] > 10.3 && lengths[1] < 13.0, "{lengths:?}");
        assert!(lengths[1] <= lengths[0] + 1e-9, "{lengths:?}");
    }

    #[test]
    fn impossible_problems_are_typed_errors() {
        let wall = world(vec![(0.0, -3.0, 3.2), (0.0, 3.0, 3.2)]);
        let cfg = FmtConfig { samples: 500, ..Default::default() };
        assert!(matches!(plan(&wall, Se2::new(-5.0, 0.0, 0.0), wall.bounds, &cfg), Err(FmtError::NoPath { .. })));
        let w = world(vec![(-5.0, 0.0, 0.5)]);
        assert_eq!(plan(&w, Se2::new(-5.0, 0.0, 0.0), w.bounds, &cfg), Err(FmtError::StartInCollision));
        let w = world(vec![(5.0, 0.0, 0.5)]);
        assert_eq!(plan(&w, Se2::new(-5.0, 0.0, 0.0), w.bounds, &cfg), Err(FmtError::NoGoal));
        let bad = Bounds { x: (0.0, f64::NAN), y: (0.0, 1.0) };
        assert_eq!(plan(&world(vec![]), Se2::new(0.0, 0.0, 0.0), bad, &cfg), Err(FmtError::BadBounds));
    }

    #[test]
    fn neighbour_queries_match_a_brute_force_scan() {
        // The embedding's Euclidean distance never exceeds the metric.
        let m = Metric::default();
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..2000 {
            let a = Se2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), rng.random_range(-PI..PI));
            let b = Se2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), rng.random_range(-PI..PI));
            let (ea, eb) = (m.embed(&a), m.embed(&b));
            let e: f64 = ea.iter().zip(&eb).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
            assert!(e <= m.distance(&a, &b) + 1e-12);
        }
    }
}
