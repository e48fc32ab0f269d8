//! Annotated maps: what the robot knows about a place before it starts.
//!
//! A map folder holds (see `docs/maps.md`):
//! - `map.yaml` + image: the occupancy grid in ROS `map_server` format, so maps made with
//!   slam_toolbox or Nav2's `map_saver` work as they are;
//! - `areas.yaml`: labelled polygons in metres (the labels are what the LLM sees);
//! - `scenarios.yaml`: people (targets with appearance and location clue, and distractors),
//!   robot start poses and the evaluation budget. Optional for a map used only to search.
//!
//! [`AnnotatedMap::load`] checks everything a mission relies on and refuses a bad map with a
//! [`MapError`] that names the problem.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use socrates_proto::{PersonAttributes, Pose2D};

pub mod generate;
mod grid;
pub mod palette;
mod plan;
pub mod render;
pub mod venue;

pub use grid::{parse_pgm, Cell, MapMetadata, OccupancyGrid};
pub use plan::{path_length, GridPlanner, PlanError, COMFORT_M, COMFORT_PENALTY, MAKE_WAY_COST, PASS_CLEARANCE_M};

/// Why a map was refused.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Yaml { path: PathBuf, message: String },
    #[error("map image {0} does not exist")]
    MissingImage(PathBuf),
    #[error("bad map image: {0}")]
    BadImage(String),
    #[error("bad map metadata: {0}")]
    BadMetadata(String),
    #[error("area {label:?}: {reason}")]
    BadArea { label: String, reason: String },
    #[error("area {label:?} has a corner at ({x:.2}, {y:.2}), outside the grid")]
    PolygonOutsideGrid { label: String, x: f64, y: f64 },
    #[error("area label {0:?} appears more than once (labels must be unique; give one area several polygons instead)")]
    DuplicateLabel(String),
    #[error("person {id:?} at ({x:.2}, {y:.2}) stands in a wall or outside the map")]
    PersonInWall { id: String, x: f64, y: f64 },
    #[error("start pose {index} of {id:?} at ({x:.2}, {y:.2}) is not free for the robot")]
    StartInWall { id: String, index: usize, x: f64, y: f64 },
    #[error("person {id:?}: {reason}")]
    BadPerson { id: String, reason: String },
    #[error("unknown area label {0:?}")]
    UnknownArea(String),
}

impl MapError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io { path: path.to_owned(), source }
    }
    fn yaml(path: &Path, e: serde_yaml_ng::Error) -> Self {
        Self::Yaml { path: path.to_owned(), message: e.to_string() }
    }
}

/// A labelled area: one label, one or more polygons (metres, map frame).
#[derive(Debug, Clone, Deserialize)]
pub struct Area {
    pub label: String,
    #[serde(default)]
    polygon: Option<Vec<[f64; 2]>>,
    #[serde(default)]
    polygons: Vec<Vec<[f64; 2]>>,
}

impl Area {
    /// Every polygon of the area.
    pub fn polygons(&self) -> impl Iterator<Item = &[[f64; 2]]> {
        self.polygon.iter().map(Vec::as_slice).chain(self.polygons.iter().map(Vec::as_slice))
    }

    /// True when `(x, y)` lies inside one of the area's polygons.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.polygons().any(|p| point_in_polygon(p, x, y))
    }

    /// Mean of the polygons' vertex centroids (a label anchor for drawing).
    pub fn anchor(&self) -> (f64, f64) {
        let pts: Vec<&[f64; 2]> = self.polygons().flatten().collect();
        let n = pts.len().max(1) as f64;
        (pts.iter().map(|p| p[0]).sum::<f64>() / n, pts.iter().map(|p| p[1]).sum::<f64>() / n)
    }
}

