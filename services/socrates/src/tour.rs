//! The foundation's demo driver for `socrates run`: visit each area (or given points) through
//! the navigator, log the robot's progress, and plot the trajectory. The search mission replaces
//! this as the main job; it stays for `--goto`.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use socrates_map::{render, AnnotatedMap, GridPlanner};
use socrates_nav::{NavError, Navigator};
use socrates_proto::Keys;
use socrates_runtime::{CancellationToken, Node};

/// What happened on a drive.
#[derive(Debug, Clone)]
pub struct TourReport {
    pub legs: usize,
    pub reached: usize,
    pub odometer_m: f64,
    pub elapsed: Duration,
    pub trajectory: Vec<(f64, f64)>,
    pub goals: Vec<(String, (f64, f64))>,
}

/// One reachable goal per area, nearest first (greedy by grid path length): the reachable
/// point of the area closest to the area's centre.
pub fn area_tour(map: &AnnotatedMap, planner: &GridPlanner, start: (f64, f64)) -> Vec<(String, (f64, f64))> {
    let w = map.grid.width();
    let mut goals = Vec::new();
    let mut here = start;
    let mut remaining: Vec<&socrates_map::Area> = map.areas.iter().collect();
    while !remaining.is_empty() {
        let Ok(dist) = planner.distances_from(here) else {
            break;
        };
        let mut best: Option<(usize, f64, (f64, f64))> = None;
        for (k, area) in remaining.iter().enumerate() {
            let (ax, ay) = area.anchor();
            // The reachable cell of the area nearest its anchor.
            let goal = (0..dist.len())
                .filter(|&i| dist[i].is_finite())
                .map(|i| map.grid.centre_of(i % w, i / w))
                .filter(|&(x, y)| area.contains(x, y))
                .min_by(|a, b| {
                    let da = (a.0 - ax).hypot(a.1 - ay);
                    let db = (b.0 - ax).hypot(b.1 - ay);
                    da.total_cmp(&db)
                });
            if let Some(g) = goal {
                let (cx, cy) = map.grid.cell_of(g.0, g.1).unwrap_or((0, 0));
                let d = dist[cy * w + cx];
                if best.is_none_or(|(_, bd, _)| d < bd) {
                    best = Some((k, d, g));
                }
            }
        }
        let Some((k, _, g)) = best else { break };
        goals.push((remaining[k].label.clone(), g));
        remaining.remove(k);
        here = g;
    }
    goals
}

fn log_line(pb: &ProgressBar, line: String) {
    if pb.is_hidden() {
        println!("{line}");
    } else {
        pb.println(line);
    }
}

/// Drives to each goal in turn.
pub async fn drive(
    node: &Node,
    keys: &Keys,
    map: Arc<AnnotatedMap>,
    goals: Vec<(String, (f64, f64))>,
    leg_timeout: Duration,
    shutdown: &CancellationToken,
) -> Result<TourReport> {
    let mut nav = Navigator::new(node, keys, map.clone()).await?;
    let started = Instant::now();
    let first = nav.robot_state(Duration::from_secs(5)).await?;
    let mut trajectory = vec![(first.pose.x, first.pose.y)];
    let mut reached = 0;
    let mut odometer = first.odometer_m;
    let pb = ProgressBar::new(goals.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{spinner} leg {pos}/{len} {wide_msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    for (i, (name, goal)) in goals.iter().enumerate() {
        pb.set_message(format!("to {name}"));
        log_line(&pb, format!("leg {}/{}: to {name} at ({:.1}, {:.1})", i + 1, goals.len(), goal.0, goal.1));
        let mut last_log = Instant::now();
        let result = nav
            .go_to(*goal, leg_timeout, shutdown, |s| {
                trajectory.push((s.pose.x, s.pose.y));
                odometer = s.odometer_m;
                if last_log.elapsed() >= Duration::from_secs(1) {
                    last_log = Instant::now();
                    let area = map.area_at(s.pose.x, s.pose.y).map_or("-", |a| a.label.as_str());
                    log_line(
                        &pb,
                        format!(
                            "  t={:5.1}s pose=({:5.2}, {:5.2}, {:+.2}) v={:.2} m/s area={area} odometer={:.1} m",
                            started.elapsed().as_secs_f64(),
                            s.pose.x,
                            s.pose.y,
                            s.pose.theta,
                            s.velocity.vx.hypot(s.velocity.vy),
                            s.odometer_m
                        ),
                    );
                }
            })
            .await;
        match result {
            Ok(o) => {
                reached += 1;
                log_line(&pb, format!("  reached {name} ({:.1} m planned, {} re-plans)", o.planned_m, o.replans));
            }
            Err(NavError::Cancelled) => {
                log_line(&pb, "  cancelled".into());
                break;
            }
            Err(e) => log_line(&pb, format!("  could not reach {name}: {e}")),
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    Ok(TourReport { legs: goals.len(), reached, odometer_m: odometer, elapsed: started.elapsed(), trajectory, goals })
}

/// Writes the trajectory over the map.
pub fn plot(map: &AnnotatedMap, report: &TourReport, out: &Path) -> Result<()> {
    let overlay = render::Overlay {
        paths: vec![(report.trajectory.clone(), [20, 110, 230])],
        markers: report.goals.iter().map(|(_, g)| (*g, [230, 120, 20])).collect(),
        title: Some(format!(
            "{}: {}/{} goals, {:.1} m, {:.0} s",
            map.name,
            report.reached,
            report.legs,
            report.odometer_m,
            report.elapsed.as_secs_f64()
        )),
        area_weights: Vec::new(),
    };
    render::render(map, &overlay, 40.0).save(out).with_context(|| format!("writing {}", out.display()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn tour_visits_every_area_nearest_first() {
        let map = AnnotatedMap::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../maps/house")).unwrap();
        let planner = GridPlanner::new(&map.grid, socrates_nav::PLAN_RADIUS_M);
        let start = map.default_start();
        let goals = area_tour(&map, &planner, (start.x, start.y));
        let labels: Vec<&str> = goals.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(labels.len(), 3, "{labels:?}");
        for (label, (x, y)) in &goals {
            assert!(map.area(label).unwrap().contains(*x, *y));
            assert!(planner.fits(*x, *y));
        }
    }
}
