//! Map loading: the shipped maps, ROS-style PGM files, and every refusal `docs/maps.md` lists.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use socrates_map::{parse_pgm, AnnotatedMap, Cell, GridPlanner, MapError, ROBOT_RADIUS_M};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps").join(name)
}

/// Copies a shipped map into a temporary folder so a test can break one file.
fn copy_of(name: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in ["map.yaml", "map.pgm", "areas.yaml", "scenarios.yaml"] {
        std::fs::copy(shipped(name).join(f), dir.path().join(f)).unwrap();
    }
    dir
}

fn edit(dir: &Path, file: &str, from: &str, to: &str) {
    let path = dir.join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(from), "{file} has no {from:?}");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn shipped_maps_load_with_the_papers_people() {
    let house = AnnotatedMap::load(shipped("house")).unwrap();
    assert_eq!(house.scenario.people.len(), 4, "paper: 4 house people");
    assert_eq!(house.labels(), ["kitchen", "living room with TV", "bedroom"]);
    let office = AnnotatedMap::load(shipped("office")).unwrap();
    assert_eq!(office.scenario.people.len(), 8, "paper: 8 office people");
    let lab = AnnotatedMap::load(shipped("lab")).unwrap();
    for label in [
        "desk for students",
        "office for professors",
        "sofa",
        "open space desk",
        "workspace with robots",
        "machine shop",
    ] {
        assert!(lab.area(label).is_ok(), "lab lacks {label}");
    }
    for map in [&house, &office, &lab] {
        assert!(!map.scenario.distractors.is_empty(), "{} has no distractors", map.name);
        let planner = GridPlanner::new(&map.grid, ROBOT_RADIUS_M);
        for p in &map.scenario.people {
            assert_eq!(p.starts().len(), 2, "{}: two starts per person", p.id);
            assert!(map.area_at(p.pose().x, p.pose().y).is_some(), "{} stands in no area", p.id);
            // Every person can be reached (to within viewing distance) from each start.
            for s in p.starts() {
                let dist = planner.distances_from((s.x, s.y)).unwrap();
                let near = (0..dist.len()).any(|i| {
                    let (x, y) = map.grid.centre_of(i % map.grid.width(), i / map.grid.width());
                    dist[i].is_finite() && (x - p.pose().x).hypot(y - p.pose().y) < 1.5
                });
                assert!(near, "{} unreachable from start {s:?} on {}", p.id, map.name);
            }
        }
    }
}

#[test]
fn pgm_with_map_saver_comments_and_ascii_pgm_parse() {
    let p5 = b"P5\n# CREATOR: map_saver.cpp 0.050 m/pix\n# another comment\n3 2\n255\n\x00\xfe\xcd\xfe\xfe\x00";
    let (w, h, px) = parse_pgm(p5).unwrap();
    assert_eq!((w, h), (3, 2));
    assert_eq!(px, vec![0, 254, 205, 254, 254, 0]);
    let p2 = b"P2\n# ascii\n2 2\n15\n0 15\n15 0\n";
    assert_eq!(parse_pgm(p2).unwrap().2, vec![0, 255, 255, 0]);
    assert!(matches!(parse_pgm(b"P5\n3 2\n255\n\x00"), Err(MapError::BadImage(_))), "truncated raster");
    assert!(matches!(parse_pgm(b"P6\n1 1\n255\n\x00\x00\x00"), Err(MapError::BadImage(_))), "not a PGM");
}

#[test]
fn grid_reads_ros_semantics_bottom_row_first() {
    let house = AnnotatedMap::load(shipped("house")).unwrap();
    let g = &house.grid;
    assert_eq!(g.resolution(), 0.05);
    // The outer wall at x = 0.2 is occupied, the kitchen floor is free, outside the map is not free.
    assert!(!g.is_free(0.2, 3.0));
    assert!(g.is_free(1.5, 2.0));
    assert!(!g.is_free(-1.0, 2.0));
    // Kitchen counter sits at the bottom (y 0.3-0.9): the image's last rows.
    let (cx, cy) = g.cell_of(2.0, 0.6).unwrap();
    assert_eq!(g.cell(cx, cy), Cell::Occupied);
    // A ray from the kitchen towards the outer west wall stops at it: the wall's cells span
    // x 0.10-0.30 (0.15 m centred on x = 0.2, rounded out to whole 5 cm cells).
    let d = g.ray_cast(1.5, 2.0, std::f64::consts::PI, 10.0);
    assert!((d - 1.2).abs() < 0.03, "ray length {d}");
    assert_eq!(g.ray_cast(1.5, 2.0, std::f64::consts::PI, 0.5), 0.5, "capped at max range");
    assert!(!g.line_of_sight((1.5, 2.0), (1.5, 8.0)), "wall between kitchen and corridor");
    assert!(g.line_of_sight((1.5, 2.0), (5.0, 2.0)));
}

