//! Generated buildings: every venue makes maps that load, render and can be searched (every
//! target reachable from its starts, people in the way included), deterministically.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use socrates_map::generate::{generate, GenerateOptions};
use socrates_map::venue::{self, Split, Venue, MIN_CLUES_PER_AREA};
use socrates_map::{render, AnnotatedMap, GridPlanner, ROBOT_RADIUS_M};

fn venues_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/venues")
}

#[test]
fn the_venue_banks_cover_ten_venues_with_eight_clues_of_four_kinds_per_area_and_both_splits() {
    let venues = Venue::load_dir(&venues_dir()).unwrap();
    assert!(venues.len() >= 10, "{} venues", venues.len());
    assert!(venues.iter().any(|v| v.split == Split::Tune) && venues.iter().any(|v| v.split == Split::Holdout));
    for v in &venues {
        assert!(v.areas.len() >= 8, "{}: {} areas", v.venue, v.areas.len());
        for a in &v.areas {
            let c = &a.clues;
            assert!(c.all().count() >= MIN_CLUES_PER_AREA, "{} / {}", v.venue, a.label);
            assert!(
                [&c.role, &c.activity, &c.both, &c.indirect].iter().all(|k| !k.is_empty()),
                "{} / {}: every kind",
                v.venue,
                a.label
            );
        }
    }
    let cases = venue::clue_cases(&venues);
    assert_eq!(cases.len(), venues.iter().map(|v| v.areas.iter().map(|a| a.clues.all().count()).sum::<usize>()).sum());
}

#[test]
fn the_shipped_clue_csv_is_the_venue_banks() {
    let venues = Venue::load_dir(&venues_dir()).unwrap();
    let shipped = venue::read_cases(&venues_dir().join("clues.csv")).unwrap();
    assert_eq!(shipped, venue::clue_cases(&venues), "regenerate: socrates map clue-cases --out maps/venues/clues.csv");
}

#[test]
fn every_venue_generates_a_map_that_loads_renders_and_can_be_searched() {
    for v in Venue::load_dir(&venues_dir()).unwrap() {
        let opts = GenerateOptions { seed: 3, ..Default::default() };
        let g = generate(&v, &opts).unwrap();
        // Deterministic: the same seed gives the same bytes, another seed another building.
        let again = generate(&v, &opts).unwrap();
        assert_eq!((g.pgm.clone(), g.scenarios_yaml.clone()), (again.pgm, again.scenarios_yaml), "{}", v.venue);
        let other = generate(&v, &GenerateOptions { seed: 4, ..Default::default() }).unwrap();
        assert_ne!(g.scenarios_yaml, other.scenarios_yaml, "{}", v.venue);

        let dir = tempfile::tempdir().unwrap();
        g.write(dir.path()).unwrap();
        let map = AnnotatedMap::load(dir.path()).unwrap_or_else(|e| panic!("{}: {e}", v.venue));
        let img = render::render(&map, &render::Overlay::default(), 10.0);
        assert!(img.width() > 200 && img.height() > 100);
        assert_eq!(map.areas.len(), 8, "{}", v.venue);
        assert_eq!(map.place(), v.place);
        assert_eq!(map.scenario.people.len(), 6);
        // Look-alikes and people in the corridor.
        assert!(map.scenario.distractors.len() >= 2, "{}", v.venue);
        let everyone: Vec<(f64, f64)> = map.scenario.everyone().map(|p| (p.pose().x, p.pose().y)).collect();
        let in_no_area =
            map.scenario.distractors.iter().filter(|d| map.area_at(d.pose().x, d.pose().y).is_none()).count();
        assert!(in_no_area >= 1, "{}: nobody stands in the corridor or a doorway", v.venue);

        let planner = GridPlanner::new(&map.grid, ROBOT_RADIUS_M + 0.05).with_people(&everyone, 0.25);
        let mut longest: f64 = 0.0;
        for p in &map.scenario.people {
            let area = map.area_at(p.pose().x, p.pose().y).unwrap_or_else(|| panic!("{} {} in no area", v.venue, p.id));
            let bank = v.areas.iter().find(|a| a.label == area.label).unwrap();
            assert!(
                bank.clues.all().any(|(_, c)| c == p.clue),
                "{}: {:?} is not from {}'s bank",
                v.venue,
                p.clue,
                area.label
            );
            assert!(p.appearance.starts_with("wearing a "), "{}", p.appearance);
            let starts = p.starts();
            assert_eq!(starts.len(), 2);
            let dist = planner.distances_from((p.pose().x, p.pose().y)).unwrap();
            for s in starts {
                let (cx, cy) = map.grid.cell_of(s.x, s.y).unwrap();
                let d = dist[cy * map.grid.width() + cx];
                assert!(d.is_finite() && d >= 8.0, "{} {}: start {d} m away", v.venue, p.id);
                longest = longest.max(d);
            }
        }
        let budget = map.scenario.budget.path_length_m;
        // 2.5 × the longest shortest path (rounded up; the written poses are rounded to 1 cm).
        assert!((budget - 2.5 * longest).abs() <= 1.0, "{}: budget {budget}, longest {longest}", v.venue);
    }
}

#[test]
fn an_unknown_or_empty_venue_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.yaml"), "venue: tiny\nsplit: tune\nplace: shed\nareas: []\n").unwrap();
    let err = Venue::load(&dir.path().join("tiny.yaml")).unwrap_err();
    assert!(err.to_string().contains("at least 3 areas"), "{err}");
    std::fs::write(dir.path().join("bad.yaml"), "venue: bad\nsplit: sideways\nplace: shed\nareas: []\n").unwrap();
    assert!(Venue::load(&dir.path().join("bad.yaml")).unwrap_err().to_string().contains("split"));
}
