//! The search commands: `socrates run` (the whole mission in one process), `search` (the
//! service alone), `operator`, `mission` (start one on a running system and follow it), and
//! `eval` (the paper's benchmark).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use socrates_map::{render, AnnotatedMap};
use socrates_proto::{
    now_ns, ApproachMethod, Keys, MissionCommand, MissionEvent, MissionPhase, MissionReply, MissionRequest,
    MissionStatus, RobotState, SearchMethod, Service, Severity,
};
use socrates_runtime::{CancellationToken, Node};
use socrates_search::eval::{self, EvalMap};
use socrates_search::operator::{self, Answerer, SimOperator, TerminalOperator};
use socrates_search::service::{PriorEngine, SearchServiceConfig};

/// What to look for: a scenario person, or free text.
#[derive(Debug, Clone)]
pub struct Target {
    pub appearance: String,
    pub clue: String,
    /// The scenario person id, when known (the sim operator then answers about exactly them).
    pub person: Option<String>,
}

/// Picks the target from the arguments and the map's scenario.
pub fn target(
    map: &AnnotatedMap,
    person: Option<&str>,
    appearance: Option<String>,
    clue: Option<String>,
) -> Result<Target> {
    let scenario_person = match person {
        Some(id) => Some(map.scenario.person(id).with_context(|| {
            let ids: Vec<&str> = map.scenario.people.iter().map(|p| p.id.as_str()).collect();
            format!("no person {id:?} in {} (people: {})", map.name, ids.join(", "))
        })?),
        None if appearance.is_none() && clue.is_none() => map.scenario.people.first(),
        None => None,
    };
    let appearance = appearance.or_else(|| scenario_person.map(|p| p.appearance.clone())).unwrap_or_default();
    let clue = clue.or_else(|| scenario_person.map(|p| p.clue.clone())).unwrap_or_default();
    if appearance.trim().is_empty() || clue.trim().is_empty() {
        bail!("give both --appearance and --clue (or --person ID from the map's scenario)");
    }
    Ok(Target { appearance, clue, person: scenario_person.map(|p| p.id.clone()) })
}

pub fn method(s: &str) -> Result<SearchMethod> {
    eval::parse_method(s)
        .with_context(|| format!("unknown method {s:?} (cow, cow-indirect, knowledge-prior, socrates)"))
}

/// The operator to serve in this process.
pub fn answerer(kind: &str, map: &AnnotatedMap, target: Option<String>) -> Result<Option<Arc<dyn Answerer>>> {
    Ok(match kind {
        "sim" => {
            println!("operator: sim (answers from the simulator's ground truth)");
            Some(Arc::new(SimOperator::new(map, target)))
        }
        "cli" => Some(Arc::new(TerminalOperator)),
        "none" => None,
        other => bail!("unknown operator {other:?} (sim, cli, none)"),
    })
}

/// What a followed mission did.
#[derive(Debug)]
pub struct Followed {
    pub last: Option<MissionStatus>,
    pub trajectory: Vec<(f64, f64)>,
    pub elapsed: Duration,
}

