//! `socrates`: run every service in one process (`socrates run`), or one service alone for
//! distributed use (`socrates robot ...`), plus tools (`goto`, `estop`, `map render`, ...).
//!
//! This file only parses, sets up tracing and hands each command to its module; the
//! arguments are in [`cli`].

use anyhow::Result;
use clap::Parser;

mod approach_cli;
mod cli;
mod console_cli;
mod map_cli;
mod perceive;
mod prior_cli;
mod robot_cli;
mod ros2_cli;
mod run_cli;
mod search_cli;
mod sim_cli;
mod tour;

use cli::{ApproachCli, Cli, Command, MapCommand, SimCommand};

#[tokio::main(flavor = "multi_thread")]
async fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Commands that print their own progress log only warnings unless RUST_LOG says otherwise.
    let quiet = matches!(
        cli.command,
        Command::Run(_)
            | Command::Mission(_)
            | Command::Eval(_)
            | Command::Tour(_)
            | Command::Prior(_)
            | Command::PriorEval(_)
    );
    let default_filter = if quiet { "warn" } else { "info" };
    // Commands without Zenoh arguments still export traces when the environment says where.
    let otlp = match cli.command.net() {
        Some(net) => net.otlp_endpoint.clone(),
        None => std::env::var("OTEL_EXPORTER_OTLP_ENDPOINT").ok(),
    };
    // Compose passes an unset variable as "": no collector.
    let otlp = otlp.as_deref().map(str::trim).filter(|e| !e.is_empty()).map(str::to_owned);
    let service = trace_service_name(&cli.command);
    let _telemetry =
        match socrates_runtime::telemetry::init_tracing_with_default(service, otlp.as_deref(), default_filter) {
            Ok(g) => Some(g),
            Err(e) => {
                eprintln!("warning: tracing not initialised: {e}");
                None
            }
        };
    match dispatch(cli.command).await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(exit_code(&e))
        }
    }
}

/// The `service.name` a process exports its spans under: the service it runs, so a trace
/// viewer shows which process did what.
fn trace_service_name(command: &Command) -> &'static str {
    match command {
        Command::Robot(_) => "robot",
        Command::FakeSpot(_) => "fake-spot",
        Command::Perception(_) => "perception",
        Command::Search(_) => "search",
        Command::Approach { .. } => "approach",
        Command::Console(_) => "console",
        Command::Operator(_) => "operator",
        Command::Router(_) => "router",
        Command::Mission(_) => "mission",
        _ => "socrates",
    }
}

/// Exit codes by failure class, so supervisors (compose restart policies, systemd) and scripts
/// can tell them apart: 2 configuration, 3 network (Zenoh unreachable or refused, timeouts),
/// 4 a missing model or data file, 1 anything else (clap uses 2 for bad arguments too).
fn exit_code(e: &anyhow::Error) -> u8 {
    use socrates_runtime::RuntimeError;
    for cause in e.chain() {
        if let Some(r) = cause.downcast_ref::<RuntimeError>() {
            return match r {
                RuntimeError::Config(_) => 2,
                RuntimeError::Zenoh(_) | RuntimeError::Timeout(_) => 3,
                _ => 1,
            };
        }
        if let Some(m) = cause.downcast_ref::<socrates_perception::onnx::ModelError>() {
            use socrates_perception::onnx::ModelError;
            if matches!(m, ModelError::NoRuntime | ModelError::NoModelDir | ModelError::MissingModel(_)) {
                return 4;
            }
        }
        if let Some(io) = cause.downcast_ref::<std::io::Error>() {
            if io.kind() == std::io::ErrorKind::NotFound {
                return 4;
            }
        }
    }
    1
}

/// One line per command: each module owns its commands.
async fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Run(args) => run_cli::run(args).await,
        Command::Tour(args) => run_cli::tour(args).await,
        Command::Console(args) => console_cli::console(args).await,
        Command::Search(args) => search_cli::serve(args).await,
        Command::Operator(args) => search_cli::operator(args).await,
        Command::Mission(args) => search_cli::mission(args).await,
        Command::Eval(args) => search_cli::eval_cmd(args).await,
        Command::Robot(args) => robot_cli::robot(args).await,
        Command::FakeSpot(args) => robot_cli::fake_spot(args).await,
        Command::Router(args) => robot_cli::router(args).await,
        Command::Alive(args) => robot_cli::alive(args).await,
        Command::Goto(args) => robot_cli::goto(args).await,
        Command::Estop(args) => robot_cli::estop(args).await,
        Command::Reset(args) => robot_cli::reset(args).await,
        Command::Perceive(args) => perceive::perceive_cmd(args),
        Command::AppearanceEval(args) => perceive::appearance_eval_cmd(args),
        Command::BenchPerception(args) => perceive::bench_cmd(args),
        Command::Perception(args) => perceive::serve(args).await,
        Command::Prior(args) => prior_cli::show_cmd(args).await,
        Command::PriorEval(args) => prior_cli::eval_cmd(args).await,
        Command::Approach { command } => match command {
            ApproachCli::Demos(args) => approach_cli::write_demos(&args.out, args.per_gaze, args.seed),
            ApproachCli::Learn(args) => approach_cli::learn_cmd(&args.demos, &args.out),
            ApproachCli::Bench(args) => approach_cli::bench(&args.demos, &args.out, args.seeds, &args.samples),
            ApproachCli::Record(args) => approach_cli::record_cmd(args).await,
            ApproachCli::Serve(args) => approach_cli::serve_cmd(args).await,
            ApproachCli::Eval(args) => approach_cli::eval_args(args).await,
        },
        Command::Ros2(args) => ros2_cli::ros2(args).await,
        Command::Replay(args) => ros2_cli::replay(args),
        Command::Map { command } => match command {
            MapCommand::Generate(args) => map_cli::generate_cmd(args),
            MapCommand::ClueCases(args) => map_cli::clue_cases(args),
            MapCommand::Render(args) => map_cli::render_cmd(args),
        },
        Command::Sim { command } => match command {
            SimCommand::DetectionRange(args) => sim_cli::detection_range(args),
            SimCommand::Snapshot(args) => sim_cli::snapshot(args),
        },
    }
}
