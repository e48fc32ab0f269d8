//! `socrates`: run every service in one process (`socrates run`), or one service alone for
//! distributed use (`socrates robot ...`), plus tools (`goto`, `estop`, `map render`, ...).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use socrates_map::{render, AnnotatedMap, GridPlanner};
use socrates_nav::Navigator;
use socrates_proto::{ApproachMethod, Keys, Pose2D, RobotControl, RobotState, Service};
use socrates_robot::{RobotBackend, RobotConfig};
use socrates_runtime::{CancellationToken, CommonArgs, Node, Qos};
use socrates_sim::{SimConfig, SimRobot};

mod approach_cli;
mod map_cli;
mod perceive;
mod prior_cli;
mod search_cli;
mod tour;

#[derive(Debug, Parser)]
#[command(name = "socrates", version, about = "Find a person from a text description, then walk up to them.")]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    #[command(subcommand)]
    command: Command,
}

/// Where the robot is and what the simulator draws.
#[derive(Debug, Clone, clap::Args)]
struct SimArgs {
    /// Map folder (`maps/house`) or the name of one under `$SOCRATES_MAPS`.
    #[arg(long, default_value = "maps/house")]
    map: String,
    /// Start pose `x,y,theta` (metres, radians); the map's default start otherwise.
    #[arg(long, value_parser = parse_pose)]
    start: Option<Pose2D>,
    /// Folder of person cut-outs (`sprites.csv` + PNGs) to draw people as real photos.
    #[arg(long, env = "SOCRATES_SPRITES")]
    sprites: Option<PathBuf>,
    /// Camera frames per second (0 = no camera).
    #[arg(long, default_value_t = 5.0)]
    camera_hz: f64,
}

/// The simulated perception's noise (`--perception sim` / `--backend sim`).
#[derive(Debug, Clone, Copy, clap::Args)]
struct SimNoiseArgs {
    /// The probability that the simulated perception reports a similar colour instead of the
    /// true one (its noise model, docs/perception.md; default 0.12). 0 makes it exact, for
    /// tests about something else (the compose fault suite, the README job's test).
    #[arg(long, value_parser = parse_probability)]
    sim_confusion: Option<f64>,
    /// An exact simulated perception: no missed detections (whatever the distance or angle;
    /// walls and furniture still hide people) and no misread colours.
    #[arg(long, conflicts_with = "sim_confusion")]
    sim_exact: bool,
}

impl SimNoiseArgs {
    fn oracle(&self) -> socrates_sim::SimOracle {
        let mut noise =
            if self.sim_exact { socrates_sim::OracleNoise::exact() } else { socrates_sim::OracleNoise::default() };
        noise.confusion = self.sim_confusion.unwrap_or(noise.confusion);
        socrates_sim::SimOracle { noise }
    }
}

/// Which perception backend answers (`--perception` of `run`, `--backend` of `perception`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PerceptionKind {
    /// The ONNX models and measured colours (real photos; in simulation, with --sprites).
    #[value(alias = "onnx")]
    Offline,
    /// An OpenAI-compatible multimodal chat endpoint (with the offline models for detection
    /// and gaze).
    Vlm,
    /// ONNX CLIP-style towers (with the offline models for detection and gaze).
    Clip,
    /// Simulator ground truth through a noise model, for benchmarks.
    Sim,
}

/// A search method (`--method`, `--methods`): the paper's four.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SearchMethodArg {
    Cow,
    CowIndirect,
    KnowledgePrior,
    Socrates,
}

impl From<SearchMethodArg> for socrates_proto::SearchMethod {
    fn from(m: SearchMethodArg) -> Self {
        match m {
            SearchMethodArg::Cow => Self::Cow,
            SearchMethodArg::CowIndirect => Self::CowIndirect,
            SearchMethodArg::KnowledgePrior => Self::KnowledgePrior,
            SearchMethodArg::Socrates => Self::Socrates,
        }
    }
}

/// An approach method (`--approach`, and `approach eval --methods`), or `none` where a
/// mission may end at the confirmation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ApproachArg {
    Baseline,
    Lfd,
    Kd,
    Hybrid,
    /// No approach: the mission ends when the operator confirms the person.
    None,
}

impl ApproachArg {
    fn method(self) -> Option<ApproachMethod> {
        match self {
            Self::Baseline => Some(ApproachMethod::Baseline),
            Self::Lfd => Some(ApproachMethod::Lfd),
            Self::Kd => Some(ApproachMethod::Kd),
            Self::Hybrid => Some(ApproachMethod::Hybrid),
            Self::None => None,
        }
    }
}

/// Where the perception backends' models and servers are.
#[derive(Debug, Clone, clap::Args)]
struct PerceptionArgs {
    /// The offline models' folder (default: `SOCRATES_MODELS`).
    #[arg(long)]
    models: Option<PathBuf>,
    /// VLM base URL, e.g. `http://workstation:8000/v1`.
    #[arg(long, env = "SOCRATES_VLM_URL")]
    vlm_url: Option<String>,
    /// VLM model name.
    #[arg(long, env = "SOCRATES_VLM_MODEL", default_value = "default")]
    vlm_model: String,
    /// VLM request timeout, seconds.
    #[arg(long, default_value_t = 20)]
    vlm_timeout_s: u64,
    /// CLIP model folder for the `clip` backend (see docs/perception.md).
    #[arg(long, env = "SOCRATES_CLIP_MODELS")]
    clip_models: Option<PathBuf>,
    #[command(flatten)]
    noise: SimNoiseArgs,
}