/// Even-odd rule point-in-polygon test.
pub fn point_in_polygon(poly: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let mut j = poly.len().wrapping_sub(1);
    for i in 0..poly.len() {
        let (xi, yi) = (poly[i][0], poly[i][1]);
        let (xj, yj) = (poly[j][0], poly[j][1]);
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

#[derive(Debug, Deserialize)]
struct AreasFile {
    areas: Vec<Area>,
}

/// Posture of a simulated person: changes how tall they are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Posture {
    #[default]
    Standing,
    Sitting,
}

/// A person in a scenario: a target (with appearance and clue) or a distractor.
#[derive(Debug, Clone, Deserialize)]
pub struct ScenarioPerson {
    pub id: String,
    /// Appearance t1 (targets only).
    #[serde(default)]
    pub appearance: String,
    /// Location clue t2 (targets only).
    #[serde(default)]
    pub clue: String,
    /// `[x, y, θ]`: where the person stands and which way they face.
    pose: [f64; 3],
    #[serde(default)]
    pub posture: Posture,
    pub attributes: PersonAttributes,
    /// Robot start poses for this person's episodes (targets only).
    #[serde(default)]
    starts: Vec<[f64; 3]>,
    /// Optional sprite file name (in the configured sprite folder) to draw this person with.
    #[serde(default)]
    pub sprite: Option<String>,
    /// A person who walks: from `pose` through the waypoints (the simulator moves them; see
    /// docs/maps.md). Absent: they stand still.
    #[serde(default)]
    pub route: Option<Route>,
    /// A person who potters about one area (`wander: kitchen`): the simulator walks them through
    /// waypoints drawn inside it (see [`AnnotatedMap::route_of`]). Not with `route`.
    #[serde(default)]
    pub wander: Option<String>,
}

/// Where a walking person goes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Route {
    /// `[x, y]` points walked in order, in straight lines, from the person's pose.
    pub waypoints: Vec<[f64; 2]>,
    /// Walking speed, m/s.
    #[serde(default = "Route::default_speed")]
    pub speed_mps: f64,
    /// Seconds standing at each waypoint before walking on.
    #[serde(default)]
    pub pause_s: f64,
    /// Walk back the same way after the last waypoint, and on, for ever; otherwise stay there.
    #[serde(default)]
    pub repeat: bool,
}

impl Route {
    /// People walk at about 1.2 m/s; indoors, among furniture, slower.
    pub const DEFAULT_SPEED_MPS: f64 = 1.0;
    /// The fastest walk a route may ask for (a brisk walk, not a run).
    pub const MAX_SPEED_MPS: f64 = 2.5;

    fn default_speed() -> f64 {
        Self::DEFAULT_SPEED_MPS
    }
}

impl ScenarioPerson {
    pub fn pose(&self) -> Pose2D {
        Pose2D::new(self.pose[0], self.pose[1], self.pose[2])
    }
    pub fn starts(&self) -> Vec<Pose2D> {
        self.starts.iter().map(|s| Pose2D::new(s[0], s[1], s[2])).collect()
    }
}

/// Failure budget of an evaluation episode.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct Budget {
    pub path_length_m: f64,
    pub max_false_detections: u32,
}

impl Default for Budget {
    fn default() -> Self {
        Self { path_length_m: 60.0, max_false_detections: 3 }
    }
}

/// `scenarios.yaml`.
#[derive(Debug, Clone, Deserialize, Default)]
pub struct Scenario {
    #[serde(default)]
    pub description: String,
    /// The place word of the search prompt ("The lab is composed of..."); the map's folder
    /// name when absent.
    #[serde(default)]
    pub place: Option<String>,
    #[serde(default)]
    default_start: Option<[f64; 3]>,
    #[serde(default)]
    pub budget: Budget,
    #[serde(default)]
    pub people: Vec<ScenarioPerson>,
    #[serde(default)]
    pub distractors: Vec<ScenarioPerson>,
}

impl Scenario {
    /// Every person, targets first.
    pub fn everyone(&self) -> impl Iterator<Item = &ScenarioPerson> {
        self.people.iter().chain(&self.distractors)
    }
    /// Where the robot starts when no start is given.
    pub fn default_start(&self) -> Option<Pose2D> {
        self.default_start.map(|s| Pose2D::new(s[0], s[1], s[2]))
    }
    /// The target person called `id`.
    pub fn person(&self, id: &str) -> Option<&ScenarioPerson> {
        self.people.iter().find(|p| p.id == id)
    }
}

/// Radius of the robot footprint used to check start poses (a Spot is about 1.1 x 0.5 m; the
/// simulator uses a 0.3 m disc).
pub const ROBOT_RADIUS_M: f64 = 0.3;

