//! Generated buildings: `socrates map generate --venue V --seed N` writes a map folder in the
//! docs/maps.md format from a venue's vocabulary (`maps/venues/*.yaml`).
//!
//! The layout: a building 26-34 × 18-22 m with a corridor (1.6-2.4 m) along its length, rooms
//! on both sides, each with a door onto the corridor (0.9-2 m) and some with a door to the next
//! room; furniture by area type (shelf rows with aisles, desk rows, beds, benches, a counter,
//! tables) that blocks sight and motion; one venue label per room. People: targets with an
//! appearance and a clue from their area's bank (every kind in turn), look-alike distractors
//! (the same garment with other hair, or the same hair with another garment), and people
//! standing in the corridor and in a doorway. Two starts per target, at least 8 m of path away;
//! a budget of 2.5 × the longest shortest path. A layout that leaves a target or an area
//! unreachable is drawn again (with the next sub-seed).

use std::fmt::Write as _;
use std::path::Path;

use rand::rngs::StdRng;
use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};

use crate::plan::GridPlanner;
use crate::venue::{Furniture, Venue};
use crate::{Cell, OccupancyGrid, ROBOT_RADIUS_M};

/// Cell size of generated maps, metres.
pub const RESOLUTION: f64 = 0.05;
const WALL: f64 = 0.2;
/// Radius of a person's disc (the simulator's).
const PERSON_RADIUS: f64 = 0.25;
/// The search's success radius: a start must be farther than this from its target, by path.
const MIN_START_PATH_M: f64 = 8.0;
/// Planning radius of the navigator (robot + margin).
const PLAN_RADIUS: f64 = ROBOT_RADIUS_M + 0.05;

/// What to generate.
#[derive(Debug, Clone)]
pub struct GenerateOptions {
    pub seed: u64,
    /// Targets (each with two starts).
    pub targets: usize,
    /// Labelled rooms (at most the venue's number of areas).
    pub areas: usize,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self { seed: 0, targets: 6, areas: 8 }
    }
}

/// Why no building could be made.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("venue {venue}: {reason}")]
    Venue { venue: String, reason: String },
    #[error("venue {venue}, seed {seed}: no valid layout in {tries} tries ({last})")]
    NoLayout { venue: String, seed: u64, tries: usize, last: String },
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Rect {
    fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Self { x0: x0.min(x1), y0: y0.min(y1), x1: x0.max(x1), y1: y0.max(y1) }
    }
    fn w(&self) -> f64 {
        self.x1 - self.x0
    }
    fn h(&self) -> f64 {
        self.y1 - self.y0
    }
    fn grow(&self, m: f64) -> Self {
        Self::new(self.x0 - m, self.y0 - m, self.x1 + m, self.y1 + m)
    }
    fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }
}

/// A room: its interior, its label, and where its corridor door is.
#[derive(Debug, Clone)]
struct Room {
    interior: Rect,
    label: String,
    furniture: Furniture,
    /// True for rooms above the corridor (their door is on their bottom wall).
    above: bool,
    /// Door openings (on walls), to keep clear of furniture.
    doors: Vec<Rect>,
}

/// A person to write.
#[derive(Debug, Clone)]
struct Person {
    id: String,
    appearance: String,
    clue: String,
    pose: (f64, f64, f64),
    colour: String,
    garment: String,
    hair: String,
    starts: Vec<(f64, f64, f64)>,
}

/// A generated building, ready to write.
#[derive(Debug, Clone)]
pub struct GeneratedMap {
    pub name: String,
    pub map_yaml: String,
    pub pgm: Vec<u8>,
    pub areas_yaml: String,
    pub scenarios_yaml: String,
}

impl GeneratedMap {
    /// Writes the four files into `dir` (created if needed).
    pub fn write(&self, dir: &Path) -> Result<(), GenerateError> {
        let io = |path: &Path, source| GenerateError::Io { path: path.to_owned(), source };
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        for (name, bytes) in [
            ("map.yaml", self.map_yaml.as_bytes()),
            ("map.pgm", self.pgm.as_slice()),
            ("areas.yaml", self.areas_yaml.as_bytes()),
            ("scenarios.yaml", self.scenarios_yaml.as_bytes()),
        ] {
            let p = dir.join(name);
            std::fs::write(&p, bytes).map_err(|e| io(&p, e))?;
        }
        Ok(())
    }
}