#[test]
fn planner_finds_paths_around_walls_and_refuses_walls() {
    let house = AnnotatedMap::load(shipped("house")).unwrap();
    let planner = GridPlanner::new(&house.grid, ROBOT_RADIUS_M);
    let path = planner.plan((1.5, 2.0), (4.0, 10.0)).unwrap();
    assert!(path.len() > 2, "must go through doors, not straight");
    for w in path.windows(2) {
        assert!(planner.segment_fits(w[0], w[1]));
    }
    assert!(socrates_map::path_length(&path) > 8.0);
    assert!(planner.plan((1.5, 2.0), (0.2, 3.0)).is_err(), "goal in a wall");
}

fn load_err(dir: &Path) -> MapError {
    AnnotatedMap::load(dir).expect_err("bad map accepted")
}

#[test]
fn missing_image_is_named() {
    let dir = copy_of("house");
    std::fs::remove_file(dir.path().join("map.pgm")).unwrap();
    match load_err(dir.path()) {
        MapError::MissingImage(p) => assert!(p.ends_with("map.pgm")),
        e => panic!("wrong error {e}"),
    }
}

#[test]
fn polygon_outside_the_grid_is_refused() {
    let dir = copy_of("house");
    edit(dir.path(), "areas.yaml", "[0.3, 0.3]", "[-5.0, 0.3]");
    assert!(matches!(load_err(dir.path()), MapError::PolygonOutsideGrid { label, .. } if label == "kitchen"));
}

#[test]
fn duplicate_labels_are_refused() {
    let dir = copy_of("house");
    edit(dir.path(), "areas.yaml", "label: \"bedroom\"", "label: Kitchen");
    assert!(matches!(load_err(dir.path()), MapError::DuplicateLabel(l) if l == "Kitchen"));
}

#[test]
fn person_inside_a_wall_is_refused() {
    let dir = copy_of("house");
    edit(dir.path(), "scenarios.yaml", "pose: [1.50, 1.50, -1.200]", "pose: [0.20, 3.00, 0.0]");
    assert!(matches!(load_err(dir.path()), MapError::PersonInWall { id, .. } if id == "dad"));
}

#[test]
fn start_in_a_wall_unknown_colour_and_bad_metadata_are_refused() {
    let dir = copy_of("house");
    edit(dir.path(), "scenarios.yaml", "- [12.00, 6.75, 3.142]", "- [6.50, 4.00, 0.0]");
    assert!(matches!(load_err(dir.path()), MapError::StartInWall { id, .. } if id == "dad"));

    let dir = copy_of("house");
    edit(dir.path(), "scenarios.yaml", "upper_colour: white", "upper_colour: chartreuse");
    assert!(matches!(load_err(dir.path()), MapError::BadPerson { .. }));

    let dir = copy_of("house");
    edit(dir.path(), "map.yaml", "resolution: 0.05", "resolution: -1");
    assert!(matches!(load_err(dir.path()), MapError::BadMetadata(_)));

    let dir = copy_of("house");
    edit(dir.path(), "areas.yaml", "areas:", "areas: [oops");
    assert!(matches!(load_err(dir.path()), MapError::Yaml { .. }));
}

#[test]
fn unknown_area_label_is_a_typed_error() {
    let house = AnnotatedMap::load(shipped("house")).unwrap();
    assert!(matches!(house.area("garage"), Err(MapError::UnknownArea(l)) if l == "garage"));
    assert!(house.area("KITCHEN").is_ok(), "labels match case-insensitively");
}

#[test]
fn render_draws_areas_people_and_starts() {
    let house = AnnotatedMap::load(shipped("house")).unwrap();
    let img = socrates_map::render::render(&house, &Default::default(), 20.0);
    assert_eq!((img.width(), img.height()), (320, 240));
    // The dad's disc is drawn in his shirt colour (white-ish) somewhere near his pose.
    let dad = house.scenario.person("dad").unwrap().pose();
    let (px, py) = ((dad.x * 20.0) as u32, ((12.0 - dad.y) * 20.0) as u32);
    let red_ring = (px.saturating_sub(12)..px + 12)
        .flat_map(|x| (py.saturating_sub(12)..py + 12).map(move |y| (x, y)))
        .any(|(x, y)| img.get_pixel(x, y).0 == [220, 20, 20]);
    assert!(red_ring, "target ring missing");
}

/// A 12 × 4 m strip with a corridor `width` metres wide across its middle.
fn corridor_grid(width: f64) -> socrates_map::OccupancyGrid {
    let (w, h, res) = (240usize, 80usize, 0.05);
    let cells = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 * res + res / 2.0, (i / w) as f64 * res + res / 2.0);
            let in_corridor = (y - 2.0).abs() < width / 2.0 && x > 0.1 && x < 11.9;
            if in_corridor {
                Cell::Free
            } else {
                Cell::Occupied
            }
        })
        .collect();
    socrates_map::OccupancyGrid::from_cells(w, h, res, (0.0, 0.0), cells).unwrap()
}

