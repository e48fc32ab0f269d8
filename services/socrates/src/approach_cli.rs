//! `socrates approach …`: make the synthetic demonstrations, learn the reward, evaluate the
//! approach methods, benchmark the solver.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use socrates_approach::eval::{evaluate, write_outputs};
use socrates_approach::exec::ApproachConfig;
use socrates_approach::kd::{prompt, synthetic_answers, ANSWERS_PER_CAPTION};
use socrates_approach::kdmrl::{learn, KdmrlParams, LearnedReward};
use socrates_approach::service::ApproachServiceConfig;
use socrates_approach::{expert, DemoSet, Method, StateGrid};
use socrates_llm::{ChatClient, LlmConfig};
use socrates_proto::{ApproachMethod, Keys, Service};
use socrates_runtime::CancellationToken;

use crate::cli::{ApproachEvalArgs, ApproachRecordArgs, ApproachServeArgs};
use std::sync::Arc;

/// The shipped demonstrations, relative to the repository root (or `$SOCRATES_DEMOS`).
pub const DEFAULT_DEMOS: &str = "data/approach/demonstrations.json";

/// `$SOCRATES_DEMOS`, else the shipped set under the working directory, else next to the maps
/// folder (`maps/../data/approach/…`, so `socrates run` works from anywhere in a checkout).
pub fn default_demos_near(maps_dir: &Path) -> PathBuf {
    if let Some(p) = std::env::var_os("SOCRATES_DEMOS") {
        return PathBuf::from(p);
    }
    let here = PathBuf::from(DEFAULT_DEMOS);
    if here.exists() {
        return here;
    }
    maps_dir.parent().map(|root| root.join(DEFAULT_DEMOS)).filter(|p| p.exists()).unwrap_or(here)
}

/// The LLM for the approach's advice, when one is configured.
fn advice_client() -> Result<Option<ChatClient>> {
    let Some(mut cfg) = LlmConfig::from_env() else { return Ok(None) };
    cfg.answers = ANSWERS_PER_CAPTION;
    Ok(Some(ChatClient::new(cfg)?))
}

/// Adds the approach service to `launch`.
pub fn launch(launch: &mut socrates_sim::Launch, maps_dir: PathBuf, learned: LearnedReward) -> Result<()> {
    let llm = advice_client()?;
    if llm.is_none() {
        println!("approach: learned reward alone (no LLM configured for the advice)");
    }
    let cfg = ApproachServiceConfig::new(maps_dir);
    let learned = Arc::new(learned);
    launch.spawn(Service::Approach, move |s, k, stop| socrates_approach::service::run(s, k, cfg, learned, llm, stop));
    Ok(())
}

/// `socrates approach serve`.
pub async fn serve_cmd(args: ApproachServeArgs) -> Result<()> {
    let keys = crate::cli::keys(&args.net)?;
    let learned = learn_from(&args.demos)?;
    let cfg = ApproachServiceConfig::new(args.maps);
    let session = args.net.open_session().await?;
    let shutdown = socrates_runtime::shutdown_signal();
    socrates_approach::service::run(session, keys, cfg, Arc::new(learned), advice_client()?, shutdown).await?;
    Ok(())
}

/// `socrates approach record`.
pub async fn record_cmd(args: ApproachRecordArgs) -> Result<()> {
    let keys = crate::cli::keys(&args.net)?;
    let session = args.net.open_session().await?;
    let opts = RecordOptions {
        person: args.person,
        gaze: args.gaze,
        out: args.out,
        demonstrator: args.demonstrator,
        teleop: args.teleop,
    };
    record(session, keys, opts, socrates_runtime::shutdown_signal()).await
}

/// `socrates approach eval`.
pub async fn eval_args(args: ApproachEvalArgs) -> Result<()> {
    // Every method must be one: `none` compares nothing.
    let methods: Option<Vec<ApproachMethod>> = args.methods.iter().map(|m| m.method()).collect();
    let methods = methods.context("approach eval needs a method other than none in --methods")?;
    eval_cmd(&args.demos, &methods, &args.advice, &args.world, &args.out, !args.no_plots).await
}

pub fn write_demos(out: &Path, per_gaze: usize, seed: u64) -> Result<()> {
    if per_gaze == 0 {
        bail!("--per-gaze must be at least 1");
    }
    let set = expert::demonstration_set(per_gaze, seed);
    set.save(out)?;
    let states: usize = set.demonstrations.iter().map(|d| d.states.len()).sum();
    println!("wrote {} synthetic demonstrations ({states} states) to {}", set.demonstrations.len(), out.display());
    Ok(())
}

/// Loads demonstrations and learns the reward, reporting what was used.
pub fn learn_from(demos: &Path) -> Result<LearnedReward> {
    let set = DemoSet::load(demos).with_context(|| format!("demonstrations {}", demos.display()))?;
    let started = Instant::now();
    let learned = learn(&set, &StateGrid::paper(), &KdmrlParams::default())?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    eprintln!(
        "learned from {} demonstrations{} in {ms:.1} ms: {} / {} states (gaze 0 / 1), {} / {} off the grid",
        set.demonstrations.len(),
        if set.synthetic { " (synthetic)" } else { "" },
        learned.samples[0],
        learned.samples[1],
        learned.off_grid[0],
        learned.off_grid[1]
    );
    Ok(learned)
}

