//! The approach evaluation on the shipped demonstrations: the acceptance criteria for
//! the hybrid method, and the contrast with the baseline.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use socrates_approach::eval::{evaluate, summarise, Side, World, BODY_RADIUS_M};
use socrates_approach::exec::ApproachConfig;
use socrates_approach::kd::{synthetic_answers, ANSWERS_PER_CAPTION};
use socrates_approach::kdmrl::learn;
use socrates_approach::{expert, DemoSet, KdmrlParams, Method, StateGrid};

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/approach/demonstrations.json")
}

#[test]
fn the_shipped_demonstrations_are_the_scripted_experts_and_say_they_are_synthetic() {
    let set = DemoSet::load(&shipped()).unwrap();
    assert!(set.synthetic && set.source.starts_with("SYNTHETIC"));
    let fresh = expert::demonstration_set(9, 7);
    assert_eq!(set.source, fresh.source);
    assert_eq!(set.demonstrations.len(), fresh.demonstrations.len());
    for (a, b) in set.demonstrations.iter().zip(&fresh.demonstrations) {
        assert!(
            a.id == b.id && a.gaze == b.gaze && a.states.len() == b.states.len(),
            "{} differs: regenerate with `socrates approach demos`",
            a.id
        );
        let worst = a
            .states
            .iter()
            .zip(&b.states)
            .map(|(p, q)| (p.x - q.x).abs().max((p.theta - q.theta).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "{} differs by {worst}", a.id);
    }
}

#[test]
fn hybrid_stops_within_reach_front_with_gaze_side_without_and_slows_down() {
    let set = DemoSet::load(&shipped()).unwrap();
    let learned = learn(&set, &StateGrid::paper(), &KdmrlParams::default()).unwrap();
    let caption = "a person standing in an open room";
    let answers = [
        Some(synthetic_answers(caption, false, ANSWERS_PER_CAPTION, 0)),
        Some(synthetic_answers(caption, true, ANSWERS_PER_CAPTION, 0)),
    ];
    let eval = evaluate(&learned, answers, "synthetic", &Method::ALL, &ApproachConfig::default(), World::Open, |_| {});
    for run in eval.runs.iter().filter(|r| r.metrics.method == Method::Hybrid) {
        let m = &run.metrics;
        assert!(m.arrived && m.final_distance_m <= 0.6, "{m:?}");
        assert!(m.closest_pass_m >= 0.5 - 1e-6, "{m:?}");
        assert_eq!(m.side, if m.gaze { Side::Front } else { Side::Side }, "{m:?}");
        // Slow over the last metre (it enters it decelerating, so a run may average a little
        // over 0.2 m/s; the baseline arrives at 0.47).
        assert!(m.speed_last_metre < 0.25, "{m:?}");
        assert!(m.facing_error_deg <= 20.1, "{m:?}");
    }
    let summary = summarise(&eval.runs);
    let of = |method| summary.iter().find(|s| s.method == method).unwrap();
    // The baseline arrives too, but straight and fast, and at the back when started behind.
    assert_eq!(of(Method::Baseline).arrived, 12);
    assert!(of(Method::Baseline).mean_speed_last_metre > 0.4);
    assert!(of(Method::Baseline).side_when_not.0 < of(Method::Hybrid).side_when_not.0);
    // Smooth near a person: at most one heading reversal per run on average (it was 1.5 when
    // the robot followed FMT*'s zigzag), and no crawl from two or three metres out (it was
    // 21.6 s, then 16.2 s while the advice's speed was read from its blurred reward).
    let hybrid = of(Method::Hybrid);
    assert!(hybrid.mean_speed_last_metre <= 0.2, "{hybrid:?}");
    assert!(hybrid.mean_reversals <= 1.0, "{hybrid:?}");
    assert!(hybrid.mean_time_s < 1.6 * of(Method::Baseline).mean_time_s, "{hybrid:?}");
}

#[test]
fn without_advice_kd_is_skipped_and_hybrid_is_the_learned_reward() {
    let set = DemoSet::load(&shipped()).unwrap();
    let learned = learn(&set, &StateGrid::paper(), &KdmrlParams::default()).unwrap();
    let eval = evaluate(&learned, [None, None], "none", &Method::ALL, &ApproachConfig::default(), World::Open, |_| {});
    assert!(eval.runs.iter().all(|r| r.metrics.method != Method::Kd));
    assert_eq!(eval.rewards[1].hybrid, eval.rewards[1].lfd);
    // Answers with no keywords: the same fallback.
    let junk = Some(vec!["I am a language model.".to_owned()]);
    let eval = evaluate(
        &learned,
        [junk.clone(), junk],
        "junk",
        &[Method::Hybrid],
        &ApproachConfig::default(),
        World::Open,
        |_| {},
    );
    assert_eq!(eval.rewards[0].hybrid, eval.rewards[0].lfd);
    assert!(eval.rewards[0].kd.is_none());
}

/// In a room with furniture (a wall 1.3 m behind the person, a table, a chair, a plant) every
/// method still arrives from every start, within reach, facing the person, without its footprint
/// touching anything: from behind the wall it goes round an end (the planner widens its box when
/// no path fits the first one), and from the right it goes round the chair that stands on the
/// straight line. The hybrid still ends in front with gaze and at a side without.
#[test]
fn in_a_cluttered_room_every_method_arrives_without_touching_anything() {
    let set = DemoSet::load(&shipped()).unwrap();
    let learned = learn(&set, &StateGrid::paper(), &KdmrlParams::default()).unwrap();
    let caption = "a person standing in a room with a table and a chair";
    let answers = [
        Some(synthetic_answers(caption, false, ANSWERS_PER_CAPTION, 0)),
        Some(synthetic_answers(caption, true, ANSWERS_PER_CAPTION, 0)),
    ];
    let eval =
        evaluate(&learned, answers, "synthetic", &Method::ALL, &ApproachConfig::default(), World::Cluttered, |_| {});
    assert_eq!(eval.runs.len(), 48);
    for run in &eval.runs {
        let m = &run.metrics;
        assert!(m.arrived && m.final_distance_m <= 0.6 && m.facing_error_deg <= 20.1, "{m:?}");
        assert!(m.closest_pass_m >= 0.5 - 1e-6, "{m:?}");
        // The planner keeps 5 cm between body and furniture; following it, at most 1 cm of that is spent.
        let clearance = m.obstacle_clearance_m.unwrap();
        assert!(clearance >= 0.04, "the body came within {clearance:.3} m of an obstacle: {m:?}");
        if m.scenario == "nogaze+180" {
            // Round the wall's end (1.6 m + the footprint to the side): far longer than the 4.4 m line.
            assert!(m.path_length_m > 6.0, "{m:?}");
        }
        if m.method == Method::Hybrid {
            assert_eq!(m.side, if m.gaze { Side::Front } else { Side::Side }, "{m:?}");
        }
    }
    let baseline_right =
        eval.runs.iter().find(|r| r.metrics.method == Method::Baseline && r.metrics.scenario == "nogaze-90").unwrap();
    assert!(
        baseline_right.metrics.path_length_m > 4.5,
        "the baseline drove through the chair: {:?}",
        baseline_right.metrics
    );
    // Every sample, not only the one the metric kept: the body never touches anything.
    let discs = World::Cluttered.discs();
    assert!(eval
        .runs
        .iter()
        .flat_map(|r| &r.samples)
        .all(|s| World::clearance(&discs, s.1.x, s.1.y, BODY_RADIUS_M) > 0.0));
}