/// Starts a mission on a running search service and prints its events until it ends.
pub async fn start_and_follow(
    node: &Node,
    keys: &Keys,
    request: MissionRequest,
    timeout: Duration,
    shutdown: &CancellationToken,
) -> Result<Followed> {
    let mut events = node.subscriber::<MissionEvent>(keys.mission_events(), 256).await?;
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 256).await?;
    let mut state = node.subscriber::<RobotState>(keys.robot_state(), 64).await?;
    let id = request.mission_id.clone();
    let reply = node
        .query::<MissionCommand, MissionReply>(
            keys.svc_mission(),
            &MissionCommand::Start(request),
            Duration::from_secs(10),
        )
        .await
        .context("starting the mission")?;
    match reply.msg {
        MissionReply::Accepted { .. } => println!("mission {id} accepted"),
        MissionReply::Rejected { reason } => bail!("mission refused: {reason}"),
    }
    let started = Instant::now();
    let deadline = tokio::time::Instant::now() + timeout;
    let mut trajectory = Vec::new();
    let mut last: Option<MissionStatus> = None;
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => {
                let _ = node
                    .query::<MissionCommand, MissionReply>(keys.svc_mission(), &MissionCommand::Cancel { mission_id: id.clone() }, Duration::from_secs(5))
                    .await;
                println!("cancelled");
                break;
            }
            _ = tokio::time::sleep_until(deadline) => {
                let _ = node
                    .query::<MissionCommand, MissionReply>(keys.svc_mission(), &MissionCommand::Cancel { mission_id: id.clone() }, Duration::from_secs(5))
                    .await;
                bail!("the mission did not end within {timeout:?}: cancelled");
            }
            e = events.recv() => {
                let Some(e) = e else { break };
                if e.msg.mission_id == id {
                    let mark = match e.msg.severity { Severity::Info => " ", Severity::Warning => "!", Severity::Error => "E" };
                    println!("{mark} {:6.1}s {:<18} {}", started.elapsed().as_secs_f64(), e.msg.kind, e.msg.message);
                }
            }
            s = status.recv() => {
                let Some(s) = s else { break };
                if s.msg.mission_id != id { continue; }
                let done = matches!(s.msg.phase, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled);
                last = Some(s.msg.clone());
                if done {
                    // Let the final events arrive.
                    let grace = tokio::time::Instant::now() + Duration::from_millis(300);
                    while let Ok(Some(e)) = tokio::time::timeout_at(grace, events.recv()).await {
                        if e.msg.mission_id == id {
                            println!("  {:6.1}s {:<18} {}", started.elapsed().as_secs_f64(), e.msg.kind, e.msg.message);
                        }
                    }
                    break;
                }
            }
            s = state.recv() => {
                if let Some(s) = s {
                    let p = (s.msg.pose.x, s.msg.pose.y);
                    if trajectory.last().is_none_or(|q: &(f64, f64)| (q.0 - p.0).hypot(q.1 - p.1) > 0.05) {
                        trajectory.push(p);
                    }
                }
            }
        }
    }
    Ok(Followed { last, trajectory, elapsed: started.elapsed() })
}