pub fn learn_cmd(demos: &Path, out: &Path) -> Result<()> {
    let learned = learn_from(demos)?;
    learned.save(out)?;
    println!("wrote rewards to {}", out.display());
    Ok(())
}

/// Where the knowledge-distillation advice comes from.
pub async fn advice(source: &str, caption: &str) -> Result<([Option<Vec<String>>; 2], String)> {
    let source = match source {
        "auto" if LlmConfig::from_env().is_some() => "llm",
        "auto" => "synthetic",
        s => s,
    };
    match source {
        "none" => Ok(([None, None], "none: kd is skipped and hybrid equals lfd".to_owned())),
        "synthetic" => Ok((
            [
                Some(synthetic_answers(caption, false, ANSWERS_PER_CAPTION, 0)),
                Some(synthetic_answers(caption, true, ANSWERS_PER_CAPTION, 0)),
            ],
            "SYNTHETIC advisor (scripted answers in the style of the paper's GPT-3 advice; no LLM was asked)"
                .to_owned(),
        )),
        "llm" => {
            let mut cfg = LlmConfig::from_env().context("--advice llm needs SOCRATES_LLM_URL")?;
            cfg.answers = ANSWERS_PER_CAPTION;
            let what = format!("LLM {} at {}", cfg.model, cfg.base_url);
            let client = ChatClient::new(cfg)?;
            let mut out = [None, None];
            for gaze in [false, true] {
                let (answers, _) =
                    client.answers(&prompt(caption, gaze)).await.with_context(|| format!("asking {what}"))?;
                out[usize::from(gaze)] = Some(answers);
            }
            Ok((out, what))
        }
        other => bail!("--advice {other}: expected auto, llm, synthetic or none"),
    }
}

pub async fn eval_cmd(
    demos: &Path,
    methods: &[ApproachMethod],
    advice_source: &str,
    world: &str,
    out: &Path,
    plots: bool,
) -> Result<()> {
    let world = socrates_approach::eval::World::parse(world)
        .with_context(|| format!("unknown world {world:?}; expected open or cluttered"))?;
    let methods: Vec<Method> = methods.iter().map(|&m| Method::from(m)).collect();
    let learned = learn_from(demos)?;
    let caption = match world {
        socrates_approach::eval::World::Open => "a person standing in an open room",
        socrates_approach::eval::World::Cluttered => "a person standing in a room with a table and a chair",
    };
    let (answers, what) = advice(advice_source, caption).await?;
    let config = ApproachConfig::default();
    let total = socrates_approach::eval::scenarios().len() * methods.len();
    let bar = indicatif::ProgressBar::new(total as u64);
    let eval = evaluate(&learned, answers, &what, &methods, &config, world, |m| {
        bar.set_message(format!("{} {}", m.scenario, m.method));
        bar.inc(1);
    });
    bar.finish_and_clear();
    write_outputs(&eval, out, plots).with_context(|| format!("writing {}", out.display()))?;
    let md = socrates_approach::eval::markdown(&eval);
    // The summary table only: the per-run table is in results.md.
    for line in md.lines().take_while(|l| !l.starts_with("## Runs")) {
        println!("{line}");
    }
    println!("wrote {}/results.md, results.json, runs.csv{}", out.display(), if plots { " and plots" } else { "" });
    Ok(())
}