const COLOURS: &[&str] =
    &["white", "black", "gray", "red", "orange", "yellow", "green", "blue", "navy", "purple", "pink", "brown", "beige"];
const GARMENTS: &[&str] = &["shirt", "t-shirt", "sweater", "jacket", "coat", "hoodie", "blouse"];
const HAIR: &[&str] = &["black", "brown", "blonde", "gray", "red"];

fn venue_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100000001b3))
}

/// Generates one building of `venue`. The same venue, options and seed give the same bytes.
pub fn generate(venue: &Venue, opts: &GenerateOptions) -> Result<GeneratedMap, GenerateError> {
    let n_areas = opts.areas.min(venue.areas.len());
    if n_areas < 3 {
        return Err(GenerateError::Venue { venue: venue.venue.clone(), reason: "fewer than 3 areas".into() });
    }
    if opts.targets == 0 {
        return Err(GenerateError::Venue { venue: venue.venue.clone(), reason: "no targets asked for".into() });
    }
    const TRIES: usize = 25;
    let mut last = String::new();
    for attempt in 0..TRIES as u64 {
        let seed = opts.seed.wrapping_mul(1_000_003).wrapping_add(attempt) ^ venue_hash(&venue.venue);
        let mut rng = StdRng::seed_from_u64(seed);
        match attempt_layout(venue, opts, n_areas, &mut rng) {
            Ok(m) => return Ok(m),
            Err(why) => last = why,
        }
    }
    Err(GenerateError::NoLayout { venue: venue.venue.clone(), seed: opts.seed, tries: TRIES, last })
}

struct Canvas {
    w: usize,
    h: usize,
    free: Vec<bool>,
}

impl Canvas {
    fn new(wm: f64, hm: f64) -> Self {
        let (w, h) = ((wm / RESOLUTION).round() as usize, (hm / RESOLUTION).round() as usize);
        Self { w, h, free: vec![false; w * h] }
    }
    fn set(&mut self, r: Rect, free: bool) {
        let cx0 = ((r.x0 / RESOLUTION).round().max(0.0) as usize).min(self.w);
        let cx1 = ((r.x1 / RESOLUTION).round().max(0.0) as usize).min(self.w);
        let cy0 = ((r.y0 / RESOLUTION).round().max(0.0) as usize).min(self.h);
        let cy1 = ((r.y1 / RESOLUTION).round().max(0.0) as usize).min(self.h);
        for cy in cy0..cy1 {
            for cx in cx0..cx1 {
                self.free[cy * self.w + cx] = free;
            }
        }
    }
    fn grid(&self) -> Result<OccupancyGrid, String> {
        let cells = self.free.iter().map(|&f| if f { Cell::Free } else { Cell::Occupied }).collect();
        OccupancyGrid::from_cells(self.w, self.h, RESOLUTION, (0.0, 0.0), cells).map_err(|e| e.to_string())
    }
}

