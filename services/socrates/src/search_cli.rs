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

use crate::cli::{EvalArgs, MissionArgs, OperatorArgs, SearchArgs};
use socrates_search::operator::{self, Answerer, SimOperator, TerminalOperator};
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::eval::{self, EvalMap};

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

/// The operator to serve in this process; `live` says where the simulator's people are now
/// (they may walk), else the sim operator goes by the scenario's poses.
pub fn answerer(
    kind: &str,
    map: &AnnotatedMap,
    target: Option<String>,
    live: Option<socrates_search::operator::WhereEveryoneIs>,
) -> Result<Option<Arc<dyn Answerer>>> {
    Ok(match kind {
        "sim" => {
            println!("operator: sim (answers from the simulator's ground truth)");
            let operator = SimOperator::new(map, target);
            Some(Arc::new(match live {
                Some(now) => operator.live(now),
                None => operator,
            }))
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
    /// The mission's events, as printed.
    pub events: usize,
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
    let mut printed = 0;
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
                    printed += 1;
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
                            printed += 1;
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
    Ok(Followed { last, trajectory, elapsed: started.elapsed(), events: printed })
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
/// `socrates search`: the search service alone.
pub async fn serve(args: SearchArgs) -> Result<()> {
    let keys = crate::cli::keys(&args.net)?;
    let session = args.net.open_session().await?;
    let mut cfg = SearchServiceConfig::new(args.maps);
    cfg.operator_timeout = Duration::from_secs(args.operator_timeout_s);
    // Missions name their own maps: the recording has no /map.
    let recording = match args.record {
        Some(path) => Some(crate::ros2_cli::start_recorder(session.clone(), keys.clone(), path, None).await?),
        None => None,
    };
    let served =
        socrates_search::service::run(session, keys, cfg, PriorEngine::from_env(), socrates_runtime::shutdown_signal())
            .await;
    if let Some(r) = recording {
        crate::ros2_cli::finish_recorder(r).await?;
    }
    served?;
    Ok(())
}

/// `socrates operator`: answer "is this the person?" from the sim's ground truth or a terminal.
pub async fn operator(args: OperatorArgs) -> Result<()> {
    let keys = crate::cli::keys(&args.net)?;
    let answerer: Arc<dyn Answerer> = match (args.sim, args.cli) {
        (Some(map), false) => {
            let map = AnnotatedMap::load(crate::cli::resolve_map(&map)?)?;
            println!("operator: sim (answers from the {} scenario's ground truth)", map.name);
            Arc::new(SimOperator::new(&map, args.target))
        }
        (None, true) => Arc::new(TerminalOperator),
        _ => bail!("give --sim MAP or --cli"),
    };
    let session = args.net.open_session().await?;
    operator::serve(session, keys, answerer, socrates_runtime::shutdown_signal()).await?;
    Ok(())
}

/// `socrates mission`: start a mission on a running system and follow it.
pub async fn mission(args: MissionArgs) -> Result<()> {
    let keys = crate::cli::keys(&args.net)?;
    let map = AnnotatedMap::load(crate::cli::resolve_map(&args.map)?)?;
    let who = args.who;
    let target = target(&map, who.person.as_deref(), who.appearance, who.clue)?;
    let method = SearchMethod::from(args.method);
    let session = args.net.open_session().await?;
    let node = Node::new(session, keys.clone(), Service::Cli);
    wait_for_services(&node, &[Service::Search]).await?;
    let shutdown = socrates_runtime::shutdown_signal();
    let request = new_request(&target, &map, method, ApproachMethod::Hybrid);
    let followed = start_and_follow(&node, &keys, request, Duration::from_secs(args.timeout_s), &shutdown).await?;
    let plot = args.out.join("mission.png");
    self::plot(&map, &followed, &plot)?;
    conclude(&followed, &plot)
}

/// `socrates eval`: on the given maps, or on generated buildings.
pub async fn eval_cmd(args: EvalArgs) -> Result<()> {
    let methods: Vec<SearchMethod> = args.methods.into_iter().map(Into::into).collect();
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
    let seeds: Vec<u64> = (args.seed..args.seed.saturating_add(args.seeds)).collect();
    let out = &args.out;
    let world = EvalWorld { oracle_llm: args.oracle_llm, moving: args.moving, remember_by_appearance: args.reid };
    match args.generated {
        Some(n) => {
            let made = crate::map_cli::generate_set(&args.venue_dir, n, &args.venues, args.split, &out.join("maps"))?;
            let dirs: Vec<PathBuf> = made.iter().map(|m| m.dir.clone()).collect();
            // Hundreds of trajectory plots help nobody: only with --no-plots unset and few maps.
            let plots = !args.no_plots && dirs.len() <= 4;
            let (_, episodes) = eval(&dirs, &methods, out, &seeds, threads, plots, world).await?;
            crate::map_cli::report_generated(&methods, &episodes, &made, out)?;
        }
        None => {
            let maps: Vec<PathBuf> = args.maps.iter().map(|m| crate::cli::resolve_map(m)).collect::<Result<_>>()?;
            eval(&maps, &methods, out, &seeds, threads, !args.no_plots, world).await?;
        }
    }
    Ok(())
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

/// What the benchmark's world is like beyond its maps.
#[derive(Debug, Clone, Copy, Default)]
pub struct EvalWorld {
    /// Diagnostic: an LLM prior that always names the target's area.
    pub oracle_llm: bool,
    /// People walk (`--moving`).
    pub moving: bool,
    /// The search also remembers rejected people by appearance (`--reid`).
    pub remember_by_appearance: bool,
}

/// `socrates eval`.
pub async fn eval(
    maps: &[PathBuf],
    methods: &[SearchMethod],
    out: &Path,
    seeds: &[u64],
    threads: usize,
    plots: bool,
    world: EvalWorld,
) -> Result<(eval::Results, Vec<eval::Episode>)> {
    let EvalWorld { oracle_llm, moving, remember_by_appearance } = world;
    anyhow::ensure!(!seeds.is_empty(), "no noise seeds to run");
    let priors = PriorEngine::from_env();
    let mut loaded = Vec::new();
    for dir in maps {
        let mut m = EvalMap::load_with(dir, moving).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        m.remember_by_appearance = remember_by_appearance;
        let people: Vec<(String, String)> =
            m.map.scenario.people.iter().map(|p| (p.id.clone(), p.clue.clone())).collect();
        for (id, clue) in people {
            if oracle_llm {
                m.priors.insert(id.clone(), oracle_llm_prior(&priors, &m, &id)?);
                continue;
            }
            let report = priors.prior(&m.map, &clue).await;
            for w in &report.warnings {
                eprintln!("warning: {}: {id}: {w}", m.map.name);
            }
            m.priors.insert(id, report.prior);
        }
        loaded.push(m);
    }
    let specs: Vec<eval::EpisodeSpec> =
        loaded.iter().enumerate().flat_map(|(i, m)| m.specs(i, methods, seeds)).collect();
    anyhow::ensure!(!specs.is_empty(), "no episodes: the maps' scenarios list no people with start poses");
    let noise = socrates_sim::OracleNoise { seed: seeds[0], ..Default::default() };
    let pb = ProgressBar::new(specs.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed} {wide_msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, eval::Episode)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| {
                let planners: Vec<_> = loaded.iter().map(eval::planner).collect();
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
    let mut table = eval::table(&results);
    // How often the operator was asked, per method: what a memory of who was judged saves.
    table += &format!(
        "\nQuestions per episode{}: {}\n",
        if moving { " (people walk)" } else { "" },
        results
            .methods
            .iter()
            .map(|m| {
                let of: Vec<&eval::Episode> = episodes.iter().filter(|e| &e.method == m).collect();
                let q = of.iter().map(|e| f64::from(e.questions)).sum::<f64>() / of.len().max(1) as f64;
                format!("{m} {q:.2}")
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    if moving {
        table =
            format!("People walk: routes as written, everyone else wanders about their area (--moving).\n\n{table}");
    }
    if remember_by_appearance {
        table = format!("Rejected people remembered by appearance too (--reid).\n\n{table}");
    }
    std::fs::write(out.join("results.md"), &table)?;
    std::fs::write(out.join("episodes.csv"), eval::csv(&episodes))?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs)?;
    for e in &episodes {
        let seed = if seeds.len() > 1 { format!("_s{}", e.seed) } else { String::new() };
        let name = format!("{}_{}_{}_{}{seed}.log", e.map, e.person, e.start, e.method);
        std::fs::write(logs.join(name), e.log.join("\n") + "\n")?;
    }
    if plots {
        let dir = out.join("trajectories");
        std::fs::create_dir_all(&dir)?;
        let refs: Vec<&EvalMap> = loaded.iter().collect();
        // One figure per person and start: the first seed's paths.
        let first: Vec<eval::Episode> = episodes.iter().filter(|e| e.seed == seeds[0]).cloned().collect();
        for (name, img) in eval::trajectory_plots(&refs, &first) {
            img.save(dir.join(&name)).with_context(|| format!("writing {name}"))?;
        }
        if seeds.len() > 1 {
            std::fs::write(out.join("spl_by_seed.svg"), spl_by_seed_svg(&results))?;
        }
    }
    println!("{table}");
    println!(
        "{} episodes in {:.1} s -> {}/results.json, results.md, episodes.csv{}",
        episodes.len(),
        started.elapsed().as_secs_f64(),
        out.display(),
        match (plots, seeds.len() > 1) {
            (true, true) => ", trajectories/, spl_by_seed.svg",
            (true, false) => ", trajectories/",
            _ => "",
        }
    );
    Ok((results, episodes))
}

/// A diagnostic: the LLM prior when every one of the M answers names the person's true area
/// (the search's bound with a perfect language model; the named-area path of the real prior).
fn oracle_llm_prior(priors: &PriorEngine, m: &EvalMap, id: &str) -> Result<socrates_search::prior::Prior> {
    let emb = priors.embedder.as_ref().context("--oracle-llm needs SOCRATES_EMBEDDINGS")?;
    let pose = m.map.scenario.person(id).context("no such person")?.pose();
    let truth = m.map.area_at(pose.x, pose.y).with_context(|| format!("{id} stands in no area"))?;
    let answers = vec![format!("X is most likely in the {}.", truth.label); socrates_search::prior::ANSWERS_M];
    Ok(socrates_search::prior::from_answers(emb, &m.map.labels(), &answers, &priors.calibration)?)
}

/// Each method's SPL per noise seed (dots), its mean and a 95 % interval (± 1.96 standard
/// errors over seeds), with the paper's SPL as a dashed mark.
pub fn spl_by_seed_svg(r: &eval::Results) -> String {
    use socrates_approach::svg::{Panel, Svg};
    let n = r.methods.len().max(1) as f64;
    let panel = Panel { x: (0.0, n), y: (0.0, 1.0), origin: (60.0, 40.0), size: (130.0 * n, 300.0) };
    let mut svg = Svg::new(panel.size.0 + 90.0, 400.0);
    let seeds = r.seeds.len();
    for k in 0..=10 {
        let v = f64::from(k) / 10.0;
        svg.polyline(&panel, &[(0.0, v), (n, v)], if k == 0 || k == 10 { "#444444" } else { "#e0e0e0" }, 1.0);
        let (u, y) = panel.px(0.0, v);
        svg.text(u - 6.0, y + 4.0, 11.0, "end", &format!("{v:.1}"));
    }
    svg.polyline(&panel, &[(0.0, 0.0), (0.0, 1.0)], "#444444", 1.0);
    svg.polyline(&panel, &[(n, 0.0), (n, 1.0)], "#444444", 1.0);
    let (u, y) = panel.px(n / 2.0, 1.0);
    svg.text(
        u,
        y - 12.0,
        13.0,
        "middle",
        &format!("SPL per noise seed ({seeds} seeds): mean, 95 % interval; paper dashed"),
    );
    for (i, m) in r.methods.iter().enumerate() {
        let centre = i as f64 + 0.5;
        let (u, y0) = panel.px(centre, 0.0);
        svg.text(u, y0 + 18.0, 12.0, "middle", m);
        let Some(sp) = r.spread.get(m) else { continue };
        // The trajectory plots' colours, so a method looks the same in every figure.
        let [red, green, blue] = eval::method_colour(m);
        let colour = &format!("#{red:02x}{green:02x}{blue:02x}");
        for (k, v) in sp.spl.iter().enumerate() {
            let jitter = (k as f64 / sp.spl.len().max(1) as f64 - 0.5) * 0.5;
            svg.circle(&panel, centre + jitter, *v, 3.0, colour, "none");
        }
        let mean = r.overall.get(m).map_or(0.0, |x| x.spl);
        let half = 1.96 * sp.spl_se.unwrap_or(0.0);
        svg.polyline(&panel, &[(centre - 0.3, mean), (centre + 0.3, mean)], colour, 3.0);
        svg.polyline(&panel, &[(centre, (mean - half).max(0.0)), (centre, (mean + half).min(1.0))], colour, 1.5);
        if let Some(paper) = eval::paper_spl(m) {
            for k in 0..6 {
                let a = centre - 0.35 + f64::from(k) * 0.12;
                svg.polyline(&panel, &[(a, paper), (a + 0.06, paper)], "#000000", 1.5);
            }
        }
        let (u, y) = panel.px(centre + 0.32, mean);
        svg.text(u, y + 4.0, 11.0, "start", &format!("{mean:.3}"));
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use socrates_proto::SearchMethod;

    #[test]
    fn the_seed_plot_has_a_dot_per_seed_and_the_mean_of_each_method() {
        let episode = |method: &str, seed: u64, path: f64| eval::Episode {
            map: "m".into(),
            person: "p".into(),
            start: 0,
            method: method.into(),
            seed,
            success: true,
            failure: None,
            path_m: path,
            shortest_m: 10.0,
            false_detections: 0,
            questions: 1,
            prior_source: "Embedding".into(),
            trajectory: Vec::new(),
            log: Vec::new(),
        };
        let episodes: Vec<eval::Episode> =
            (0..3).flat_map(|s| [episode("cow", s, 40.0), episode("socrates", s, 10.0 + 5.0 * s as f64)]).collect();
        let methods = [SearchMethod::Cow, SearchMethod::Socrates];
        let r = eval::summarise(&["m".into()], &methods, &episodes, Default::default());
        let svg = spl_by_seed_svg(&r);
        assert_eq!(svg.matches("<circle").count(), 6, "{svg}");
        // socrates: (1 + 10/15 + 0.5) / 3 = 0.722; cow 0.25.
        assert!(svg.contains(">0.722<") && svg.contains(">0.250<"), "{svg}");
        assert!(svg.contains("3 seeds"));
    }
}
