//! Grid path planning on the occupancy map: a clearance field (distance to the nearest
//! non-free cell), A* over cells where a robot disc fits, line-of-sight shortcutting, and
//! reachability queries (the search's "closest reachable point of an area").

use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

use crate::{Cell, OccupancyGrid};

/// Why no path was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(
        "start ({0:.2}, {1:.2}) is not reachable ground (in a wall, outside the map, or too close to an obstacle)"
    )]
    StartBlocked(f64, f64),
    #[error("goal ({0:.2}, {1:.2}) is not reachable ground")]
    GoalBlocked(f64, f64),
    #[error("no path from start to goal")]
    NoPath,
}

/// A planner for a disc-shaped robot on one grid.
#[derive(Debug, Clone)]
pub struct GridPlanner<'a> {
    grid: &'a OccupancyGrid,
    /// Metres from each cell centre to the nearest non-free cell.
    clearance: Vec<f64>,
    radius: f64,
    /// Metres from each cell centre to the nearest person's surface ([`Self::with_people`]);
    /// empty without people.
    people: Vec<f64>,
}

/// Closest the robot's centre comes to a person's surface when it passes them: its own radius
/// and a hand's breadth (the walls keep the planning radius; people get less, and slowness).
pub const PASS_CLEARANCE_M: f64 = crate::ROBOT_RADIUS_M + 0.05;
/// Within this of a person's surface a path costs more (people prefer a robot that keeps its
/// distance), up to [`COMFORT_PENALTY`] times the length at [`PASS_CLEARANCE_M`].
pub const COMFORT_M: f64 = 1.2;
pub const COMFORT_PENALTY: f64 = 2.0;
/// Cost factor of cells nearer a person than [`PASS_CLEARANCE_M`]: the robot can only go there
/// after asking the person to make way, so a path does so only where no other way is short.
pub const MAKE_WAY_COST: f64 = 25.0;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    idx: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.partial_cmp(&self.f).unwrap_or(Ordering::Equal)
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

const NEIGHBOURS: [(i64, i64, f64); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f64::consts::SQRT_2),
    (1, -1, std::f64::consts::SQRT_2),
    (-1, 1, std::f64::consts::SQRT_2),
    (-1, -1, std::f64::consts::SQRT_2),
];

impl<'a> GridPlanner<'a> {
    /// Prepares a planner for a robot of `radius` metres.
    pub fn new(grid: &'a OccupancyGrid, radius: f64) -> Self {
        Self { grid, clearance: clearance_field(grid), radius, people: Vec::new() }
    }