fn round_to(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

fn attempt_layout(
    venue: &Venue,
    opts: &GenerateOptions,
    n_areas: usize,
    rng: &mut StdRng,
) -> Result<GeneratedMap, String> {
    let width = round_to(rng.random_range(26.0..34.0), 0.5);
    let height = round_to(rng.random_range(18.0..22.0), 0.5);
    let corridor_w = round_to(rng.random_range(1.6..2.4), 0.1);
    let corridor_y0 = round_to(height / 2.0 - corridor_w / 2.0 + rng.random_range(-1.0..1.0), 0.05);
    let corridor = Rect::new(WALL, corridor_y0, width - WALL, corridor_y0 + corridor_w);
    let mut canvas = Canvas::new(width, height);
    canvas.set(corridor, true);

    // Labels for the rooms.
    let mut picks: Vec<usize> = (0..venue.areas.len()).collect();
    picks.shuffle(rng);
    picks.truncate(n_areas);
    let n_above = n_areas / 2 + usize::from(n_areas % 2 == 1 && rng.random_bool(0.5));
    let mut rooms = Vec::new();
    for (side_above, count) in [(true, n_above), (false, n_areas - n_above)] {
        let (y0, y1) = if side_above { (corridor.y1 + WALL, height - WALL) } else { (WALL, corridor.y0 - WALL) };
        let weights: Vec<f64> = (0..count).map(|_| rng.random_range(1.0..1.8)).collect();
        let total: f64 = weights.iter().sum();
        let usable = width - 2.0 * WALL - WALL * (count.saturating_sub(1)) as f64;
        let mut x = WALL;
        for (k, wgt) in weights.iter().enumerate() {
            let mut w = round_to(usable * wgt / total, 0.05);
            if k + 1 == count {
                w = width - WALL - x;
            }
            rooms.push(Room {
                interior: Rect::new(x, y0, x + w, y1),
                label: String::new(),
                furniture: Furniture::None,
                above: side_above,
                doors: Vec::new(),
            });
            x += w + WALL;
        }
    }
    for (room, &a) in rooms.iter_mut().zip(&picks) {
        room.label = venue.areas[a].label.clone();
        room.furniture = venue.areas[a].furniture;
    }
    if rooms.iter().any(|r| r.interior.w() < 3.0) {
        return Err("a room came out narrower than 3 m".into());
    }
    // Doors onto the corridor, and some between neighbours.
    for room in &mut rooms {
        canvas.set(room.interior, true);
        let dw = round_to(rng.random_range(0.9..2.0), 0.05);
        let dx = rng.random_range(room.interior.x0 + 0.4..(room.interior.x1 - 0.4 - dw).max(room.interior.x0 + 0.41));
        let door = if room.above {
            Rect::new(dx, corridor.y1, dx + dw, room.interior.y0)
        } else {
            Rect::new(dx, room.interior.y1, dx + dw, corridor.y0)
        };
        canvas.set(door, true);
        room.doors.push(door);
    }
    for k in 0..rooms.len().saturating_sub(1) {
        let (a, b) = (&rooms[k], &rooms[k + 1]);
        if a.above != b.above || !rng.random_bool(0.35) {
            continue;
        }
        let dh = round_to(rng.random_range(0.9..1.2), 0.05);
        let lo = a.interior.y0.max(b.interior.y0) + 0.4;
        let hi = a.interior.y1.min(b.interior.y1) - 0.4 - dh;
        if hi <= lo {
            continue;
        }
        let dy = rng.random_range(lo..hi);
        let door = Rect::new(a.interior.x1, dy, b.interior.x0, dy + dh);
        canvas.set(door, true);
        rooms[k].doors.push(door);
        rooms[k + 1].doors.push(door);
    }
    // Furniture.
    let mut furniture_rects = Vec::new();
    for room in &rooms {
        for piece in furnish(room, rng) {
            canvas.set(piece, false);
            furniture_rects.push(piece);
        }
    }
    let grid = canvas.grid()?;
    let planner = GridPlanner::new(&grid, PLAN_RADIUS);
    // Every room must be reachable from the corridor, over most of its floor.
    let hub = (corridor.x0 + corridor.w() / 2.0, corridor.y0 + corridor.h() / 2.0);
    let dist = planner.distances_from(hub).map_err(|e| format!("corridor blocked: {e}"))?;
    for room in &rooms {
        let (mut fits, mut reached) = (0usize, 0usize);
        for_cells(&grid, room.interior, |i, _| {
            if planner.fits_cell(i) {
                fits += 1;
                if dist[i].is_finite() {
                    reached += 1;
                }
            }
        });
        if fits == 0 || (reached as f64) < 0.9 * fits as f64 {
            return Err(format!("{} is {reached}/{fits} reachable", room.label));
        }
    }

    // People.
    let mut people: Vec<Person> = Vec::new();
    let mut taken: Vec<(f64, f64)> = Vec::new();
    let mut appearances: Vec<(String, String, String)> = Vec::new();
    let kinds = ["role", "activity", "both", "indirect"];
    let mut target_rooms: Vec<usize> = (0..rooms.len()).collect();
    target_rooms.shuffle(rng);
    for t in 0..opts.targets {
        let ri = target_rooms[t % target_rooms.len()];
        let room = &rooms[ri];
        let (x, y) = place_person(&grid, &planner, &dist, room.interior, &taken, rng)
            .ok_or_else(|| format!("no place for a target in {}", room.label))?;
        taken.push((x, y));
        let (colour, garment, hair) = loop {
            let c = (*COLOURS.choose(rng).unwrap_or(&"blue")).to_owned();
            let g = (*GARMENTS.choose(rng).unwrap_or(&"shirt")).to_owned();
            let h = (*HAIR.choose(rng).unwrap_or(&"black")).to_owned();
            if !appearances.iter().any(|(ac, ag, ah)| *ac == c && *ag == g && *ah == h) {
                break (c, g, h);
            }
        };
        appearances.push((colour.clone(), garment.clone(), hair.clone()));
        let area = venue.areas.iter().find(|a| a.label == room.label).ok_or("room label not in the venue")?;
        let kind = kinds[t % kinds.len()];
        let bank = match kind {
            "role" => &area.clues.role,
            "activity" => &area.clues.activity,
            "both" => &area.clues.both,
            _ => &area.clues.indirect,
        };
        let clue = bank.choose(rng).cloned().ok_or("empty clue bank")?;
        people.push(Person {
            id: format!("t{}", t + 1),
            appearance: format!("wearing a {colour} {garment} with {hair} hair"),
            clue,
            pose: (x, y, rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)),
            colour,
            garment,
            hair,
            starts: Vec::new(),
        });
    }
    // Look-alike distractors: another garment colour with the same hair, or the same garment
    // with other hair; in another room or the same one.
    let mut distractors: Vec<Person> = Vec::new();
    for p in &people {
        if !rng.random_bool(0.8) {
            continue;
        }
        let (colour, garment, hair) = {
            if rng.random_bool(0.5) {
                let other: Vec<&str> = HAIR.iter().copied().filter(|h| *h != p.hair).collect();
                (p.colour.clone(), p.garment.clone(), other.choose(rng).copied().unwrap_or("brown").to_owned())
            } else {
                let other: Vec<&str> = COLOURS.iter().copied().filter(|c| *c != p.colour).collect();
                (other.choose(rng).copied().unwrap_or("gray").to_owned(), p.garment.clone(), p.hair.clone())
            }
        };
        let ri = rng.random_range(0..rooms.len());
        let Some((x, y)) = place_person(&grid, &planner, &dist, rooms[ri].interior, &taken, rng) else { continue };
        taken.push((x, y));
        distractors.push(bystander(distractors.len() + 1, (x, y), (colour, garment, hair), rng));
    }
    // People in the way: two in the corridor, one in a doorway.
    let mut in_the_way: Vec<(f64, f64)> = Vec::new();
    for _ in 0..2 {
        for _ in 0..20 {
            let x = rng.random_range(corridor.x0 + 1.0..corridor.x1 - 1.0);
            let y = corridor.y0 + corridor.h() / 2.0 + rng.random_range(-0.3..0.3);
            if taken.iter().all(|t| (t.0 - x).hypot(t.1 - y) > 3.0) {
                in_the_way.push((x, y));
                taken.push((x, y));
                break;
            }
        }
    }
    if let Some(room) = rooms.choose(rng) {
        let d = room.doors[0];
        let p = (d.x0 + d.w() / 2.0, d.y0 + d.h() / 2.0);
        if taken.iter().all(|t| (t.0 - p.0).hypot(t.1 - p.1) > 2.0) {
            in_the_way.push(p);
            taken.push(p);
        }
    }
    for at in in_the_way {
        let colour = (*COLOURS.choose(rng).unwrap_or(&"gray")).to_owned();
        let garment = (*GARMENTS.choose(rng).unwrap_or(&"coat")).to_owned();
        let hair = (*HAIR.choose(rng).unwrap_or(&"brown")).to_owned();
        distractors.push(bystander(distractors.len() + 1, at, (colour, garment, hair), rng));
    }

    // Starts, two per target, away from everyone, at least MIN_START_PATH_M of path away.
    let everyone: Vec<(f64, f64)> = people.iter().chain(&distractors).map(|p| (p.pose.0, p.pose.1)).collect();
    let soft = GridPlanner::new(&grid, PLAN_RADIUS).with_people(&everyone, PERSON_RADIUS);
    let mut longest: f64 = 0.0;
    for p in &mut people {
        let target_dist = soft.distances_from((p.pose.0, p.pose.1)).ok();
        let Some(td) = target_dist else { return Err(format!("target {} stands where the robot cannot", p.id)) };
        let mut starts = Vec::new();
        for _ in 0..400 {
            if starts.len() == 2 {
                break;
            }
            let x = round_to(rng.random_range(0.5..width - 0.5), 0.05);
            let y = round_to(rng.random_range(0.5..height - 0.5), 0.05);
            let Some((cx, cy)) = grid.cell_of(x, y) else { continue };
            let i = cy * grid.width() + cx;
            let far_enough = td[i].is_finite() && td[i] >= MIN_START_PATH_M;
            let clear = grid.disc_is_free(x, y, ROBOT_RADIUS_M + 0.1)
                && everyone.iter().all(|q| (q.0 - x).hypot(q.1 - y) > 1.5)
                && starts.iter().all(|s: &(f64, f64, f64)| (s.0 - x).hypot(s.1 - y) > 4.0);
            if far_enough && clear && soft.fits(x, y) {
                longest = longest.max(td[i]);
                starts.push((x, y, round_to(rng.random_range(-std::f64::consts::PI..std::f64::consts::PI), 0.001)));
            }
        }
        if starts.len() < 2 {
            return Err(format!("no two starts for {}", p.id));
        }
        p.starts = starts;
    }
    let budget = (2.5 * longest).ceil();

    let name = format!("{}-{}", venue.venue, opts.seed);
    Ok(GeneratedMap {
        map_yaml: format!(
            "# Generated by `socrates map generate --venue {} --seed {}`\nimage: map.pgm\nmode: trinary\nresolution: {RESOLUTION}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
            venue.venue, opts.seed
        ),
        pgm: pgm(&canvas),
        areas_yaml: areas_yaml(venue, opts.seed, &rooms),
        scenarios_yaml: scenarios_yaml(venue, opts.seed, width, height, budget, &people, &distractors),
        name,
    })
}

