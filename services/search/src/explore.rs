//! Coverage and frontier-based exploration inside an area (Yamauchi 1998, on a known map).
//!
//! The map is known, so "unknown" here means *not yet looked at*: every camera look marks the
//! free cells its rays cross (within the coverage range and field of view) as seen. The
//! frontier goal is the nearest reachable unseen cell of the area (by path length on the grid),
//! in a connected unseen region big enough to hide a person, and more than t_g from every
//! waypoint already visited (the paper's go(p) rule).

use socrates_map::{AnnotatedMap, Area, GridPlanner};

/// Unseen regions smaller than this (m²) cannot hide a person worth a detour.
pub const MIN_REGION_M2: f64 = 0.5;

/// Which cells of the map have been looked at.
#[derive(Debug, Clone)]
pub struct Coverage {
    seen: Vec<bool>,
    width: usize,
}

impl Coverage {
    pub fn new(map: &AnnotatedMap) -> Self {
        Self { seen: vec![false; map.grid.width() * map.grid.height()], width: map.grid.width() }
    }

    /// Marks what a camera at `(x, y)` facing `heading` sees: rays every half degree across
    /// `hfov` up to `range` or the first wall.
    pub fn look(&mut self, map: &AnnotatedMap, (x, y): (f64, f64), heading: f64, hfov: f64, range: f64) {
        let res = map.grid.resolution();
        let rays = ((hfov.to_degrees() * 2.0).ceil() as usize).max(1);
        for i in 0..=rays {
            let a = heading - hfov / 2.0 + hfov * i as f64 / rays as f64;
            let d = map.grid.ray_cast(x, y, a, range);
            let steps = (d / (res * 0.5)).ceil() as usize;
            for s in 0..=steps {
                let t = (s as f64 * res * 0.5).min(d);
                if let Some((cx, cy)) = map.grid.cell_of(x + t * a.cos(), y + t * a.sin()) {
                    self.seen[cy * self.width + cx] = true;
                }
            }
        }
    }

    /// Forgets what was seen of `area`.
    pub fn forget(&mut self, map: &AnnotatedMap, area: &Area) {
        for (i, seen) in self.seen.iter_mut().enumerate() {
            let (x, y) = map.grid.centre_of(i % self.width, i / self.width);
            if *seen && area.contains(x, y) {
                *seen = false;
            }
        }
    }

    pub fn is_seen(&self, cell: usize) -> bool {
        self.seen.get(cell).copied().unwrap_or(true)
    }
}

/// Reachable cells (finite distance in `reachable`) inside `area`.
/// Only the cells under the area's bounding box are tested (the polygon test on every cell
/// of the map, for every area, was a seventh of the benchmark's time); the order is the map's.
pub fn area_cells(map: &AnnotatedMap, area: &Area, reachable: &[f64]) -> Vec<usize> {
    let (w, h) = (map.grid.width(), map.grid.height());
    let (res, (ox, oy)) = (map.grid.resolution(), map.grid.origin());
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for [x, y] in area.polygons().flatten() {
        (x0, y0, x1, y1) = (x0.min(*x), y0.min(*y), x1.max(*x), y1.max(*y));
    }
    if w == 0 || h == 0 || !(x0 <= x1 && y0 <= y1) {
        return Vec::new();
    }
    // One cell of margin either side: a centre on the box's edge still counts.
    let to_cell =
        |v: f64, o: f64, n: usize, pad: f64| (((v - o) / res).floor() + pad).clamp(0.0, (n - 1) as f64) as usize;
    let (cx0, cx1) = (to_cell(x0, ox, w, -1.0), to_cell(x1, ox, w, 1.0));
    let (cy0, cy1) = (to_cell(y0, oy, h, -1.0), to_cell(y1, oy, h, 1.0));
    let mut cells = Vec::new();
    for cy in cy0..=cy1 {
        for cx in cx0..=cx1 {
            let i = cy * w + cx;
            if reachable.get(i).is_some_and(|d| d.is_finite()) {
                let (x, y) = map.grid.centre_of(cx, cy);
                if area.contains(x, y) {
                    cells.push(i);
                }
            }
        }
    }
    cells
}