/// Radius of a person, metres: the simulator's collisions and laser, the planner's clearance
/// around people, and where a person's centre lies behind the surface a camera sees.
pub const PERSON_RADIUS_M: f64 = 0.25;
/// How near a wall a walking person's centre comes (shoulders turned, as people pass a door
/// frame): a route's legs must keep this clear.
pub const WALK_RADIUS_M: f64 = 0.15;

/// A wanderer's walk: this many waypoints, at this speed, pausing this long at each.
pub const WANDER_WAYPOINTS: usize = 6;
pub const WANDER_SPEED_MPS: f64 = 0.6;
pub const WANDER_PAUSE_S: f64 = 3.0;

/// A loaded, checked map folder.
#[derive(Debug, Clone)]
pub struct AnnotatedMap {
    pub name: String,
    pub dir: PathBuf,
    pub grid: OccupancyGrid,
    pub areas: Vec<Area>,
    pub scenario: Scenario,
}

impl AnnotatedMap {
    /// Loads and checks `dir/map.yaml`, `dir/areas.yaml` and (if present) `dir/scenarios.yaml`.
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, MapError> {
        let dir = dir.as_ref();
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| dir.display().to_string());
        let grid = OccupancyGrid::load(&dir.join("map.yaml"))?;
        let areas_path = dir.join("areas.yaml");
        let text = std::fs::read_to_string(&areas_path).map_err(|e| MapError::io(&areas_path, e))?;
        let areas: AreasFile = serde_yaml_ng::from_str(&text).map_err(|e| MapError::yaml(&areas_path, e))?;
        let scen_path = dir.join("scenarios.yaml");
        let scenario = if scen_path.exists() {
            let text = std::fs::read_to_string(&scen_path).map_err(|e| MapError::io(&scen_path, e))?;
            serde_yaml_ng::from_str(&text).map_err(|e| MapError::yaml(&scen_path, e))?
        } else {
            Scenario::default()
        };
        let map = Self { name, dir: dir.to_owned(), grid, areas: areas.areas, scenario };
        map.validate()?;
        Ok(map)
    }

    /// Where `person` walks: their `route`, or one drawn inside their `wander` area; `None` for
    /// someone who stands still. A loaded map's people all have a valid one.
    pub fn route_of(&self, person: &ScenarioPerson) -> Option<Route> {
        match (&person.route, &person.wander) {
            (Some(r), _) => Some(r.clone()),
            (None, Some(area)) => self.wander_route(&person.id, person.pose(), area).ok(),
            (None, None) => None,
        }
    }

    /// A wanderer's route: [`WANDER_WAYPOINTS`] points inside `area`, each reachable in a
    /// straight line from the one before (the first from `from`), at [`WANDER_SPEED_MPS`] with
    /// [`WANDER_PAUSE_S`] at each, walked back and forth for ever. Drawn from the person's id, so
    /// the same map gives the same walk on every run.
    pub fn wander_route(&self, id: &str, from: Pose2D, area: &str) -> Result<Route, MapError> {
        let bad = |reason: String| MapError::BadPerson { id: id.to_owned(), reason };
        let labels = || self.areas.iter().map(|a| a.label.as_str()).collect::<Vec<_>>().join(", ");
        let a = self
            .area(area)
            .map_err(|_| bad(format!("wander area {area:?} is not one of the map's areas ({})", labels())))?;
        let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for poly in a.polygons() {
            for &[x, y] in poly {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
        // SplitMix64 from the id: deterministic per person.
        let mut state =
            id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
        let mut next = move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let leg_is_free = |a: (f64, f64), b: (f64, f64)| {
            let steps = ((b.0 - a.0).hypot(b.1 - a.1) / 0.05).ceil().max(1.0) as usize;
            (0..=steps).all(|k| {
                let t = k as f64 / steps as f64;
                self.grid.disc_is_free(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, WALK_RADIUS_M)
            })
        };
        let mut waypoints = Vec::with_capacity(WANDER_WAYPOINTS);
        let mut at = (from.x, from.y);
        for _ in 0..WANDER_WAYPOINTS * 200 {
            if waypoints.len() == WANDER_WAYPOINTS {
                break;
            }
            let p = (x0 + (x1 - x0) * next(), y0 + (y1 - y0) * next());
            // Steps of at least a metre: a wander, not a shuffle.
            if a.contains(p.0, p.1) && (p.0 - at.0).hypot(p.1 - at.1) >= 1.0 && leg_is_free(at, p) {
                waypoints.push([p.0, p.1]);
                at = p;
            }
        }
        if waypoints.len() < WANDER_WAYPOINTS {
            return Err(bad(format!(
                "no walk of {WANDER_WAYPOINTS} legs of a metre or more fits inside {area:?} from where they stand"
            )));
        }
        Ok(Route { waypoints, speed_mps: WANDER_SPEED_MPS, pause_s: WANDER_PAUSE_S, repeat: true })
    }

    /// A route needs waypoints, a walking speed, a pause that is a number of seconds, and
    /// straight legs that a person fits along (no wall in the way).
    pub fn validate_route(&self, id: &str, from: Pose2D, route: &Route) -> Result<(), MapError> {
        let bad = |reason: String| MapError::BadPerson { id: id.to_owned(), reason };
        if route.waypoints.is_empty() || route.waypoints.len() > 64 {
            return Err(bad(format!("a route needs 1-64 waypoints, not {}", route.waypoints.len())));
        }
        if !(route.speed_mps > 0.0 && route.speed_mps <= Route::MAX_SPEED_MPS) {
            return Err(bad(format!("route speed {} m/s is not in (0, {}]", route.speed_mps, Route::MAX_SPEED_MPS)));
        }
        if !(route.pause_s.is_finite() && route.pause_s >= 0.0) {
            return Err(bad(format!("route pause {} s is not a duration", route.pause_s)));
        }
        let mut at = (from.x, from.y);
        for (index, &[x, y]) in route.waypoints.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) {
                return Err(bad(format!("route waypoint {index} is not a point")));
            }
            let length = (x - at.0).hypot(y - at.1);
            let steps = (length / 0.05).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let t = k as f64 / steps as f64;
                let (px, py) = (at.0 + (x - at.0) * t, at.1 + (y - at.1) * t);
                if !self.grid.disc_is_free(px, py, WALK_RADIUS_M) {
                    return Err(bad(format!(
                        "route leg to waypoint {index} ({x:.2}, {y:.2}) runs into a wall at ({px:.2}, {py:.2})"
                    )));
                }
            }
            at = (x, y);
        }
        Ok(())
    }

    fn validate(&self) -> Result<(), MapError> {
        if self.areas.is_empty() {
            return Err(MapError::BadArea { label: String::new(), reason: "the map has no areas".into() });
        }
        let (x0, y0, x1, y1) = self.grid.bounds();
        let mut seen: Vec<String> = Vec::new();
        for area in &self.areas {
            let label = area.label.trim();
            if label.is_empty() || label.len() > 128 {
                return Err(MapError::BadArea {
                    label: area.label.clone(),
                    reason: "label must be 1-128 bytes".into(),
                });
            }
            let norm = label.to_lowercase();
            if seen.contains(&norm) {
                return Err(MapError::DuplicateLabel(area.label.clone()));
            }
            seen.push(norm);
            if area.polygons().next().is_none() {
                return Err(MapError::BadArea { label: area.label.clone(), reason: "no polygon".into() });
            }
            for poly in area.polygons() {
                if poly.len() < 3 {
                    return Err(MapError::BadArea {
                        label: area.label.clone(),
                        reason: format!("a polygon has {} corners; at least 3 needed", poly.len()),
                    });
                }
                for &[x, y] in poly {
                    if !(x.is_finite() && y.is_finite()) || x < x0 || x > x1 || y < y0 || y > y1 {
                        return Err(MapError::PolygonOutsideGrid { label: area.label.clone(), x, y });
                    }
                }
            }
            if !self.area_has_free_cell(area) {
                return Err(MapError::BadArea { label: area.label.clone(), reason: "covers no free cell".into() });
            }
        }
        let mut ids: Vec<&str> = Vec::new();
        for p in self.scenario.everyone() {
            if p.id.trim().is_empty() || ids.contains(&p.id.as_str()) {
                return Err(MapError::BadPerson {
                    id: p.id.clone(),
                    reason: "ids must be non-empty and unique".into(),
                });
            }
            ids.push(&p.id);
            let pose = p.pose();
            if !pose.is_finite() || !self.grid.is_free(pose.x, pose.y) {
                return Err(MapError::PersonInWall { id: p.id.clone(), x: pose.x, y: pose.y });
            }
            for (name, value) in
                [("upper_colour", &p.attributes.upper_colour), ("hair_colour", &p.attributes.hair_colour)]
            {
                if palette::rgb(value).is_none() {
                    return Err(MapError::BadPerson {
                        id: p.id.clone(),
                        reason: format!("{name} {value:?} is not in the palette ({})", palette::names().join(", ")),
                    });
                }
            }
            if p.route.is_some() && p.wander.is_some() {
                return Err(MapError::BadPerson {
                    id: p.id.clone(),
                    reason: "give a route or a wander area, not both".into(),
                });
            }
            if let Some(route) = &p.route {
                self.validate_route(&p.id, pose, route)?;
            }
            if let Some(area) = &p.wander {
                let route = self.wander_route(&p.id, pose, area)?;
                self.validate_route(&p.id, pose, &route)?;
            }
            for (index, s) in p.starts().iter().enumerate() {
                if !s.is_finite() || !self.grid.disc_is_free(s.x, s.y, ROBOT_RADIUS_M) {
                    return Err(MapError::StartInWall { id: p.id.clone(), index, x: s.x, y: s.y });
                }
            }
        }
        for p in &self.scenario.people {
            if p.appearance.trim().is_empty() || p.clue.trim().is_empty() {
                return Err(MapError::BadPerson {
                    id: p.id.clone(),
                    reason: "a target needs an appearance and a clue".into(),
                });
            }
        }
        if let Some(s) = self.scenario.default_start() {
            if !s.is_finite() || !self.grid.disc_is_free(s.x, s.y, ROBOT_RADIUS_M) {
                return Err(MapError::StartInWall { id: "default_start".into(), index: 0, x: s.x, y: s.y });
            }
        }
        Ok(())
    }

    fn area_has_free_cell(&self, area: &Area) -> bool {
        let res = self.grid.resolution();
        area.polygons().any(|poly| {
            let (mut xa, mut ya, mut xb, mut yb) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for &[x, y] in poly {
                xa = xa.min(x);
                ya = ya.min(y);
                xb = xb.max(x);
                yb = yb.max(y);
            }
            let mut y = ya;
            while y <= yb {
                let mut x = xa;
                while x <= xb {
                    if point_in_polygon(poly, x, y) && self.grid.is_free(x, y) {
                        return true;
                    }
                    x += res;
                }
                y += res;
            }
            false
        })
    }

    /// The area called `label` (case-insensitive).
    pub fn area(&self, label: &str) -> Result<&Area, MapError> {
        let want = label.trim().to_lowercase();
        self.areas
            .iter()
            .find(|a| a.label.trim().to_lowercase() == want)
            .ok_or_else(|| MapError::UnknownArea(label.to_owned()))
    }

    /// The label of the area containing `(x, y)`, if any.
    pub fn area_at(&self, x: f64, y: f64) -> Option<&Area> {
        self.areas.iter().find(|a| a.contains(x, y))
    }

    /// The place word for prompts: the scenario's `place`, else the folder name.
    pub fn place(&self) -> String {
        self.scenario.place.clone().filter(|p| !p.trim().is_empty()).unwrap_or_else(|| self.name.clone())
    }

    /// Every area label, in file order.
    pub fn labels(&self) -> Vec<&str> {
        self.areas.iter().map(|a| a.label.as_str()).collect()
    }

    /// Where the robot starts when nothing else is said: the scenario's default start, or the
    /// first free cell near the centre of the first area.
    pub fn default_start(&self) -> Pose2D {
        if let Some(s) = self.scenario.default_start() {
            return s;
        }
        let (ax, ay) = self.areas.first().map(Area::anchor).unwrap_or((0.0, 0.0));
        GridPlanner::new(&self.grid, ROBOT_RADIUS_M)
            .nearest_free(ax, ay)
            .map(|(x, y)| Pose2D::new(x, y, 0.0))
            .unwrap_or_default()
    }
}