#[test]
fn people_are_passed_at_reduced_clearance_or_asked_to_make_way_never_walls() {
    use socrates_map::{COMFORT_M, PASS_CLEARANCE_M};
    let radius = ROBOT_RADIUS_M + 0.05;
    // Room to pass at a comfortable distance: the path bends away from them.
    let grid = corridor_grid(4.0);
    let planner = GridPlanner::new(&grid, radius).with_people(&[(6.0, 2.0)], 0.25);
    let path = planner.plan((1.0, 2.0), (11.0, 2.0)).unwrap();
    assert!(planner.make_way_point(&path).is_none());
    let closest = path_min_clearance(&planner, &path);
    assert!(closest > 0.8, "{closest}");
    // Nobody is asked to move for a goal: the robot does not stop inside their room.
    assert!(!planner.fits(6.0, 2.4) && planner.fits(6.0, 3.0));
    // A 2.2 m corridor: passed at reduced clearance, not asked.
    let grid = corridor_grid(2.2);
    let planner = GridPlanner::new(&grid, radius).with_people(&[(6.0, 2.0)], 0.25);
    let path = planner.plan((1.0, 2.0), (11.0, 2.0)).unwrap();
    assert!(planner.make_way_point(&path).is_none());
    let closest = path_min_clearance(&planner, &path);
    assert!((PASS_CLEARANCE_M..COMFORT_M).contains(&closest), "{closest}");
    // A 1.2 m corridor: no way past, so the path goes through and says where to ask.
    let grid = corridor_grid(1.2);
    let planner = GridPlanner::new(&grid, radius).with_people(&[(6.0, 2.0)], 0.25);
    let path = planner.plan((1.0, 2.0), (11.0, 2.0)).unwrap();
    let ask = planner.make_way_point(&path).unwrap();
    assert!(ask.0 > 5.0 && ask.0 < 6.0, "{ask:?}");
    // Lengths are metres as if they stepped aside: finite, about the straight line.
    let d = planner.distances_from((1.0, 2.0)).unwrap();
    let (cx, cy) = grid.cell_of(11.0, 2.0).unwrap();
    assert!((d[cy * grid.width() + cx] - 10.0).abs() < 0.2);
    // A robot already beside them (it asked) is not told to ask again on its way out.
    let out = planner.plan((5.6, 2.0), (11.0, 2.0)).unwrap();
    assert!(planner.make_way_point(&out).is_none(), "{out:?}");
}

fn path_min_clearance(p: &GridPlanner, path: &[(f64, f64)]) -> f64 {
    let mut best = f64::INFINITY;
    for w in path.windows(2) {
        for k in 0..=100 {
            let t = f64::from(k) / 100.0;
            best = best.min(p.person_clearance_at(w[0].0 + (w[1].0 - w[0].0) * t, w[0].1 + (w[1].1 - w[0].1) * t));
        }
    }
    best
}

/// A grid built in code and saved as `map_server` files loads back cell for cell (free,
/// occupied and unknown), and its metadata round-trips.
#[test]
fn a_grid_saved_as_map_server_files_loads_back_cell_for_cell() {
    let dir = tempfile::tempdir().unwrap();
    let base =
        socrates_map::OccupancyGrid::from_predicate(40, 30, 0.1, (-1.0, 2.0), |x, y| x > 0.0 && y < 4.0).unwrap();
    let mut cells: Vec<socrates_map::Cell> =
        (0..30).flat_map(|cy| (0..40).map(move |cx| (cx, cy))).map(|(cx, cy)| base.cell(cx, cy)).collect();
    cells[5] = socrates_map::Cell::Unknown;
    let grid = socrates_map::OccupancyGrid::from_cells(40, 30, 0.1, (-1.0, 2.0), cells).unwrap();
    grid.save(dir.path()).unwrap();
    let back = socrates_map::OccupancyGrid::load(&dir.path().join("map.yaml")).unwrap();
    assert_eq!((back.width(), back.height(), back.resolution(), back.origin()), (40, 30, 0.1, (-1.0, 2.0)));
    for cy in 0..30 {
        for cx in 0..40 {
            assert_eq!(back.cell(cx, cy), grid.cell(cx, cy), "cell ({cx}, {cy})");
        }
    }
    assert_eq!(back.cell(5, 0), socrates_map::Cell::Unknown);
    assert!(back.is_free(0.5, 3.0) && !back.is_free(-0.5, 3.0) && !back.is_free(0.5, 4.5));
}