impl PerceptionArgs {
    /// The one place a perception backend is made from the command line.
    fn backend(&self, kind: PerceptionKind) -> Result<Arc<dyn socrates_perception::PerceptionBackend>> {
        // The VLM and CLIP backends borrow the offline models for detection and gaze.
        let borrowed_offline = || match perceive::load_backend(self.models.as_deref()) {
            Ok(b) => Some(Arc::new(b)),
            Err(e) => {
                tracing::warn!("no offline models ({e:#}): detection and gaze requests will fail");
                None
            }
        };
        Ok(match kind {
            PerceptionKind::Offline => Arc::new(perceive::load_backend(self.models.as_deref())?),
            PerceptionKind::Sim => Arc::new(self.noise.oracle()),
            PerceptionKind::Vlm => {
                let base_url = self.vlm_url.clone().context("the vlm backend needs --vlm-url (or SOCRATES_VLM_URL)")?;
                let config = socrates_perception::vlm::VlmConfig {
                    base_url,
                    model: self.vlm_model.clone(),
                    api_key: std::env::var("SOCRATES_VLM_KEY").ok(),
                    timeout: Duration::from_secs(self.vlm_timeout_s),
                };
                Arc::new(
                    socrates_perception::vlm::VlmBackend::new(config, borrowed_offline())
                        .map_err(|e| anyhow::anyhow!(e.message))?,
                )
            }
            PerceptionKind::Clip => {
                let dir = self
                    .clip_models
                    .clone()
                    .context("the clip backend needs --clip-models (or SOCRATES_CLIP_MODELS)")?;
                Arc::new(socrates_perception::clip::ClipBackend::load(&dir, borrowed_offline(), 2)?)
            }
        })
    }
}

/// Who to look for.
#[derive(Debug, Clone, clap::Args)]
struct WhoArgs {
    /// A person of the map's scenario (their appearance and clue; the sim operator then
    /// confirms exactly them). The scenario's first person when nothing is given.
    #[arg(long)]
    person: Option<String>,
    /// Appearance t1, e.g. "wearing a white shirt with black hair".
    #[arg(long)]
    appearance: Option<String>,
    /// Location clue t2, e.g. "dad and cooking for dinner".
    #[arg(long)]
    clue: Option<String>,
}

/// The host (and port, when given) of a `--public-url`.
fn public_host(url: &str) -> Result<String> {
    let rest = url.split_once("://").map_or(url, |(_, rest)| rest);
    let host = rest.split(['/', '?', '#']).next().unwrap_or_default();
    if host.is_empty() || host.contains('@') || host.contains(char::is_whitespace) {
        bail!("--public-url {url:?}: expected a URL such as https://console.lab.example");
    }
    Ok(host.to_owned())
}

/// The operator password, as an Argon2id hash (never the password itself). Without one, a
/// random password is made and printed once.
#[derive(Debug, Clone, clap::Args)]
struct ConsoleAuthArgs {
    /// Argon2id PHC string (`socrates console --hash-password` makes one).
    #[arg(long, env = "SOCRATES_CONSOLE_PASSWORD_HASH", hide_env_values = true)]
    password_hash: Option<String>,
    /// A file holding that PHC string.
    #[arg(long, env = "SOCRATES_CONSOLE_PASSWORD_HASH_FILE", conflicts_with = "password_hash")]
    password_hash_file: Option<PathBuf>,
}