    /// The same planner with people standing at `people` (centres, metres; discs of
    /// `person_radius`). People are not walls: a path keeps its distance where there is room,
    /// passes them at [`PASS_CLEARANCE_M`] where there is not, and where even that does not fit
    /// it goes through at [`MAKE_WAY_COST`] (the robot asks them to make way, see
    /// [`Self::make_way_point`]). Path lengths ([`Self::distances_from`]) are metres as if they
    /// had stepped aside, so no person makes a place unreachable.
    pub fn with_people(mut self, people: &[(f64, f64)], person_radius: f64) -> Self {
        let (w, h) = (self.grid.width(), self.grid.height());
        let mut d = vec![f64::INFINITY; w * h];
        let reach = COMFORT_M + person_radius + self.grid.resolution();
        let (ox, oy) = self.grid.origin();
        let res = self.grid.resolution();
        let cell_range = |lo: f64, hi: f64, o: f64, n: usize| {
            let a = ((lo - o) / res).floor().max(0.0) as usize;
            let b = (((hi - o) / res).floor().max(0.0) as usize).min(n.saturating_sub(1));
            (a, b)
        };
        for &(px, py) in people.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
            let (x0, x1) = cell_range(px - reach, px + reach, ox, w);
            let (y0, y1) = cell_range(py - reach, py + reach, oy, h);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    let (x, y) = self.grid.centre_of(cx, cy);
                    let i = cy * w + cx;
                    d[i] = d[i].min(((x - px).hypot(y - py) - person_radius).max(0.0));
                }
            }
        }
        self.people = d;
        self
    }

    /// Metres from `(x, y)` to the nearest person's surface (infinite without people).
    pub fn person_clearance_at(&self, x: f64, y: f64) -> f64 {
        match (self.people.is_empty(), self.grid.cell_of(x, y)) {
            (false, Some((cx, cy))) => self.people[cy * self.grid.width() + cx],
            _ => f64::INFINITY,
        }
    }

    /// The first point of `path` where the robot would come nearer a person than
    /// [`PASS_CLEARANCE_M`]: where it must stop and ask them to make way. A path that starts
    /// that near someone (the robot is there already: it asked) counts only once it has left
    /// them.
    pub fn make_way_point(&self, path: &[(f64, f64)]) -> Option<(f64, f64)> {
        let mut leaving = path.first().is_some_and(|p| self.person_clearance_at(p.0, p.1) < PASS_CLEARANCE_M);
        for w in path.windows(2) {
            for p in self.along(w[0], w[1]) {
                let near = self.person_clearance_at(p.0, p.1) < PASS_CLEARANCE_M;
                if near && !leaving {
                    return Some(p);
                }
                leaving &= near;
            }
        }
        None
    }

    /// Points along the segment from `a` to `b`, half a cell apart, both ends included.
    fn along(&self, a: (f64, f64), b: (f64, f64)) -> impl Iterator<Item = (f64, f64)> {
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / (self.grid.resolution() / 2.0)).ceil().max(1.0) as usize;
        (0..=n).map(move |k| {
            let t = k as f64 / n as f64;
            (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t)
        })
    }

    /// Cost factor of a cell for its nearness to people.
    fn people_penalty(&self, idx: usize) -> f64 {
        let Some(&d) = self.people.get(idx) else { return 1.0 };
        if d < PASS_CLEARANCE_M {
            MAKE_WAY_COST
        } else if d < COMFORT_M {
            1.0 + (COMFORT_PENALTY - 1.0) * (COMFORT_M - d) / (COMFORT_M - PASS_CLEARANCE_M)
        } else {
            1.0
        }
    }

    pub fn grid(&self) -> &OccupancyGrid {
        self.grid
    }

    /// Distance from `(x, y)` to the nearest obstacle, metres (0 outside the map).
    pub fn clearance_at(&self, x: f64, y: f64) -> f64 {
        self.grid.cell_of(x, y).map(|(cx, cy)| self.clearance[cy * self.grid.width() + cx]).unwrap_or(0.0)
    }

    fn traversable(&self, idx: usize) -> bool {
        self.clearance[idx] > self.radius
    }

    /// True where the robot may stop: the disc fits, and no nearer a person than
    /// [`PASS_CLEARANCE_M`].
    fn standable(&self, idx: usize) -> bool {
        self.traversable(idx) && self.people.get(idx).is_none_or(|&d| d >= PASS_CLEARANCE_M)
    }

    /// [`Self::fits`] for the cell with row-major index `idx` (bottom row first).
    pub fn fits_cell(&self, idx: usize) -> bool {
        idx < self.clearance.len() && self.standable(idx)
    }

    /// True when the robot disc fits at `(x, y)` (and leaves people their room).
    pub fn fits(&self, x: f64, y: f64) -> bool {
        self.grid.cell_of(x, y).is_some_and(|(cx, cy)| self.standable(cy * self.grid.width() + cx))
    }

    /// The cell centre nearest to `(x, y)` (breadth-first) where the robot may stop, if any.
    pub fn nearest_free(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let w = self.grid.width();
        let (cx, cy) = self.grid.cell_of(x, y)?;
        let mut seen = vec![false; self.clearance.len()];
        let mut queue = VecDeque::from([cy * w + cx]);
        seen[cy * w + cx] = true;
        while let Some(i) = queue.pop_front() {
            if self.standable(i) {
                return Some(self.grid.centre_of(i % w, i / w));
            }
            for (nx, ny, _) in self.neighbours(i) {
                let j = ny * w + nx;
                if !seen[j] {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
        None
    }

    fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        let (w, h) = (self.grid.width() as i64, self.grid.height() as i64);
        let (x, y) = ((i as i64) % w, (i as i64) / w);
        NEIGHBOURS.iter().filter_map(move |&(dx, dy, c)| {
            let (nx, ny) = (x + dx, y + dy);
            (nx >= 0 && ny >= 0 && nx < w && ny < h).then_some((nx as usize, ny as usize, c))
        })
    }

    /// Path lengths (metres, along the grid) from `start` to every cell; `f64::INFINITY` where
    /// unreachable. Used to find the closest reachable point of each area.
    pub fn distances_from(&self, start: (f64, f64)) -> Result<Vec<f64>, PlanError> {
        let s = self.start_index(start)?;
        let res = self.grid.resolution();
        let mut dist = vec![f64::INFINITY; self.clearance.len()];
        let mut heap = BinaryHeap::from([Open { f: 0.0, idx: s }]);
        dist[s] = 0.0;
        while let Some(Open { f, idx }) = heap.pop() {
            if f > dist[idx] {
                continue;
            }
            for (nx, ny, c) in self.neighbours(idx) {
                let j = ny * self.grid.width() + nx;
                if !self.traversable(j) {
                    continue;
                }
                let nd = f + c * res;
                if nd < dist[j] {
                    dist[j] = nd;
                    heap.push(Open { f: nd, idx: j });
                }
            }
        }
        Ok(dist)
    }

    fn start_index(&self, (x, y): (f64, f64)) -> Result<usize, PlanError> {
        let w = self.grid.width();
        match self.grid.cell_of(x, y) {
            Some((cx, cy)) if self.traversable(cy * w + cx) => Ok(cy * w + cx),
            // A robot that brushed a wall may sit slightly inside the inflation: start from the
            // nearest free cell within half a metre instead of refusing.
            Some(_) => self
                .nearest_free(x, y)
                .filter(|(fx, fy)| (fx - x).hypot(fy - y) < 0.5)
                .and_then(|(fx, fy)| self.grid.cell_of(fx, fy))
                .map(|(cx, cy)| cy * w + cx)
                .ok_or(PlanError::StartBlocked(x, y)),
            None => Err(PlanError::StartBlocked(x, y)),
        }
    }

    /// A* from `start` to `goal`; returns waypoints (world metres) after line-of-sight
    /// shortcutting, first = start, last = goal. Cells near obstacles cost a little more, so
    /// paths keep off walls where there is room.
    pub fn plan(&self, start: (f64, f64), goal: (f64, f64)) -> Result<Vec<(f64, f64)>, PlanError> {
        let w = self.grid.width();
        let s = self.start_index(start)?;
        let g = match self.grid.cell_of(goal.0, goal.1) {
            Some((cx, cy)) if self.standable(cy * w + cx) => cy * w + cx,
            _ => return Err(PlanError::GoalBlocked(goal.0, goal.1)),
        };
        let res = self.grid.resolution();
        let (gx, gy) = ((g % w) as f64, (g / w) as f64);
        let h = |i: usize| ((i % w) as f64 - gx).hypot((i / w) as f64 - gy) * res;
        let mut cost = vec![f64::INFINITY; self.clearance.len()];
        let mut parent = vec![usize::MAX; self.clearance.len()];
        let mut heap = BinaryHeap::from([Open { f: h(s), idx: s }]);
        cost[s] = 0.0;
        while let Some(Open { idx, f }) = heap.pop() {
            if idx == g {
                break;
            }
            if f - h(idx) > cost[idx] + 1e-9 {
                continue;
            }
            for (nx, ny, c) in self.neighbours(idx) {
                let j = ny * w + nx;
                if !self.traversable(j) {
                    continue;
                }
                // Up to +50 % cost within 0.5 m of the inflated obstacle boundary.
                let margin = (self.clearance[j] - self.radius).max(0.0);
                let penalty = (1.0 + 0.5 * (1.0 - (margin / 0.5).min(1.0))) * self.people_penalty(j);
                let nc = cost[idx] + c * res * penalty;
                if nc < cost[j] {
                    cost[j] = nc;
                    parent[j] = idx;
                    heap.push(Open { f: nc + h(j), idx: j });
                }
            }
        }
        if !cost[g].is_finite() {
            return Err(PlanError::NoPath);
        }
        let mut cells = vec![g];
        while let Some(&last) = cells.last() {
            if last == s {
                break;
            }
            cells.push(parent[last]);
        }
        cells.reverse();
        let mut pts: Vec<(f64, f64)> = cells.iter().map(|&i| self.grid.centre_of(i % w, i / w)).collect();
        pts[0] = start;
        if let Some(last) = pts.last_mut() {
            *last = goal;
        }
        Ok(self.shortcut(&pts))
    }

    /// True when the robot disc fits everywhere along the segment (people aside).
    pub fn segment_fits(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        self.along(a, b).all(|p| self.fits(p.0, p.1))
    }

    /// A shortcut must fit and must not take the robot nearer people than the path it replaces
    /// is allowed to (only the grid path itself may go through a make-way cell).
    fn shortcut_fits(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        if !self.segment_fits(a, b) {
            return false;
        }
        if self.people.is_empty() {
            return true;
        }
        let floor = self.person_clearance_at(a.0, a.1).min(self.person_clearance_at(b.0, b.1)).min(COMFORT_M);
        self.along(a, b).all(|p| self.person_clearance_at(p.0, p.1) >= floor - 1e-9)
    }

    fn shortcut(&self, pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
        let Some(&first) = pts.first() else {
            return Vec::new();
        };
        let mut out = vec![first];
        let mut i = 0;
        while i + 1 < pts.len() {
            // Furthest point visible from pts[i] (bounded look-ahead keeps this linear-ish).
            let mut j = (i + 1).max((i + 400).min(pts.len() - 1));
            while j > i + 1 && !self.shortcut_fits(pts[i], pts[j]) {
                j -= 1;
            }
            out.push(pts[j]);
            i = j;
        }
        out
    }
}

/// Length of a polyline, metres.
pub fn path_length(path: &[(f64, f64)]) -> f64 {
    path.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).sum()
}