/// The closest reachable point of `area` from where `dist` was computed, with its path length.
pub fn closest_point(map: &AnnotatedMap, area: &Area, dist: &[f64]) -> Option<((f64, f64), f64)> {
    let w = map.grid.width();
    area_cells(map, area, dist)
        .into_iter()
        .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        .map(|i| (map.grid.centre_of(i % w, i / w), dist[i]))
}

/// The next frontier goal in `area`, or `None` when the area is exhausted.
pub fn frontier_goal(
    map: &AnnotatedMap,
    area: &Area,
    coverage: &Coverage,
    dist: &[f64],
    history: &[(f64, f64)],
    t_g: f64,
) -> Option<(f64, f64)> {
    let w = map.grid.width();
    let h = map.grid.height();
    let unseen: Vec<usize> = area_cells(map, area, dist).into_iter().filter(|&c| !coverage.is_seen(c)).collect();
    if unseen.is_empty() {
        return None;
    }
    // Connected unseen regions (8-neighbours) and their sizes.
    let mut region = vec![usize::MAX; w * h];
    let mut mask = vec![false; w * h];
    unseen.iter().for_each(|&c| mask[c] = true);
    let mut sizes = Vec::new();
    for &start in &unseen {
        if region[start] != usize::MAX {
            continue;
        }
        let id = sizes.len();
        let mut stack = vec![start];
        region[start] = id;
        let mut n = 0usize;
        while let Some(c) = stack.pop() {
            n += 1;
            let (cx, cy) = ((c % w) as i64, (c / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (cx + dx, cy + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let nc = ny as usize * w + nx as usize;
                    if mask[nc] && region[nc] == usize::MAX {
                        region[nc] = id;
                        stack.push(nc);
                    }
                }
            }
        }
        sizes.push(n);
    }
    let res = map.grid.resolution();
    let min_cells = (MIN_REGION_M2 / (res * res)).ceil() as usize;
    unseen
        .into_iter()
        .filter(|&c| sizes[region[c]] >= min_cells)
        .map(|c| (c, map.grid.centre_of(c % w, c / w)))
        .filter(|(_, p)| visit(*p, history, t_g))
        .min_by(|a, b| dist[a.0].total_cmp(&dist[b.0]))
        .map(|(_, p)| p)
}

/// The paper's go(p): 1 when the nearest past waypoint is farther than `t_g`.
pub fn visit(p: (f64, f64), history: &[(f64, f64)], t_g: f64) -> bool {
    history.iter().map(|h| (h.0 - p.0).hypot(h.1 - p.1)).fold(f64::INFINITY, f64::min) > t_g
}

/// Whether a camera at `from` sees the whole width of a person at `person` (their centre and
/// both shoulders, [`PERSON_HALF_WIDTH_M`] to each side across the line of sight): a person
/// seen along the edge of a desk is half hidden, and a detector misses them more often.
pub fn sees_whole_person(map: &AnnotatedMap, from: (f64, f64), person: (f64, f64)) -> bool {
    if !map.grid.line_of_sight(from, person) {
        return false;
    }
    let (dx, dy) = (person.0 - from.0, person.1 - from.1);
    let d = dx.hypot(dy).max(1e-6);
    let (nx, ny) = (-dy / d * PERSON_HALF_WIDTH_M, dx / d * PERSON_HALF_WIDTH_M);
    [1.0, -1.0].into_iter().all(|side| {
        let to = (person.0 + side * nx, person.1 + side * ny);
        let length = (to.0 - from.0).hypot(to.1 - from.1);
        let angle = (to.1 - from.1).atan2(to.0 - from.0);
        // Furniture or a wall right behind the shoulder does not hide it.
        map.grid.ray_cast(from.0, from.1, angle, length) >= length - SHOULDER_SLACK_M
    })
}

/// Half a person's width, metres.
pub const PERSON_HALF_WIDTH_M: f64 = 0.2;
const SHOULDER_SLACK_M: f64 = 0.15;

/// A viewpoint about `distance` from the person at `person`, on the robot's side: the ideal
/// point on the line from the person towards the robot if it is reachable and sees the
/// person, else the nearest such cell within 1.5 m of it, else (when `anywhere`) the reachable
/// cell between 1.5 m and `distance` from the person that sees them with the shortest path from
/// the robot. Points that see the whole person ([`sees_whole_person`]) come first; one that
/// sees only their centre is taken when there is none. `None` when there is none.
pub fn viewpoint(
    map: &AnnotatedMap,
    planner: &GridPlanner,
    dist: &[f64],
    robot: (f64, f64),
    person: (f64, f64),
    distance: f64,
    anywhere: bool,
) -> Option<(f64, f64)> {
    let (dx, dy) = (robot.0 - person.0, robot.1 - person.1);
    let d = dx.hypot(dy).max(1e-6);
    let ideal = (person.0 + dx / d * distance, person.1 + dy / d * distance);
    let whole = |p: (f64, f64)| sees_whole_person(map, p, person);
    let centre = |p: (f64, f64)| map.grid.line_of_sight(p, person);
    let sights: [&dyn Fn((f64, f64)) -> bool; 2] = [&whole, &centre];
    // Bound before it is returned: the iterator borrows the two closures above.
    #[allow(clippy::let_and_return)]
    let found = sights
        .into_iter()
        .find_map(|sees| viewpoint_where(map, planner, dist, ideal, person, distance, anywhere, sees));
    found
}

/// [`viewpoint`] for one visibility test `sees`.
#[allow(clippy::too_many_arguments)]
fn viewpoint_where(
    map: &AnnotatedMap,
    planner: &GridPlanner,
    dist: &[f64],
    ideal: (f64, f64),
    person: (f64, f64),
    distance: f64,
    anywhere: bool,
    sees: &dyn Fn((f64, f64)) -> bool,
) -> Option<(f64, f64)> {
    let good = |p: (f64, f64)| {
        planner.fits(p.0, p.1)
            && sees(p)
            && map.grid.cell_of(p.0, p.1).is_some_and(|(cx, cy)| dist[cy * map.grid.width() + cx].is_finite())
    };
    if good(ideal) {
        return Some(ideal);
    }
    let res = map.grid.resolution();
    let r = (1.5 / res).ceil() as i64;
    let mut best: Option<((f64, f64), f64)> = None;
    for j in -r..=r {
        for i in -r..=r {
            let p = (ideal.0 + i as f64 * res, ideal.1 + j as f64 * res);
            let off = (p.0 - ideal.0).hypot(p.1 - ideal.1);
            if off <= 1.5 && best.is_none_or(|(_, b)| off < b) && good(p) {
                best = Some((p, off));
            }
        }
    }
    if best.is_some() || !anywhere {
        return best.map(|(p, _)| p);
    }
    // Nothing near the ideal point (a table or a wall between): the reachable cell that sees
    // the person from between `MIN_VIEW_M` and `distance` away with the shortest path.
    let w = map.grid.width();
    let r = (distance / res).ceil() as i64;
    let mut best: Option<((f64, f64), f64)> = None;
    for j in -r..=r {
        for i in -r..=r {
            let p = (person.0 + i as f64 * res, person.1 + j as f64 * res);
            let from_person = (p.0 - person.0).hypot(p.1 - person.1);
            if !(MIN_VIEW_M..=distance).contains(&from_person) {
                continue;
            }
            let Some((cx, cy)) = map.grid.cell_of(p.0, p.1) else { continue };
            let path = dist[cy * w + cx];
            if path.is_finite() && best.is_none_or(|(_, b)| path < b) && good(p) {
                best = Some((p, path));
            }
        }
    }
    best.map(|(p, _)| p)
}

/// The fallback viewpoint stays at least this far from the person, metres.
const MIN_VIEW_M: f64 = 1.5;