// Parsed once per process: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
enum Command {
    /// Run the whole system in this process on the simulator (in-process Zenoh, no router):
    /// robot, perception, search and an operator; search for a person, print the mission's
    /// events and outcome, and write a trajectory plot.
    Run {
        #[command(flatten)]
        sim: SimArgs,
        #[command(flatten)]
        who: WhoArgs,
        /// Search method.
        #[arg(long, value_enum, default_value_t = SearchMethodArg::Socrates)]
        method: SearchMethodArg,
        /// Approach method after the person is confirmed (`none`: the mission ends at the
        /// confirmation).
        #[arg(long, value_enum, default_value_t = ApproachArg::Hybrid)]
        approach: ApproachArg,
        /// Demonstrations the approach learns its reward from.
        #[arg(long, env = "SOCRATES_DEMOS")]
        demos: Option<PathBuf>,
        /// Perception backend: `sim` (simulator ground truth with noise), `offline` (the ONNX
        /// models; use with --sprites so people are photos), `vlm` or `clip`.
        #[arg(long, value_enum, default_value_t = PerceptionKind::Sim)]
        perception: PerceptionKind,
        #[command(flatten)]
        perception_args: PerceptionArgs,
        /// Who answers "is this the person?": `sim` (ground truth), `cli` (you, on this
        /// terminal) or `none` (another process: a console or `socrates operator`).
        #[arg(long, default_value = "sim")]
        operator: String,
        /// Output folder for the trajectory plot.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Give up after this many seconds.
        #[arg(long, default_value_t = 900)]
        timeout_s: u64,
        /// Serve the operator console at this address instead of starting a mission: log in at
        /// the printed URL, start missions and answer "is this the person?" with the mouse
        /// (`--console` alone: 127.0.0.1:8080). Runs until Ctrl-C.
        #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
        console: Option<std::net::SocketAddr>,
        #[command(flatten)]
        console_auth: ConsoleAuthArgs,
    },
    /// Serve the operator console alone (a Zenoh client of a running system).
    Console {
        /// HTTP address to serve on (`--listen` is Zenoh's). Loopback by default: put it behind
        /// a TLS proxy, or give 0.0.0.0:8080 on a trusted network, to reach it from elsewhere.
        #[arg(long, default_value = "127.0.0.1:8080")]
        bind: std::net::SocketAddr,
        /// Folder of map folders.
        #[arg(long, env = "SOCRATES_MAPS", default_value = "maps")]
        maps: PathBuf,
        /// Map preselected on the page.
        #[arg(long)]
        map: Option<String>,
        /// Demonstrations recorded from the page are appended to this file.
        #[arg(long, default_value = "out/recorded-demonstrations.json")]
        demos_out: PathBuf,
        /// Mark the session cookie `Secure` (the console is served over HTTPS by a proxy).
        #[arg(long)]
        secure_cookie: bool,
        /// The URL browsers reach the console at when that is a host name (a proxy's
        /// `https://console.lab.example`); repeatable. IP addresses and localhost always work;
        /// any other Host is refused (DNS rebinding).
        #[arg(long = "public-url")]
        public_urls: Vec<String>,
        /// Read a password on stdin, print its Argon2id hash (for --password-hash) and exit.
        #[arg(long)]
        hash_password: bool,
        #[command(flatten)]
        auth: ConsoleAuthArgs,
    },
    /// The approach phase's tools: demonstrations, reward learning, evaluation.
    Approach {
        #[command(subcommand)]
        command: ApproachCli,
    },
    /// Drive a tour of the map's areas (or the given --goto points) in one process, and plot it.
    Tour {
        #[command(flatten)]
        sim: SimArgs,
        /// Visit these points `x,y` in order instead of touring the areas (repeatable).
        #[arg(long = "goto", value_parser = parse_point)]
        goto: Vec<(f64, f64)>,
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Give up on a leg after this many seconds.
        #[arg(long, default_value_t = 120)]
        leg_timeout_s: u64,
    },
    /// Run the search service alone (missions on the maps under --maps).
    Search {
        /// Folder of map folders; a mission's map names one.
        #[arg(long, env = "SOCRATES_MAPS", default_value = "maps")]
        maps: PathBuf,
        /// Seconds to wait for the operator's answer before skipping a candidate.
        #[arg(long, default_value_t = 60)]
        operator_timeout_s: u64,
    },
    /// Answer "is this the person?" questions: from the simulator's ground truth (`--sim MAP`)
    /// or at this terminal (`--cli`).
    Operator {
        /// Answer from the scenario of this map (benchmarks and demos only).
        #[arg(long, conflicts_with = "cli")]
        sim: Option<String>,
        /// With --sim: the scenario person being looked for.
        #[arg(long, requires = "sim")]
        target: Option<String>,
        /// Ask the person at this terminal.
        #[arg(long)]
        cli: bool,
    },
    /// Start a mission on a running system and follow it to the end.
    Mission {
        /// The map the robot is on.
        #[arg(long, default_value = "maps/house")]
        map: String,
        #[command(flatten)]
        who: WhoArgs,
        #[arg(long, value_enum, default_value_t = SearchMethodArg::Socrates)]
        method: SearchMethodArg,
        #[arg(long, default_value = "out")]
        out: PathBuf,
        #[arg(long, default_value_t = 900)]
        timeout_s: u64,
    },
    /// The paper's simulation benchmark: each scenario person from each start pose, per
    /// method, fast-forward with the sim-oracle perception and the sim operator.
    Eval {
        /// Map folders, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "maps/house,maps/office")]
        maps: Vec<String>,
        /// Methods, comma-separated.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "cow,cow-indirect,knowledge-prior,socrates")]
        methods: Vec<SearchMethodArg>,
        #[arg(long, default_value = "out/eval")]
        out: PathBuf,
        /// Seed of the perception noise (the first one, with `--seeds`).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Run every episode under this many noise seeds (`--seed`, `--seed` + 1, ...) and report
        /// the spread over seeds and whether the paper's ordering holds beyond it.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
        seeds: u64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Skip the trajectory plots.
        #[arg(long)]
        no_plots: bool,
        /// Instead of --maps: generate this many buildings (venues in turn, seeds 0, 1, ...)
        /// into OUT/maps and run on them, reported overall, per split and per venue.
        #[arg(long)]
        generated: Option<usize>,
        /// With --generated: only these venues (comma-separated).
        #[arg(long, value_delimiter = ',', requires = "generated")]
        venues: Vec<String>,
        /// With --generated: only the `tune` or the `holdout` venues.
        #[arg(long, requires = "generated")]
        split: Option<socrates_map::venue::Split>,
        /// Folder of venue files, for --generated.
        #[arg(long, default_value = "maps/venues")]
        venue_dir: PathBuf,
        /// Diagnostic: a prior from an LLM whose every answer names the target's true area
        /// (how well the search does with a perfect language model).
        #[arg(long)]
        oracle_llm: bool,
    },
    /// Run the robot service alone (simulator backend).
    Robot {
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Run a Zenoh router (for deployments across machines; give `--listen tcp/0.0.0.0:7447`).
    Router,
    /// For container health checks: exit 0 when SERVICE's liveliness token is visible (with
    /// `--any`: when the Zenoh network can be reached at all), 1 when not, within the timeout.
    Alive {
        /// robot, perception, search, approach, console, operator.
        #[arg(required_unless_present = "any")]
        service: Option<String>,
        #[arg(long)]
        any: bool,
        #[arg(long, default_value_t = 3)]
        timeout_s: u64,
    },
    /// Drive a running robot to `x y` on its map.
    Goto {
        x: f64,
        y: f64,
        /// The map the robot is on (for planning).
        #[arg(long, default_value = "maps/house")]
        map: String,
        #[arg(long, default_value_t = 120)]
        timeout_s: u64,
    },
    /// Latch the robot's E-stop.
    Estop {
        #[arg(long, default_value = "operator (cli)")]
        reason: String,
    },
    /// Clear the robot's E-stop.
    Reset,
    /// Find people in a photo, check an appearance description, read their gaze.
    Perceive {
        image: PathBuf,
        #[arg(long)]
        appearance: String,
        /// Write the image with boxes and the answer drawn on it.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Model folder (default: $SOCRATES_MODELS).
        #[arg(long)]
        models: Option<PathBuf>,
    },
    /// Measure the appearance model on labelled cases (CSV: image,appearance,expected).
    AppearanceEval {
        #[arg(long)]
        cases: PathBuf,
        /// Print one JSON object with the metrics.
        #[arg(long)]
        json: bool,
        /// Write per-case results (with the evidence) to this CSV.
        #[arg(long)]
        per_case: Option<PathBuf>,
        #[arg(long)]
        models: Option<PathBuf>,
    },
    /// Benchmark: per-frame detect + appearance + gaze, Rust and the Python reference
    /// (onnxruntime, same models and pre-processing) side by side.
    BenchPerception {
        /// Folder of photos.
        #[arg(long)]
        photos: PathBuf,
        #[arg(long, default_value_t = 5)]
        iterations: usize,
        /// The Python reference script (its packages: `requirements.txt` beside it).
        #[arg(long, default_value = "services/perception/bench/reference.py")]
        python: PathBuf,
        /// The Python interpreter for the reference; by default the benchmarks' own virtual
        /// environment (`$SOCRATES_BENCH_VENV`, else `~/.cache/socrates/bench-venv`), made and
        /// given the pinned packages on first use.
        #[arg(long)]
        python_bin: Option<PathBuf>,
        #[arg(long)]
        models: Option<PathBuf>,
        /// ONNX Runtime intra-op threads (both sides).
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Frames in flight in the pipelined pass (both sides).
        #[arg(long, default_value_t = socrates_perception::service::PIPELINE_DEPTH)]
        in_flight: usize,
        /// Sessions of each model on the Rust side (frames that run one model at once; the
        /// Python side runs concurrent calls on one session).
        #[arg(long, default_value_t = 1)]
        sessions: usize,
    },
    /// Run the perception service alone.
    Perception {
        /// `offline` (ONNX models, real photos), `vlm` (an OpenAI-compatible multimodal chat
        /// endpoint), `clip` (ONNX CLIP-style towers) — both with the offline models for
        /// detection and gaze — or `sim` (simulator ground truth with noise, for benchmarks).
        #[arg(long, value_enum, default_value_t = PerceptionKind::Offline)]
        backend: PerceptionKind,
        #[command(flatten)]
        perception_args: PerceptionArgs,
    },
    /// Print the search prior: each area's probability for a clue, likeliest first (LLM when
    /// `SOCRATES_LLM_URL` is set, else the embedding prior).
    Prior {
        /// Map folder or name.
        #[arg(long)]
        map: String,
        /// Location clue t2, e.g. "a nurse updating patient charts".
        #[arg(long)]
        clue: String,
        /// One JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Measure the prior on clue cases: top-1, top-3, mean p of the true area, how often it
    /// gets below 0.05; overall, per venue and per clue kind. The JSON report is the last line.
    PriorEval {
        /// CSV with columns venue,areas,clue,expected (areas separated by `|`).
        #[arg(long, conflicts_with = "venues")]
        cases: Option<PathBuf>,
        /// Or every clue of the venue banks in this folder (`maps/venues`).
        #[arg(long)]
        venues: Option<PathBuf>,
        /// With --venues: only the `tune` or the `holdout` venues.
        #[arg(long, requires = "venues")]
        split: Option<socrates_map::venue::Split>,
        /// Print the JSON report as the last line.
        #[arg(long)]
        json: bool,
        /// Also fit the embedding prior's calibration (sharpness x uniform mix) on these cases.
        #[arg(long)]
        calibrate: bool,
        /// Write per-case results (cases.csv) and the report (report.json) here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Map tools.
    Map {
        #[command(subcommand)]
        command: MapCommand,
    },
    /// Simulator tools.
    Sim {
        #[command(subcommand)]
        command: SimCommand,
    },
}

#[derive(Debug, Subcommand)]
enum ApproachCli {
    /// Write the scripted expert's (synthetic) demonstration set.
    Demos {
        #[arg(long, default_value = approach_cli::DEFAULT_DEMOS)]
        out: PathBuf,
        /// Demonstrations per gaze value (the paper had 18 in all).
        #[arg(long, default_value_t = 9)]
        per_gaze: usize,
        #[arg(long, default_value_t = 7)]
        seed: u64,
    },
    /// Run the approach service: answer `svc/approach` hand-offs from the search service and
    /// drive the robot to the person.
    Serve {
        #[arg(long, env = "SOCRATES_MAPS", default_value = "maps")]
        maps: PathBuf,
        #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
        demos: PathBuf,
    },
    /// Benchmark the KDMRL solve and FMT*, and write the problems for the Python references
    /// (`bench/approach/run.sh` runs both and prints them side by side).
    Bench {
        #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
        demos: PathBuf,
        #[arg(long, default_value = "out/bench-approach")]
        out: PathBuf,
        /// Seeds per FMT* sample count.
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        /// FMT* sample counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "1000,5000,20000")]
        samples: Vec<usize>,
    },
    /// Record a demonstration from a running robot while someone drives it to a person (this
    /// terminal's teleop with --teleop, or any other driver), and append it to a file.
    Record {
        /// The person's pose `x,y,theta` (map frame; theta is where they face).
        #[arg(long, value_parser = parse_pose)]
        person: Pose2D,
        /// 1 when the person looks at the robot, 0 when not.
        #[arg(long)]
        gaze: u8,
        #[arg(long)]
        out: PathBuf,
        /// Who is driving.
        #[arg(long, default_value = "operator")]
        demonstrator: String,
        /// Drive from this terminal: w/s forward/back, a/d left/right, q/e turn, x stop, then Enter.
        #[arg(long)]
        teleop: bool,
    },
    /// Learn the KDMRL reward from demonstrations and save it.
    Learn {
        #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
        demos: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Evaluate the approach methods from a ring of starts, with and without gaze: a table of
    /// comfort proxies, trajectory plots (Fig. 7) and reward plots (Fig. 6).
    Eval {
        #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
        demos: PathBuf,
        #[arg(long, value_enum, value_delimiter = ',', default_value = "baseline,lfd,kd,hybrid")]
        methods: Vec<ApproachArg>,
        /// Advice for kd/hybrid: `auto` (the LLM when SOCRATES_LLM_URL is set, else the
        /// synthetic advisor), `llm`, `synthetic` or `none`.
        #[arg(long, default_value = "auto")]
        advice: String,
        /// Around the person: `open` floor (the paper's study) or a `cluttered` room (a wall
        /// behind them, a table, a chair, a plant).
        #[arg(long, default_value = "open")]
        world: String,
        #[arg(long, default_value = "out/approach")]
        out: PathBuf,
        #[arg(long)]
        no_plots: bool,
    },
}

#[derive(Debug, Subcommand)]
enum MapCommand {
    /// Generate a building of a venue type (rooms, corridor, doors, furniture, labelled areas,
    /// targets with clues from the venue's bank, look-alikes, people in the way, starts, budget)
    /// as a map folder; prints what it made.
    Generate {
        /// Venue name: a file `VENUE.yaml` in --venues (hospital, school, airport, ...).
        #[arg(long)]
        venue: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Map folder to write (created).
        #[arg(long)]
        out: PathBuf,
        /// Folder of venue files.
        #[arg(long, default_value = "maps/venues")]
        venues: PathBuf,
        /// Targets (two starts each).
        #[arg(long, default_value_t = 6)]
        targets: usize,
        /// Labelled rooms (at most the venue's areas).
        #[arg(long, default_value_t = 8)]
        areas: usize,
        /// Also draw it to this PNG.
        #[arg(long)]
        render: Option<PathBuf>,
    },
    /// Write the clue cases of the venue banks as a CSV for `prior-eval --cases`.
    ClueCases {
        /// Folder of venue files.
        #[arg(long, default_value = "maps/venues")]
        venues: PathBuf,
        /// Only the `tune` or the `holdout` venues.
        #[arg(long)]
        split: Option<socrates_map::venue::Split>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Check a map folder and draw it (areas, people, starts) to a PNG.
    Render {
        map: String,
        #[arg(long)]
        out: PathBuf,
        /// Pixels per metre.
        #[arg(long, default_value_t = 40.0)]
        scale: f64,
    },
}

#[derive(Debug, Subcommand)]
enum SimCommand {
    /// The real detector and appearance model against the sim oracle on simulated people (photo
    /// sprites), by distance.
    DetectionRange {
        #[command(flatten)]
        sim: SimArgs,
        #[arg(long)]
        models: Option<PathBuf>,
    },
    /// Render one camera frame from a pose to a PNG (and print who is in view).
    Snapshot {
        #[command(flatten)]
        sim: SimArgs,
        /// Camera pose `x,y,theta`.
        #[arg(long, value_parser = parse_pose)]
        pose: Pose2D,
        #[arg(long)]
        out: PathBuf,
    },
}

fn parse_numbers(s: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(format!("expected {n} finite comma-separated numbers, got {s:?}")),
    }
}

fn parse_pose(s: &str) -> Result<Pose2D, String> {
    let v = parse_numbers(s, 3)?;
    Ok(Pose2D::new(v[0], v[1], v[2]))
}

fn parse_point(s: &str) -> Result<(f64, f64), String> {
    let v = parse_numbers(s, 2)?;
    Ok((v[0], v[1]))
}

/// A map argument: a folder, or a name under `$SOCRATES_MAPS`.
fn resolve_map(arg: &str) -> Result<PathBuf> {
    let direct = PathBuf::from(arg);
    if direct.join("map.yaml").exists() {
        return Ok(direct);
    }
    if let Ok(root) = std::env::var("SOCRATES_MAPS") {
        let named = Path::new(&root).join(arg);
        if named.join("map.yaml").exists() {
            return Ok(named);
        }
    }
    bail!("no map at {arg:?} (a folder with map.yaml, or a name under $SOCRATES_MAPS)")
}

fn parse_probability(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(format!("{s:?} is not a probability in [0, 1]")),
    }
}

fn sim_config(args: &SimArgs) -> Result<SimConfig> {
    let mut cfg = SimConfig::new(resolve_map(&args.map)?);
    cfg.start = args.start;
    cfg.sprites = args.sprites.clone();
    Ok(cfg)
}

fn robot_config(args: &SimArgs) -> RobotConfig {
    RobotConfig { camera_hz: args.camera_hz, ..RobotConfig::default() }
}

#[tokio::main(flavor = "multi_thread")]
async fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Commands that print their own progress log only warnings unless RUST_LOG says otherwise.
    let quiet = matches!(
        cli.command,
        Command::Run { .. }
            | Command::Mission { .. }
            | Command::Eval { .. }
            | Command::Tour { .. }
            | Command::Prior { .. }
            | Command::PriorEval { .. }
    );
    let default_filter = if quiet { "warn" } else { "info" };
    // Compose passes an unset variable as "": no collector.
    let otlp = cli.common.otlp_endpoint.as_deref().map(str::trim).filter(|e| !e.is_empty());
    let service = trace_service_name(&cli.command);
    let _telemetry = match socrates_runtime::telemetry::init_tracing_with_default(service, otlp, default_filter) {
        Ok(g) => Some(g),
        Err(e) => {
            eprintln!("warning: tracing not initialised: {e}");
            None
        }
    };
    match dispatch(cli).await {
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
        Command::Robot { .. } => "robot",
        Command::Perception { .. } => "perception",
        Command::Search { .. } => "search",
        Command::Approach { .. } => "approach",
        Command::Console { .. } => "console",
        Command::Operator { .. } => "operator",
        Command::Router => "router",
        Command::Mission { .. } => "mission",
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

async fn dispatch(cli: Cli) -> Result<()> {
    let keys = Keys::new(&cli.common.robot).context("--robot")?;
    match cli.command {
        Command::Run {
            sim,
            who,
            method,
            approach,
            demos,
            perception,
            perception_args,
            operator,
            out,
            timeout_s,
            console,
            console_auth,
        } => {
            let console = match console {
                Some(addr) => Some((addr, console_password(&console_auth)?)),
                None => None,
            };
            let opts = RunOptions {
                method,
                approach,
                demos,
                perception,
                perception_args,
                operator,
                out,
                timeout: Duration::from_secs(timeout_s),
                console,
            };
            run_mission(&cli.common, keys, &sim, who, opts).await
        }
        Command::Console { hash_password: true, .. } => {
            let mut line = String::new();
            std::io::stdin().read_line(&mut line).context("reading the password from stdin")?;
            println!("{}", socrates_console::hash_password(line.trim_end_matches(['\r', '\n']))?);
            Ok(())
        }
        Command::Console { bind, maps, map, demos_out, secure_cookie, public_urls, hash_password: false, auth } => {
            let (hash, generated) = console_password(&auth)?;
            let mut cfg = socrates_console::ConsoleConfig::new(hash, maps);
            cfg.default_map = map;
            cfg.demos_out = demos_out;
            cfg.secure_cookie = secure_cookie;
            cfg.public_hosts = public_urls.iter().map(|u| public_host(u)).collect::<Result<_>>()?;
            let listener = tokio::net::TcpListener::bind(bind).await.with_context(|| format!("listening on {bind}"))?;
            print_console_url(&listener, generated.as_deref())?;
            let session = cli.common.open_session().await?;
            socrates_console::run(listener, session, keys, cfg, socrates_runtime::shutdown_signal()).await?;
            Ok(())
        }
        Command::Approach { command } => match command {
            ApproachCli::Demos { out, per_gaze, seed } => approach_cli::write_demos(&out, per_gaze, seed),
            ApproachCli::Learn { demos, out } => approach_cli::learn_cmd(&demos, &out),
            ApproachCli::Bench { demos, out, seeds, samples } => approach_cli::bench(&demos, &out, seeds, &samples),
            ApproachCli::Record { person, gaze, out, demonstrator, teleop } => {
                let session = cli.common.open_session().await?;
                let opts = approach_cli::RecordOptions { person, gaze, out, demonstrator, teleop };
                approach_cli::record(session, keys, opts, socrates_runtime::shutdown_signal()).await
            }
            ApproachCli::Serve { maps, demos } => {
                let session = cli.common.open_session().await?;
                approach_cli::serve(session, keys, maps, &demos, socrates_runtime::shutdown_signal()).await
            }
            ApproachCli::Eval { demos, methods, advice, world, out, no_plots } => {
                // Every method must be one: `none` compares nothing.
                let methods: Option<Vec<ApproachMethod>> = methods.iter().map(|m| m.method()).collect();
                let methods = methods.context("approach eval needs a method other than none in --methods")?;
                approach_cli::eval_cmd(&demos, &methods, &advice, &world, &out, !no_plots).await
            }
        },
        Command::Tour { sim, goto, out, leg_timeout_s } => {
            run_tour(&cli.common, keys, &sim, goto, &out, leg_timeout_s).await
        }
        Command::Search { maps, operator_timeout_s } => {
            let session = cli.common.open_session().await?;
            let mut cfg = socrates_search::service::SearchServiceConfig::new(maps);
            cfg.operator_timeout = Duration::from_secs(operator_timeout_s);
            let priors = socrates_search::service::PriorEngine::from_env();
            socrates_search::service::run(session, keys, cfg, priors, socrates_runtime::shutdown_signal()).await?;
            Ok(())
        }
        Command::Operator { sim, target, cli: terminal } => {
            let answerer: Arc<dyn socrates_search::operator::Answerer> = match (sim, terminal) {
                (Some(map), false) => {
                    let map = AnnotatedMap::load(resolve_map(&map)?)?;
                    println!("operator: sim (answers from the {} scenario's ground truth)", map.name);
                    Arc::new(socrates_search::operator::SimOperator::new(&map, target))
                }
                (None, true) => Arc::new(socrates_search::operator::TerminalOperator),
                _ => bail!("give --sim MAP or --cli"),
            };
            let session = cli.common.open_session().await?;
            socrates_search::operator::serve(session, keys, answerer, socrates_runtime::shutdown_signal()).await?;
            Ok(())
        }
        Command::Mission { map, who, method, out, timeout_s } => {
            let map = AnnotatedMap::load(resolve_map(&map)?)?;
            let target = search_cli::target(&map, who.person.as_deref(), who.appearance, who.clue)?;
            let method = socrates_proto::SearchMethod::from(method);
            let session = cli.common.open_session().await?;
            let node = Node::new(session, keys.clone(), Service::Cli);
            search_cli::wait_for_services(&node, &[Service::Search]).await?;
            let shutdown = socrates_runtime::shutdown_signal();
            let request = search_cli::new_request(&target, &map, method, ApproachMethod::Hybrid);
            let followed =
                search_cli::start_and_follow(&node, &keys, request, Duration::from_secs(timeout_s), &shutdown).await?;
            let plot = out.join("mission.png");
            search_cli::plot(&map, &followed, &plot)?;
            search_cli::conclude(&followed, &plot)
        }
        Command::Eval {
            maps,
            methods,
            out,
            seed,
            seeds,
            threads,
            no_plots,
            generated,
            venues,
            split,
            venue_dir,
            oracle_llm,
        } => {
            let methods: Vec<socrates_proto::SearchMethod> = methods.into_iter().map(Into::into).collect();
            let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
            let seeds: Vec<u64> = (seed..seed.saturating_add(seeds)).collect();
            match generated {
                Some(n) => {
                    let made = map_cli::generate_set(&venue_dir, n, &venues, split, &out.join("maps"))?;
                    let dirs: Vec<PathBuf> = made.iter().map(|m| m.dir.clone()).collect();
                    // Hundreds of trajectory plots help nobody: only with --no-plots unset and
                    // few maps.
                    let plots = !no_plots && dirs.len() <= 4;
                    let (_, episodes) =
                        search_cli::eval(&dirs, &methods, &out, &seeds, threads, plots, oracle_llm).await?;
                    map_cli::report_generated(&methods, &episodes, &made, &out)?;
                }
                None => {
                    let maps: Vec<PathBuf> = maps.iter().map(|m| resolve_map(m)).collect::<Result<_>>()?;
                    search_cli::eval(&maps, &methods, &out, &seeds, threads, !no_plots, oracle_llm).await?;
                }
            }
            Ok(())
        }
        Command::Robot { sim } => {
            let backend = SimRobot::new(&sim_config(&sim)?)?;
            let session = cli.common.open_session().await?;
            let shutdown = socrates_runtime::shutdown_signal();
            socrates_robot::run(session, keys, backend, robot_config(&sim), shutdown).await?;
            Ok(())
        }
        Command::Router => {
            let mut common = cli.common.clone();
            common.mode = Some(socrates_runtime::Mode::Router);
            // A configuration file says where to listen (the secured one: TLS only).
            if common.listen.is_empty() && common.config.is_none() {
                common.listen = vec!["tcp/0.0.0.0:7447".into()];
            }
            let session = common.open_session().await?;
            tracing::info!(zid = %session.zid(), listen = ?common.listen, "router up");
            socrates_runtime::shutdown_signal().cancelled().await;
            session.close().await.map_err(|e| anyhow::anyhow!("closing the router: {e}"))?;
            Ok(())
        }
        Command::Alive { service, any, timeout_s } => {
            let mut common = cli.common.clone();
            // Never wait longer than the check may take.
            common.cfg.push(format!("connect/timeout_ms:{}", timeout_s * 1000));
            common.cfg.push("connect/exit_on_failure:true".into());
            let session = tokio::time::timeout(Duration::from_secs(timeout_s), common.open_session())
                .await
                .map_err(|_| socrates_runtime::RuntimeError::Timeout("reaching the Zenoh network".into()))??;
            if any {
                return Ok(());
            }
            let name = service.unwrap_or_default();
            let service = Service::ALL
                .into_iter()
                .find(|s| s.name() == name)
                .with_context(|| format!("unknown service {name:?}"))?;
            let node = Node::new(session, keys, Service::Cli);
            if node.is_alive(service, Duration::from_secs(timeout_s)).await {
                Ok(())
            } else {
                bail!("{service} is not alive")
            }
        }
        Command::Goto { x, y, map, timeout_s } => {
            let map = Arc::new(AnnotatedMap::load(resolve_map(&map)?)?);
            let session = cli.common.open_session().await?;
            let node = Node::new(session, keys.clone(), Service::Cli);
            node.wait_for(Service::Robot, Duration::from_secs(10)).await.context("robot service")?;
            let mut nav = Navigator::new(&node, &keys, map).await?;
            let shutdown = socrates_runtime::shutdown_signal();
            // One span for the drive: the robot's spans for these commands follow it.
            let span = tracing::info_span!("goto", x, y);
            let outcome = tracing::Instrument::instrument(
                nav.go_to((x, y), Duration::from_secs(timeout_s), &shutdown, |_| {}),
                span,
            )
            .await?;
            println!(
                "arrived at ({:.2}, {:.2}) after {:.1} m planned",
                outcome.final_pose.x, outcome.final_pose.y, outcome.planned_m
            );
            Ok(())
        }
        Command::Perceive { image, appearance, out, models } => {
            perceive::perceive(&image, &appearance, out.as_deref(), models.as_deref())
        }
        Command::AppearanceEval { cases, json, per_case, models } => {
            perceive::appearance_eval(&cases, json, per_case.as_ref(), models.as_deref())
        }
        Command::BenchPerception { photos, iterations, python, python_bin, models, threads, in_flight, sessions } => {
            perceive::bench(&perceive::BenchOptions {
                photos,
                iterations: iterations.max(1),
                script: python,
                python: python_bin,
                models,
                threads,
                in_flight: in_flight.max(1),
                sessions: sessions.max(1),
            })
        }
        Command::Perception { backend, perception_args } => {
            let backend = perception_args.backend(backend)?;
            let session = cli.common.open_session().await?;
            socrates_perception::service::run(session, keys, backend, socrates_runtime::shutdown_signal()).await?;
            Ok(())
        }
        Command::Estop { reason } => send_control(&cli.common, keys, RobotControl::EStop { reason }).await,
        Command::Reset => send_control(&cli.common, keys, RobotControl::Reset).await,
        Command::Prior { map, clue, json } => {
            let map = AnnotatedMap::load(resolve_map(&map)?)?;
            prior_cli::show(&map, &clue, json).await
        }
        Command::PriorEval { cases, venues, split, json, calibrate, out } => {
            let cases = prior_cli::cases(cases.as_deref(), venues.as_deref(), split)?;
            prior_cli::eval(&cases, json, calibrate, out.as_ref()).await
        }
        Command::Map { command: MapCommand::Generate { venue, seed, out, venues, targets, areas, render } } => {
            map_cli::generate_one(&venues, &venue, seed, targets, areas, &out, render.as_deref())
        }
        Command::Map { command: MapCommand::ClueCases { venues, split, out } } => {
            let cases = prior_cli::cases(None, Some(&venues), split)?;
            std::fs::write(&out, socrates_map::venue::write_cases(&cases))
                .with_context(|| format!("writing {}", out.display()))?;
            println!("{} clue cases -> {}", cases.len(), out.display());
            Ok(())
        }
        Command::Map { command: MapCommand::Render { map, out, scale } } => {
            let map = AnnotatedMap::load(resolve_map(&map)?)?;
            let overlay = render::Overlay {
                title: Some(format!("{}: {}", map.name, map.scenario.description)),
                ..Default::default()
            };
            render::render(&map, &overlay, scale).save(&out).with_context(|| format!("writing {}", out.display()))?;
            println!(
                "{}: {} areas, {} people, {} distractors -> {}",
                map.name,
                map.areas.len(),
                map.scenario.people.len(),
                map.scenario.distractors.len(),
                out.display()
            );
            Ok(())
        }
        Command::Sim { command: SimCommand::DetectionRange { sim, models } } => {
            let cfg = sim_config(&sim)?;
            anyhow::ensure!(cfg.sprites.is_some(), "--sprites is needed: the detector does not see painted figures");
            perceive::detection_range(cfg, models.as_deref())
        }
        Command::Sim { command: SimCommand::Snapshot { sim, pose, out } } => {
            let mut cfg = sim_config(&sim)?;
            cfg.start = Some(pose);
            let robot = SimRobot::new(&cfg)?;
            let frame = robot.sensors().camera(pose, socrates_proto::now_ns()).context("no camera")?;
            let img = image::RgbImage::from_raw(frame.image.width, frame.image.height, frame.image.data)
                .context("frame is not raw RGB")?;
            img.save(&out).with_context(|| format!("writing {}", out.display()))?;
            for p in frame.sim_truth.unwrap_or_default() {
                println!(
                    "{:>10}  {:.1} m  bearing {:+.0}°  visible {:.0}%  box ({:.0},{:.0})-({:.0},{:.0})",
                    p.person_id,
                    p.distance_m,
                    p.bearing_rad.to_degrees(),
                    p.visible_fraction * 100.0,
                    p.bbox.x1,
                    p.bbox.y1,
                    p.bbox.x2,
                    p.bbox.y2
                );
            }
            println!("frame -> {}", out.display());
            Ok(())
        }
    }
}

async fn send_control(common: &CommonArgs, keys: Keys, control: RobotControl) -> Result<()> {
    let session = common.open_session().await?;
    let node = Node::new(session, keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, Duration::from_secs(10)).await.context("robot service")?;
    let publisher = node.publisher::<RobotControl>(keys.cmd_control(), Qos::Safety).await?;
    let mut state = node.latest::<RobotState>(keys.robot_state()).await?;
    // Repeat until the robot's state shows the change (a single sample can be lost in a
    // reconnect), for at most two seconds.
    let want_stopped = matches!(control, RobotControl::EStop { .. });
    let deadline = tokio::time::Instant::now() + Duration::from_secs(2);
    while tokio::time::Instant::now() < deadline {
        publisher.put(&control).await?;
        if let Ok(Some(s)) = tokio::time::timeout(Duration::from_millis(200), state.next()).await {
            if s.msg.estopped == want_stopped {
                println!("robot {}", if want_stopped { "E-stopped" } else { "reset" });
                return Ok(());
            }
        }
    }
    bail!("the robot did not confirm within 2 s")
}

/// The console's password hash, and the password itself when it was made here.
fn console_password(args: &ConsoleAuthArgs) -> Result<(String, Option<String>)> {
    // An empty value (compose passes unset variables as "") means none was given.
    if let Some(h) = args.password_hash.as_deref().map(str::trim).filter(|h| !h.is_empty()) {
        return Ok((h.to_owned(), None));
    }
    if let Some(f) = &args.password_hash_file {
        let h = std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
        return Ok((h.trim().to_owned(), None));
    }
    let password = socrates_console::random_password();
    Ok((socrates_console::hash_password(&password)?, Some(password)))
}

fn print_console_url(listener: &tokio::net::TcpListener, generated: Option<&str>) -> Result<()> {
    let addr = listener.local_addr()?;
    println!("console: open http://{addr}/");
    match generated {
        Some(p) => {
            println!("console: log in with the password {p} (made for this run; give --password-hash to choose one)")
        }
        None => println!("console: log in with the configured password"),
    }
    Ok(())
}

/// Options of `socrates run`.
#[derive(Debug)]
struct RunOptions {
    method: SearchMethodArg,
    approach: ApproachArg,
    demos: Option<PathBuf>,
    perception: PerceptionKind,
    perception_args: PerceptionArgs,
    operator: String,
    out: PathBuf,
    timeout: Duration,
    /// Serve the console here (with this password hash, and the password if made here)
    /// instead of starting a mission.
    console: Option<(std::net::SocketAddr, (String, Option<String>))>,
}

/// The embedded default: nothing outside this machine can join unless asked to.
fn local_common(common: &CommonArgs) -> CommonArgs {
    let mut common = common.clone();
    if common.listen.is_empty() && common.config.is_none() {
        common.listen = vec!["tcp/127.0.0.1:0".into()];
    }
    common
}

/// `socrates run`: every service in one process on one Zenoh session, and one mission.
async fn run_mission(common: &CommonArgs, keys: Keys, sim: &SimArgs, who: WhoArgs, opts: RunOptions) -> Result<()> {
    let cfg = sim_config(sim)?;
    let map = AnnotatedMap::load(&cfg.map_dir)?;
    let target = search_cli::target(&map, who.person.as_deref(), who.appearance, who.clue)?;
    let method = socrates_proto::SearchMethod::from(opts.method);
    let perception = opts.perception_args.backend(opts.perception)?;
    // With the console, the person at the page answers.
    let operator = if opts.console.is_some() { "none" } else { opts.operator.as_str() };
    let answerer = search_cli::answerer(operator, &map, target.person.clone())?;
    let backend = SimRobot::new(&cfg)?;
    let maps_dir = cfg.map_dir.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let prior = if std::env::var_os("SOCRATES_LLM_URL").is_some() {
        "LLM prior"
    } else {
        "embedding prior (no LLM configured)"
    };
    if opts.console.is_some() {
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
    let session = local_common(common).open_session().await?;
    let shutdown = socrates_runtime::shutdown_signal();
    let services = CancellationToken::new();
    let mut tasks = Vec::new();
    let robot =
        tokio::spawn(socrates_robot::run(session.clone(), keys.clone(), backend, robot_config(sim), services.clone()));
    tasks.push(tokio::spawn(socrates_perception::service::run(
        session.clone(),
        keys.clone(),
        perception,
        services.clone(),
    )));
    let approach = opts.approach.method();
    if approach.is_some() {
        let demos = opts.demos.clone().unwrap_or_else(|| approach_cli::default_demos_near(&maps_dir));
        let learned = approach_cli::learn_from(&demos)?;
        tasks.push(approach_cli::spawn(&session, &keys, maps_dir.clone(), learned, &services)?);
    }
    // A person at the console takes longer to answer than the sim operator.
    let operator_timeout = if opts.console.is_some() { Duration::from_secs(300) } else { Duration::from_secs(60) };
    tasks.push(search_cli::spawn_search(&session, &keys, maps_dir.clone(), operator_timeout, &services));
    if let Some(a) = answerer {
        tasks.push(search_cli::spawn_operator(&session, &keys, a, &services));
    }
    if let Some((addr, (hash, generated))) = opts.console {
        let listener = tokio::net::TcpListener::bind(addr).await.with_context(|| format!("listening on {addr}"))?;
        let mut cfg = socrates_console::ConsoleConfig::new(hash, maps_dir);
        cfg.default_map = Some(map.name.clone());
        cfg.demos_out = opts.out.join("recorded-demonstrations.json");
        print_console_url(&listener, generated.as_deref())?;
        println!("console: the robot, perception, search and approach run here; Ctrl-C ends");
        let result = socrates_console::run(listener, session.clone(), keys.clone(), cfg, shutdown.clone()).await;
        services.cancel();
        for t in tasks {
            let _ = t.await;
        }
        let _ = robot.await;
        return result.map_err(Into::into);
    }
    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    let result = async {
        let mut needed = vec![Service::Robot, Service::Perception, Service::Search];
        if approach.is_some() {
            needed.push(Service::Approach);
        }
        search_cli::wait_for_services(&node, &needed).await?;
        let request = search_cli::new_request(&target, &map, method, approach.unwrap_or(ApproachMethod::Baseline));
        search_cli::start_and_follow(&node, &keys, request, opts.timeout, &shutdown).await
    }
    .await;
    services.cancel();
    for t in tasks {
        let _ = t.await;
    }
    let _ = robot.await;
    let followed = result?;
    let plot = opts.out.join("trajectory.png");
    search_cli::plot(&map, &followed, &plot)?;
    search_cli::conclude(&followed, &plot)
}

/// `socrates tour`: the robot alone, driving a tour of the areas.
async fn run_tour(
    common: &CommonArgs,
    keys: Keys,
    sim: &SimArgs,
    goto: Vec<(f64, f64)>,
    out: &Path,
    leg_timeout_s: u64,
) -> Result<()> {
    let cfg = sim_config(sim)?;
    let backend = SimRobot::new(&cfg)?;
    let map = Arc::new(AnnotatedMap::load(&cfg.map_dir)?);
    let start = backend.pose();
    let session = local_common(common).open_session().await?;
    let shutdown = socrates_runtime::shutdown_signal();
    let robot_shutdown = CancellationToken::new();
    let robot = tokio::spawn(socrates_robot::run(
        session.clone(),
        keys.clone(),
        backend,
        robot_config(sim),
        robot_shutdown.clone(),
    ));

    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, Duration::from_secs(10)).await.context("robot service did not start")?;
    let goals = if goto.is_empty() {
        let planner = GridPlanner::new(&map.grid, socrates_nav::PLAN_RADIUS_M);
        tour::area_tour(&map, &planner, (start.x, start.y))
    } else {
        goto.into_iter().map(|p| (format!("({:.1}, {:.1})", p.0, p.1), p)).collect()
    };
    let result = tour::drive(&node, &keys, map.clone(), goals, Duration::from_secs(leg_timeout_s), &shutdown).await;
    robot_shutdown.cancel();
    let _ = robot.await;
    let report = result?;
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