/// Chamfer (3-4) distance transform: metres from each cell to the nearest non-free cell.
fn clearance_field(grid: &OccupancyGrid) -> Vec<f64> {
    let (w, h) = (grid.width(), grid.height());
    let big = f64::MAX / 4.0;
    let mut d: Vec<f64> = (0..w * h).map(|i| if grid.cell(i % w, i / w) == Cell::Free { big } else { 0.0 }).collect();
    // Outside the map counts as an obstacle.
    for y in 0..h {
        for x in 0..w {
            if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                let i = y * w + x;
                d[i] = d[i].min(1.0);
            }
        }
    }
    let (a, b) = (1.0, std::f64::consts::SQRT_2);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let mut v = d[i];
            if x > 0 {
                v = v.min(d[i - 1] + a);
            }
            if y > 0 {
                v = v.min(d[i - w] + a);
                if x > 0 {
                    v = v.min(d[i - w - 1] + b);
                }
                if x + 1 < w {
                    v = v.min(d[i - w + 1] + b);
                }
            }
            d[i] = v;
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let i = y * w + x;
            let mut v = d[i];
            if x + 1 < w {
                v = v.min(d[i + 1] + a);
            }
            if y + 1 < h {
                v = v.min(d[i + w] + a);
                if x + 1 < w {
                    v = v.min(d[i + w + 1] + b);
                }
                if x > 0 {
                    v = v.min(d[i + w - 1] + b);
                }
            }
            d[i] = v;
        }
    }
    // Cell-centre to obstacle-cell-edge: subtract half a cell.
    let res = grid.resolution();
    d.into_iter().map(|v| ((v - 0.5) * res).max(0.0)).collect()
}