/// Draws a followed mission: trajectory, waypoints, areas shaded by the prior.
pub fn plot(map: &AnnotatedMap, f: &Followed, out: &Path) -> Result<()> {
    let (weights, waypoints, title) = match &f.last {
        Some(s) => (
            s.prior.iter().map(|a| (a.label.clone(), a.probability)).collect(),
            s.waypoints.iter().map(|w| ((w.x, w.y), [30u8, 90, 200])).collect(),
            format!("{}: {:?}, {:.1} m, {} false detections", map.name, s.phase, s.path_length_m, s.false_detections),
        ),
        None => (Vec::new(), Vec::new(), map.name.clone()),
    };
    let overlay = render::Overlay {
        paths: vec![(f.trajectory.clone(), [220, 30, 30])],
        markers: waypoints,
        title: Some(title),
        area_weights: weights,
    };
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    render::render(map, &overlay, 40.0).save(out).with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

pub fn new_request(
    target: &Target,
    map: &AnnotatedMap,
    method: SearchMethod,
    approach: ApproachMethod,
) -> MissionRequest {
    MissionRequest {
        mission_id: format!("m{}", now_ns() / 1_000_000),
        appearance: target.appearance.clone(),
        clue: target.clue.clone(),
        map: map.name.clone(),
        search: method,
        approach,
    }
}

/// Prints the ending and turns failure into an error.
pub fn conclude(f: &Followed, plot_path: &Path) -> Result<()> {
    let Some(s) = &f.last else { bail!("no mission status received") };
    match &s.phase {
        MissionPhase::Succeeded => {
            println!(
                "found the person: {:.1} m driven, {} false detection(s), {:.0} s; trajectory plot -> {}",
                s.path_length_m,
                s.false_detections,
                f.elapsed.as_secs_f64(),
                plot_path.display()
            );
            Ok(())
        }
        other => {
            bail!("mission ended {other:?} after {:.1} m; trajectory plot -> {}", s.path_length_m, plot_path.display())
        }
    }
}

/// Starts the search service and, when asked, an operator, in this process.
pub fn spawn_search(
    session: &zenoh::Session,
    keys: &Keys,
    maps_dir: PathBuf,
    operator_timeout: Duration,
    shutdown: &CancellationToken,
) -> tokio::task::JoinHandle<Result<(), socrates_runtime::RuntimeError>> {
    let priors = PriorEngine::from_env();
    let mut cfg = SearchServiceConfig::new(maps_dir);
    cfg.operator_timeout = operator_timeout;
    tokio::spawn(socrates_search::service::run(session.clone(), keys.clone(), cfg, priors, shutdown.clone()))
}

pub fn spawn_operator(
    session: &zenoh::Session,
    keys: &Keys,
    answerer: Arc<dyn Answerer>,
    shutdown: &CancellationToken,
) -> tokio::task::JoinHandle<Result<(), socrates_runtime::RuntimeError>> {
    tokio::spawn(operator::serve(session.clone(), keys.clone(), answerer, shutdown.clone()))
}

/// Waits for the services a mission needs.
pub async fn wait_for_services(node: &Node, services: &[Service]) -> Result<()> {
    for s in services {
        node.wait_for(*s, Duration::from_secs(15))
            .await
            .with_context(|| format!("the {} service did not start", s.name()))?;
    }
    Ok(())
}

/// `socrates eval`.
pub async fn eval(
    maps: &[PathBuf],
    methods: &[SearchMethod],
    out: &Path,
    seed: u64,
    threads: usize,
    plots: bool,
) -> Result<eval::Results> {
    let priors = PriorEngine::from_env();
    let mut loaded = Vec::new();
    for dir in maps {
        let mut m = EvalMap::load(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        let people: Vec<(String, String)> =
            m.map.scenario.people.iter().map(|p| (p.id.clone(), p.clue.clone())).collect();
        for (id, clue) in people {
            let report = priors.prior(&m.map, &clue).await;
            for w in &report.warnings {
                eprintln!("warning: {}: {id}: {w}", m.map.name);
            }
            m.priors.insert(id, report.prior);
        }
        loaded.push(m);
    }
    let specs: Vec<eval::EpisodeSpec> = loaded.iter().enumerate().flat_map(|(i, m)| m.specs(i, methods)).collect();
    anyhow::ensure!(!specs.is_empty(), "no episodes: the maps' scenarios list no people with start poses");
    let noise = socrates_perception::OracleNoise { seed, ..Default::default() };
    let pb = ProgressBar::new(specs.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed} {wide_msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, eval::Episode)>> = Mutex::new(Vec::new());
    let grids: Vec<socrates_map::OccupancyGrid> = loaded.iter().map(eval::planning_grid).collect();
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| {
                let planners: Vec<_> = grids.iter().map(eval::planner).collect();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = specs.get(i) else { break };
                    let e = eval::run_episode(&loaded[spec.map], spec, noise, &planners[spec.map]);
                    pb.set_message(format!("{} {} {}", e.map, e.person, e.method));
                    pb.inc(1);
                    results.lock().unwrap_or_else(|p| p.into_inner()).push((i, e));
                }
            });
        }
    });
    pb.finish_and_clear();
    let mut episodes = results.into_inner().unwrap_or_else(|p| p.into_inner());
    episodes.sort_by_key(|(i, _)| *i);
    let episodes: Vec<eval::Episode> = episodes.into_iter().map(|(_, e)| e).collect();
    let names: Vec<String> = loaded.iter().map(|m| m.map.name.clone()).collect();
    let results = eval::summarise(&names, methods, &episodes, noise);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json = serde_json::to_string_pretty(&results)?;
    std::fs::write(out.join("results.json"), &json)?;
    let table = eval::table(&results);
    std::fs::write(out.join("results.md"), &table)?;
    std::fs::write(out.join("episodes.csv"), eval::csv(&episodes))?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs)?;
    for e in &episodes {
        let name = format!("{}_{}_{}_{}.log", e.map, e.person, e.start, e.method);
        std::fs::write(logs.join(name), e.log.join("\n") + "\n")?;
    }
    if plots {
        let dir = out.join("trajectories");
        std::fs::create_dir_all(&dir)?;
        let refs: Vec<&EvalMap> = loaded.iter().collect();
        for (name, img) in eval::trajectory_plots(&refs, &episodes) {
            img.save(dir.join(&name)).with_context(|| format!("writing {name}"))?;
        }
    }
    println!("{table}");
    println!(
        "{} episodes in {:.1} s -> {}/results.json, results.md, episodes.csv{}",
        episodes.len(),
        started.elapsed().as_secs_f64(),
        out.display(),
        if plots { ", trajectories/" } else { "" }
    );
    Ok(results)
}