/// Distractor number `n` standing at `at` in `clothes` (colour, garment, hair), facing anywhere.
fn bystander(n: usize, at: (f64, f64), clothes: (String, String, String), rng: &mut StdRng) -> Person {
    let (colour, garment, hair) = clothes;
    Person {
        id: format!("d{n}"),
        appearance: String::new(),
        clue: String::new(),
        pose: (at.0, at.1, rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)),
        colour,
        garment,
        hair,
        starts: Vec::new(),
    }
}

/// Calls `f(index, centre)` for every grid cell whose centre lies in `r`.
fn for_cells(grid: &OccupancyGrid, r: Rect, mut f: impl FnMut(usize, (f64, f64))) {
    let w = grid.width();
    let cx0 = (r.x0 / RESOLUTION).floor().max(0.0) as usize;
    let cy0 = (r.y0 / RESOLUTION).floor().max(0.0) as usize;
    let cx1 = ((r.x1 / RESOLUTION).ceil().max(0.0) as usize).min(w);
    let cy1 = ((r.y1 / RESOLUTION).ceil().max(0.0) as usize).min(grid.height());
    for cy in cy0..cy1 {
        for cx in cx0..cx1 {
            let c = grid.centre_of(cx, cy);
            if r.contains(c.0, c.1) {
                f(cy * w + cx, c);
            }
        }
    }
}

