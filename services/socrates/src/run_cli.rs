//! `socrates run` (the whole system and one mission, in this process) and `socrates tour` (the
//! robot alone, touring the areas); both start their services with [`Launch`].

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use socrates_map::{AnnotatedMap, GridPlanner};
use socrates_proto::{ApproachMethod, Service};
use socrates_robot::RobotBackend;
use socrates_runtime::{CommonArgs, Node};
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::{Launch, SimRobot};

use crate::cli::{keys, robot_config, sim_config, RunArgs, TourArgs};
use crate::{approach_cli, console_cli, ros2_cli, search_cli, tour};

/// The embedded default: nothing outside this machine can join unless asked to.
fn local_common(common: &CommonArgs) -> CommonArgs {
    let mut common = common.clone();
    if common.listen.is_empty() && common.config.is_none() {
        common.listen = vec!["tcp/127.0.0.1:0".into()];
    }
    common
}

/// `socrates run`: every service in one process on one Zenoh session, and one mission (or the
/// console, with `--console`).
pub async fn run(args: RunArgs) -> Result<()> {
    let keys = keys(&args.net)?;
    let console = match args.console {
        Some(addr) => Some((addr, console_cli::console_password(&args.console_auth)?)),
        None => None,
    };
    let cfg = sim_config(&args.sim)?;
    let map = AnnotatedMap::load(&cfg.map_dir)?;
    let who = &args.who;
    let target = search_cli::target(&map, who.person.as_deref(), who.appearance.clone(), who.clue.clone())?;
    let method = socrates_proto::SearchMethod::from(args.method);
    let perception = args.perception_args.backend(args.perception)?;
    // With the console, the person at the page answers.
    let operator = if console.is_some() { "none" } else { args.operator.as_str() };
    let backend = SimRobot::new(&cfg)?;
    let answerer =
        search_cli::answerer(operator, &map, target.person.clone(), Some(backend.world().where_everyone_is()))?;
    let maps_dir = cfg.map_dir.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let prior = if std::env::var_os("SOCRATES_LLM_URL").is_some() {
        "LLM prior"
    } else {
        "embedding prior (no LLM configured)"
    };
    if console.is_some() {
        println!("map {} | missions from the console | perception {} | {prior}", map.name, perception.name());
    } else {
        println!(
            "map {} | looking for \"{}\" ({}) | method {} | perception {} | {prior}",
            map.name,
            target.appearance,
            target.clue,
            socrates_sim::eval::method_name(method),
            perception.name(),
        );
    }
    let session = local_common(&args.net).open_session().await?;
    let shutdown = socrates_runtime::shutdown_signal();
    let mut launch = Launch::new(session.clone(), keys.clone());
    launch.robot(backend, robot_config(&args.sim)).perception(perception);
    let approach = args.approach.method();
    if approach.is_some() {
        let demos = args.demos.clone().unwrap_or_else(|| approach_cli::default_demos_near(&maps_dir));
        let learned = approach_cli::learn_from(&demos)?;
        approach_cli::launch(&mut launch, maps_dir.clone(), learned)?;
    }
    // A person at the console takes longer to answer than the sim operator.
    let mut search = SearchServiceConfig::new(maps_dir.clone());
    search.operator_timeout = if console.is_some() { Duration::from_secs(300) } else { Duration::from_secs(60) };
    launch.search(search, PriorEngine::from_env());
    if let Some(a) = answerer {
        launch.operator(a);
    }
    if let Some((addr, (hash, generated))) = console {
        let listener = tokio::net::TcpListener::bind(addr).await.with_context(|| format!("listening on {addr}"))?;
        let mut cfg = socrates_console::ConsoleConfig::new(hash, maps_dir);
        cfg.default_map = Some(map.name.clone());
        cfg.demos_out = args.out.join("recorded-demonstrations.json");
        console_cli::print_console_url(&listener, generated.as_deref())?;
        println!("console: the robot, perception, search and approach run here; Ctrl-C ends");
        let result = socrates_console::run(listener, session.clone(), keys.clone(), cfg, shutdown.clone()).await;
        let stopped = launch.shutdown().await;
        result?;
        return stopped.map_err(Into::into);
    }
    let map = Arc::new(map);
    let bridge = if args.ros2 {
        let cfg = ros2_cli::bridge_config(&args.ros2_options, Some(map.clone()))?;
        println!("ROS 2 bridge: domain {} ({}), namespace {}", cfg.domain, cfg.distro, cfg.namespace);
        Some(ros2_cli::spawn_bridge(session.clone(), keys.clone(), cfg))
    } else {
        None
    };
    let recording = match args.record.clone() {
        Some(path) => Some(ros2_cli::start_recorder(session.clone(), keys.clone(), path, Some(map.clone())).await?),
        None => None,
    };
    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    let result = async {
        let mut needed = vec![Service::Robot, Service::Perception, Service::Search];
        if approach.is_some() {
            needed.push(Service::Approach);
        }
        search_cli::wait_for_services(&node, &needed).await?;
        let request = search_cli::new_request(&target, &map, method, approach.unwrap_or(ApproachMethod::Baseline));
        let timeout = Duration::from_secs(args.timeout_s);
        search_cli::start_and_follow(&node, &keys, request, timeout, &shutdown).await
    }
    .await;
    let recorded = match recording {
        Some(r) => Some(ros2_cli::finish_recorder(r).await),
        None => None,
    };
    let bridged = match bridge {
        Some(b) => b.stop().await,
        None => Ok(()),
    };
    let stopped = launch.shutdown().await;
    let followed = result?;
    stopped?;
    bridged?;
    recorded.transpose()?;
    println!("{} mission events", followed.events);
    let plot = args.out.join("trajectory.png");
    search_cli::plot(&map, &followed, &plot)?;
    search_cli::conclude(&followed, &plot)
}

/// `socrates tour`: the robot alone, driving a tour of the areas.
pub async fn tour(args: TourArgs) -> Result<()> {
    let keys = keys(&args.net)?;
    let cfg = sim_config(&args.sim)?;
    let backend = SimRobot::new(&cfg)?;
    let map = Arc::new(AnnotatedMap::load(&cfg.map_dir)?);
    let start = backend.pose();
    let session = local_common(&args.net).open_session().await?;
    let shutdown = socrates_runtime::shutdown_signal();
    let mut launch = Launch::new(session.clone(), keys.clone());
    launch.robot(backend, robot_config(&args.sim));

    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    let result = async {
        node.wait_for(Service::Robot, Duration::from_secs(10)).await.context("robot service did not start")?;
        let goals = if args.goto.is_empty() {
            let planner = GridPlanner::new(&map.grid, socrates_nav::PLAN_RADIUS_M);
            tour::area_tour(&map, &planner, (start.x, start.y))
        } else {
            args.goto.iter().map(|p| (format!("({:.1}, {:.1})", p.0, p.1), *p)).collect()
        };
        let leg = Duration::from_secs(args.leg_timeout_s);
        tour::drive(&node, &keys, map.clone(), goals, leg, &shutdown).await
    }
    .await;
    let stopped = launch.shutdown().await;
    let report = result?;
    stopped?;
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let plot = out.join("trajectory.png");
    tour::plot(&map, &report, &plot)?;
    println!(
        "done: {} of {} goals reached, {:.1} m driven in {:.0} s; trajectory plot -> {}",
        report.reached,
        report.legs,
        report.odometer_m,
        report.elapsed.as_secs_f64(),
        plot.display()
    );
    if report.reached < report.legs {
        bail!("{} goal(s) not reached", report.legs - report.reached);
    }
    Ok(())
}