/// `socrates approach bench`.
pub fn bench(demos: &Path, out: &Path, seeds: u64, counts: &[usize]) -> Result<()> {
    use socrates_approach::bench;
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    if counts.is_empty() || counts.contains(&0) {
        bail!("--samples must list FMT* sample counts of at least 1, not {counts:?}");
    }
    if cfg!(debug_assertions) {
        eprintln!("warning: a debug build; benchmark with `cargo run --release`");
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let set = DemoSet::load(demos).with_context(|| format!("demonstrations {}", demos.display()))?;
    // On a thread of its own, away from the async runtime's workers (measured: 1.8 ms here
    // against 2.5 ms on a runtime worker of the same machine).
    let kdmrl = std::thread::scope(|s| s.spawn(|| bench::kdmrl(&set, out, 50)).join())
        .map_err(|_| anyhow::anyhow!("the KDMRL benchmark panicked"))??;
    println!(
        "KDMRL Kronecker solve: {} inducing points, {} states: {:.3} ms (median of {}), {:.3} ms with cached eigendecompositions",
        kdmrl.inducing_points, kdmrl.samples, kdmrl.solve_ms, kdmrl.repeats, kdmrl.solve_cached_ms
    );
    bench::write_fmt_problem(out, counts, seeds)?;
    let bar = indicatif::ProgressBar::new(2);
    let fmt = bench::fmt_path_length(counts, seeds);
    bar.inc(1);
    let reward = bench::learned_reward(&set)?;
    let paper = bench::fmt_paper_cost(&reward, counts, seeds);
    bar.finish_and_clear();
    for r in &fmt {
        println!(
            "FMT* path length, {} samples: {:.1} ms, length {:.3} ({}/{} solved)",
            r.samples, r.time_ms, r.mean_length, r.solved, r.seeds
        );
    }
    for r in &paper {
        println!(
            "FMT* paper cost, {} samples: {:.1} ms, cost {:.3}, length {:.2} ({} solved)",
            r.samples, r.time_ms, r.mean_cost, r.mean_length, r.solved
        );
    }
    let json = serde_json::json!({ "kdmrl": kdmrl, "fmt_path_length": fmt, "fmt_paper_cost": paper });
    std::fs::write(out.join("rust.json"), serde_json::to_string_pretty(&json)?)?;
    println!("wrote {}/rust.json and the problems for bench/approach/reference.py", out.display());
    Ok(())
}

#[derive(Debug)]
pub struct RecordOptions {
    pub person: socrates_proto::Pose2D,
    pub gaze: u8,
    pub out: PathBuf,
    pub demonstrator: String,
    pub teleop: bool,
}

/// Reads teleop keys from this terminal (a blocking thread) into a twist.
fn teleop_keys(twist: tokio::sync::watch::Sender<socrates_proto::Twist2D>) {
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { return };
            let mut t = *twist.borrow();
            for c in line.chars() {
                match c {
                    'w' => t.vx = (t.vx + 0.15).min(0.65),
                    's' => t.vx = (t.vx - 0.15).max(-0.3),
                    'a' => t.vy = (t.vy + 0.15).min(0.4),
                    'd' => t.vy = (t.vy - 0.15).max(-0.4),
                    'q' => t.omega = (t.omega + 0.3).min(1.0),
                    'e' => t.omega = (t.omega - 0.3).max(-1.0),
                    'x' => t = socrates_proto::Twist2D::ZERO,
                    _ => {}
                }
            }
            println!("teleop: vx {:.2} vy {:.2} omega {:.2}", t.vx, t.vy, t.omega);
            if twist.send(t).is_err() {
                return;
            }
        }
    });
}

/// `socrates approach record`.
pub async fn record(
    session: zenoh::Session,
    keys: Keys,
    opts: RecordOptions,
    shutdown: CancellationToken,
) -> Result<()> {
    use socrates_proto::{CommandSource, RobotState, Service, VelocityCommand};
    if opts.gaze > 1 {
        bail!("--gaze is 0 (not looking) or 1 (looking), not {}", opts.gaze);
    }
    if !opts.person.is_finite() {
        bail!("--person is not finite");
    }
    let mut set = if opts.out.exists() {
        DemoSet::load(&opts.out).with_context(|| format!("appending to {}", opts.out.display()))?
    } else {
        DemoSet::new("recorded with socrates approach record", false, Vec::new())
    };
    let node = socrates_runtime::Node::new(session, keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, std::time::Duration::from_secs(10)).await.context("no robot service")?;
    let state = node.latest::<RobotState>(keys.robot_state()).await?;
    let (twist_tx, twist_rx) = tokio::sync::watch::channel(socrates_proto::Twist2D::ZERO);
    let cmd = if opts.teleop {
        teleop_keys(twist_tx);
        println!("teleop: w/s forward/back, a/d left/right, q/e turn, x stop; Enter sends");
        Some(node.publisher::<VelocityCommand>(keys.cmd_velocity()).await?)
    } else {
        drop(twist_tx);
        None
    };
    let mut recorder = socrates_approach::record::Recorder::new(opts.person, opts.gaze == 1, 0.22, 0.6);
    let started = Instant::now();
    let mut tick = tokio::time::interval(std::time::Duration::from_millis(50));
    println!("recording: drive the robot to the person; it ends within 0.6 m of them, stopped (Ctrl-C ends it early)");
    let complete = loop {
        tokio::select! {
            _ = shutdown.cancelled() => break false,
            _ = tick.tick() => {}
        }
        if let Some(cmd) = &cmd {
            let _ = cmd.put(&VelocityCommand::new(CommandSource::Teleop, *twist_rx.borrow(), 300)).await;
        }
        if let Some(s) = state.get() {
            if recorder.push(started.elapsed().as_secs_f64(), s.msg.pose) {
                break true;
            }
        }
    };
    if recorder.len() < 2 {
        bail!("nothing recorded: the robot did not move");
    }
    let id = format!("rec-{:02}", set.demonstrations.len());
    let n = recorder.len();
    set.demonstrations.push(recorder.finish(&id, &opts.demonstrator));
    set.validate()?;
    set.save(&opts.out)?;
    println!("saved {id} ({n} states{}) to {}", if complete { "" } else { ", ended early" }, opts.out.display());
    Ok(())
}