/// A free spot in `room` for a person: off the furniture by a little, reachable (the robot can
/// stand within 2 m of them), and at least 1.2 m from anyone already placed.
fn place_person(
    grid: &OccupancyGrid,
    planner: &GridPlanner,
    dist: &[f64],
    room: Rect,
    taken: &[(f64, f64)],
    rng: &mut StdRng,
) -> Option<(f64, f64)> {
    for _ in 0..300 {
        let x = round_to(rng.random_range(room.x0 + 0.4..room.x1 - 0.4), 0.05);
        let y = round_to(rng.random_range(room.y0 + 0.4..room.y1 - 0.4), 0.05);
        if !grid.disc_is_free(x, y, PERSON_RADIUS + 0.1) || taken.iter().any(|t| (t.0 - x).hypot(t.1 - y) < 1.2) {
            continue;
        }
        let mut near = false;
        for_cells(grid, Rect::new(x - 2.0, y - 2.0, x + 2.0, y + 2.0), |i, c| {
            if !near && dist[i].is_finite() && planner.fits_cell(i) && grid.line_of_sight(c, (x, y)) {
                near = true;
            }
        });
        if near {
            return Some((x, y));
        }
    }
    None
}

/// Furniture rectangles for a room, by its type, clear of its doors.
fn furnish(room: &Room, rng: &mut StdRng) -> Vec<Rect> {
    let r = room.interior;
    let door_aprons: Vec<Rect> = room.doors.iter().map(|d| d.grow(1.3)).collect();
    let keep = |p: &Rect| !door_aprons.iter().any(|a| a.overlaps(p));
    let mut out = Vec::new();
    // The wall with the corridor door, and the far wall.
    let (near_y, far_y) = if room.above { (r.y0, r.y1) } else { (r.y1, r.y0) };
    let toward_far = if far_y > near_y { 1.0 } else { -1.0 };
    match room.furniture {
        Furniture::None => {}
        Furniture::Shelves => {
            // Rows running away from the corridor wall, with aisles between them and cross
            // aisles at both ends.
            let depth = 0.5;
            let aisle = round_to(rng.random_range(1.3..1.7), 0.05);
            let (ya, yb) = (near_y + toward_far * 1.5, far_y - toward_far * 1.1);
            let mut x = r.x0 + aisle;
            while x + depth <= r.x1 - aisle {
                let piece = Rect::new(x, ya, x + depth, yb);
                if keep(&piece) {
                    out.push(piece);
                }
                x += depth + aisle;
            }
        }
        Furniture::Desks => {
            // Rows of desks along the corridor wall's direction, 1.6 m aisles.
            let spec =
                Rows { first: 1.8, depth: 0.8, length: 1.6, side_margin: 1.0, gap: 1.0, aisle: 1.6, far_margin: 1.0 };
            out.extend(rows(r, near_y, far_y, &spec).into_iter().filter(&keep));
        }
        Furniture::Beds => {
            // Beds head-on to both side walls.
            let (bw, bl, gap) = (0.9, 2.0, 1.1);
            let mut y = r.y0 + 0.6;
            while y + bw <= r.y1 - 0.6 {
                for piece in [Rect::new(r.x0, y, r.x0 + bl, y + bw), Rect::new(r.x1 - bl, y, r.x1, y + bw)] {
                    if r.w() > 2.0 * bl + 1.6 && keep(&piece) {
                        out.push(piece);
                    }
                }
                y += bw + gap;
            }
        }
        Furniture::Benches => {
            let spec =
                Rows { first: 2.0, depth: 0.45, length: 2.0, side_margin: 1.2, gap: 1.3, aisle: 1.5, far_margin: 1.2 };
            out.extend(rows(r, near_y, far_y, &spec).into_iter().filter(&keep));
        }
        Furniture::Counters => {
            // One counter across most of the room, a third of the way in from the far wall.
            let depth = 0.7;
            let y = far_y - toward_far * (r.h() / 3.0).max(1.6);
            let len = r.w() * rng.random_range(0.5..0.7);
            let x = if rng.random_bool(0.5) { r.x0 + 1.2 } else { r.x1 - 1.2 - len };
            let piece = Rect::new(x, y, x + len, y + toward_far * depth);
            if keep(&piece) {
                out.push(piece);
            }
        }
        Furniture::Tables => {
            let n = ((r.w() * r.h()) / 12.0).round() as usize;
            for _ in 0..n * 10 {
                if out.len() >= n {
                    break;
                }
                let (tw, th) = if rng.random_bool(0.5) { (1.0, 1.0) } else { (1.4, 0.8) };
                if r.w() < tw + 2.4 || r.h() < th + 2.4 {
                    break;
                }
                let x = round_to(rng.random_range(r.x0 + 1.2..r.x1 - 1.2 - tw), 0.05);
                let y = round_to(rng.random_range(r.y0 + 1.2..r.y1 - 1.2 - th), 0.05);
                let piece = Rect::new(x, y, x + tw, y + th);
                if keep(&piece) && out.iter().all(|o: &Rect| !o.grow(1.3).overlaps(&piece)) {
                    out.push(piece);
                }
            }
        }
    }
    out
}

/// Rows of pieces (desks, benches) parallel to the corridor wall, from `first` metres in from it
/// towards the far wall: pieces `length` long and `depth` deep, `gap` apart along a row,
/// `aisle` between rows, `side_margin` from the side walls, `far_margin` clear at the far wall.
#[derive(Debug)]
struct Rows {
    first: f64,
    depth: f64,
    length: f64,
    side_margin: f64,
    gap: f64,
    aisle: f64,
    far_margin: f64,
}

fn rows(r: Rect, near_y: f64, far_y: f64, spec: &Rows) -> Vec<Rect> {
    let toward_far = if far_y > near_y { 1.0 } else { -1.0 };
    let mut out = Vec::new();
    let mut y = near_y + toward_far * spec.first;
    while (far_y - y) * toward_far > spec.depth + spec.far_margin {
        let mut x = r.x0 + spec.side_margin;
        while x + spec.length <= r.x1 - spec.side_margin {
            out.push(Rect::new(x, y, x + spec.length, y + toward_far * spec.depth));
            x += spec.length + spec.gap;
        }
        y += toward_far * (spec.depth + spec.aisle);
    }
    out
}

fn pgm(c: &Canvas) -> Vec<u8> {
    let mut out = format!("P5\n# generated by socrates map generate\n{} {}\n255\n", c.w, c.h).into_bytes();
    // Row 0 of the image is the top of the map.
    for row in (0..c.h).rev() {
        out.extend(c.free[row * c.w..(row + 1) * c.w].iter().map(|&f| if f { 254u8 } else { 0u8 }));
    }
    out
}

/// A YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    let mut out = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn areas_yaml(venue: &Venue, seed: u64, rooms: &[Room]) -> String {
    let mut s = format!(
        "# Labelled areas; generated by `socrates map generate --venue {} --seed {seed}`\nareas:\n",
        venue.venue
    );
    for r in rooms {
        let i = r.interior;
        let _ = writeln!(s, "  - label: {}", quoted(&r.label));
        let _ = writeln!(
            s,
            "    polygon: [[{:.2}, {:.2}], [{:.2}, {:.2}], [{:.2}, {:.2}], [{:.2}, {:.2}]]",
            i.x0, i.y0, i.x1, i.y0, i.x1, i.y1, i.x0, i.y1
        );
    }
    s
}

fn person_yaml(s: &mut String, p: &Person, target: bool) {
    let _ = writeln!(s, "  - id: {}", p.id);
    if target {
        let _ = writeln!(s, "    appearance: {}", quoted(&p.appearance));
        let _ = writeln!(s, "    clue: {}", quoted(&p.clue));
    }
    let _ = writeln!(s, "    pose: [{:.2}, {:.2}, {:.3}]", p.pose.0, p.pose.1, p.pose.2);
    let _ = writeln!(s, "    posture: standing");
    let _ = writeln!(
        s,
        "    attributes: {{upper_colour: {}, upper_garment: {}, pattern: plain, hair_colour: {}, hat: null}}",
        p.colour, p.garment, p.hair
    );
    if target {
        let _ = writeln!(s, "    starts:");
        for st in &p.starts {
            let _ = writeln!(s, "      - [{:.2}, {:.2}, {:.3}]", st.0, st.1, st.2);
        }
    }
}

fn scenarios_yaml(
    venue: &Venue,
    seed: u64,
    width: f64,
    height: f64,
    budget: f64,
    people: &[Person],
    distractors: &[Person],
) -> String {
    let mut s =
        format!("# People and starts; generated by `socrates map generate --venue {} --seed {seed}`\n", venue.venue);
    let _ = writeln!(
        s,
        "description: {}",
        quoted(&format!("a generated {} ({width} x {height} m, seed {seed})", venue.place))
    );
    let _ = writeln!(s, "place: {}", quoted(&venue.place));
    if let Some(st) = people.first().and_then(|p| p.starts.first()) {
        let _ = writeln!(s, "default_start: [{:.2}, {:.2}, {:.3}]", st.0, st.1, st.2);
    }
    let _ = writeln!(s, "budget:\n  path_length_m: {budget}\n  max_false_detections: 3");
    s += "people:\n";
    for p in people {
        person_yaml(&mut s, p, true);
    }
    s += "distractors:\n";
    for p in distractors {
        person_yaml(&mut s, p, false);
    }
    s
}
