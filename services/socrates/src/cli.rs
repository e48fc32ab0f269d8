//! The command line: every command's arguments, and the parsers they share.
//!
//! Commands that open a Zenoh session carry [`CommonArgs`] (`--connect`, `--mode`, ...); the
//! offline ones (`eval`, `map`, `prior`, ...) do not, so their `--help` lists only what they use.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use socrates_proto::{ApproachMethod, Pose2D};
use socrates_robot::RobotConfig;
use socrates_runtime::CommonArgs;
use socrates_sim::SimConfig;

use crate::{approach_cli, perceive};

#[derive(Debug, Parser)]
#[command(name = "socrates", version, about = "Find a person from a text description, then walk up to them.")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Where the robot is and what the simulator draws.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// Map folder (`maps/house`) or the name of one under `$SOCRATES_MAPS`.
    #[arg(long, default_value = "maps/house")]
    pub map: String,
    /// Start pose `x,y,theta` (metres, radians); the map's default start otherwise.
    #[arg(long, value_parser = parse_pose)]
    pub start: Option<Pose2D>,
    /// Folder of person cut-outs (`sprites.csv` + PNGs) to draw people as real photos.
    #[arg(long, env = "SOCRATES_SPRITES")]
    pub sprites: Option<PathBuf>,
    /// Camera frames per second (0 = no camera).
    #[arg(long, default_value_t = 5.0)]
    pub camera_hz: f64,
}

/// The simulated perception's noise (`--perception sim` / `--backend sim`).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct SimNoiseArgs {
    /// The probability that the simulated perception reports a similar colour instead of the
    /// true one (its noise model, docs/perception.md; default 0.12). 0 makes it exact, for
    /// tests about something else (the compose fault suite, the README job's test).
    #[arg(long, value_parser = parse_probability)]
    pub sim_confusion: Option<f64>,
    /// An exact simulated perception: no missed detections (whatever the distance or angle;
    /// walls and furniture still hide people) and no misread colours.
    #[arg(long, conflicts_with = "sim_confusion")]
    pub sim_exact: bool,
}

impl SimNoiseArgs {
    pub fn oracle(&self) -> socrates_sim::SimOracle {
        let mut noise =
            if self.sim_exact { socrates_sim::OracleNoise::exact() } else { socrates_sim::OracleNoise::default() };
        noise.confusion = self.sim_confusion.unwrap_or(noise.confusion);
        socrates_sim::SimOracle { noise }
    }
}

/// Which perception backend answers (`--perception` of `run`, `--backend` of `perception`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PerceptionKind {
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
pub enum SearchMethodArg {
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
pub enum ApproachArg {
    Baseline,
    Lfd,
    Kd,
    Hybrid,
    /// No approach: the mission ends when the operator confirms the person.
    None,
}

impl ApproachArg {
    pub fn method(self) -> Option<ApproachMethod> {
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
pub struct PerceptionArgs {
    /// The offline models' folder (default: `SOCRATES_MODELS`).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// VLM base URL, e.g. `http://workstation:8000/v1`.
    #[arg(long, env = "SOCRATES_VLM_URL")]
    pub vlm_url: Option<String>,
    /// VLM model name.
    #[arg(long, env = "SOCRATES_VLM_MODEL", default_value = "default")]
    pub vlm_model: String,
    /// VLM request timeout, seconds.
    #[arg(long, default_value_t = 20)]
    pub vlm_timeout_s: u64,
    /// CLIP model folder for the `clip` backend (see docs/perception.md).
    #[arg(long, env = "SOCRATES_CLIP_MODELS")]
    pub clip_models: Option<PathBuf>,
    #[command(flatten)]
    pub noise: SimNoiseArgs,
}

impl PerceptionArgs {
    /// The one place a perception backend is made from the command line.
    pub fn backend(&self, kind: PerceptionKind) -> Result<Arc<dyn socrates_perception::PerceptionBackend>> {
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
pub struct WhoArgs {
    /// A person of the map's scenario (their appearance and clue; the sim operator then
    /// confirms exactly them). The scenario's first person when nothing is given.
    #[arg(long)]
    pub person: Option<String>,
    /// Appearance t1, e.g. "wearing a white shirt with black hair".
    #[arg(long)]
    pub appearance: Option<String>,
    /// Location clue t2, e.g. "dad and cooking for dinner".
    #[arg(long)]
    pub clue: Option<String>,
}

/// The host (and port, when given) of a `--public-url`.
pub fn public_host(url: &str) -> Result<String> {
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
pub struct ConsoleAuthArgs {
    /// Argon2id PHC string (`socrates console --hash-password` makes one).
    #[arg(long, env = "SOCRATES_CONSOLE_PASSWORD_HASH", hide_env_values = true)]
    pub password_hash: Option<String>,
    /// A file holding that PHC string.
    #[arg(long, env = "SOCRATES_CONSOLE_PASSWORD_HASH_FILE", conflicts_with = "password_hash")]
    pub password_hash_file: Option<PathBuf>,
}

// Parsed once per process: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the whole system in this process on the simulator (in-process Zenoh, no router):
    /// robot, perception, search and an operator; search for a person, print the mission's
    /// events and outcome, and write a trajectory plot.
    Run(RunArgs),
    /// Serve the operator console alone (a Zenoh client of a running system).
    Console(ConsoleArgs),
    /// The approach phase's tools: demonstrations, reward learning, evaluation.
    Approach {
        #[command(subcommand)]
        command: ApproachCli,
    },
    /// Drive a tour of the map's areas (or the given --goto points) in one process, and plot it.
    Tour(TourArgs),
    /// Run the search service alone (missions on the maps under --maps).
    Search(SearchArgs),
    /// Answer "is this the person?" questions: from the simulator's ground truth (`--sim MAP`)
    /// or at this terminal (`--cli`).
    Operator(OperatorArgs),
    /// Start a mission on a running system and follow it to the end.
    Mission(MissionArgs),
    /// The paper's simulation benchmark: each scenario person from each start pose, per
    /// method, fast-forward with the sim-oracle perception and the sim operator.
    Eval(EvalArgs),
    /// Run the robot service alone (the simulator, or a Spot with `--backend spot`).
    Robot(RobotArgs),
    /// Serve a fake Spot whose body and camera are the simulator (for `robot --backend spot`).
    FakeSpot(FakeSpotArgs),
    /// Run a Zenoh router (for deployments across machines; give `--listen tcp/0.0.0.0:7447`).
    Router(RouterArgs),
    /// For container health checks: exit 0 when SERVICE's liveliness token is visible (with
    /// `--any`: when the Zenoh network can be reached at all), 1 when not, within the timeout.
    Alive(AliveArgs),
    /// Drive a running robot to `x y` on its map.
    Goto(GotoArgs),
    /// Latch the robot's E-stop.
    Estop(EstopArgs),
    /// Clear the robot's E-stop.
    Reset(ResetArgs),
    /// Find people in a photo, check an appearance description, read their gaze.
    Perceive(PerceiveArgs),
    /// Measure the appearance model on labelled cases (CSV: image,appearance,expected).
    AppearanceEval(AppearanceEvalArgs),
    /// Benchmark: per-frame detect + appearance + gaze, Rust and the Python reference
    /// (onnxruntime, same models and pre-processing) side by side.
    BenchPerception(BenchPerceptionArgs),
    /// Run the perception service alone.
    Perception(PerceptionServiceArgs),
    /// Print the search prior: each area's probability for a clue, likeliest first (LLM when
    /// `SOCRATES_LLM_URL` is set, else the embedding prior).
    Prior(PriorArgs),
    /// Measure the prior on clue cases: top-1, top-3, mean p of the true area, how often it
    /// gets below 0.05; overall, per venue and per clue kind. The JSON report is the last line.
    PriorEval(PriorEvalArgs),
    /// Map tools.
    Map {
        #[command(subcommand)]
        command: MapCommand,
    },
    /// The ROS 2 bridge alone: the robot's map, TF, scan, camera and search prior as ROS 2
    /// topics in rmw_zenoh's formats (RViz2, `ros2 topic echo` with `rmw_zenoh_cpp` on the same
    /// Zenoh network), and `/cmd_vel` as teleop through the robot's safety gate.
    Ros2(Ros2Args),
    /// Print a mission recording's timeline (`socrates run --record FILE`) and its topics.
    Replay(ReplayArgs),
    /// Simulator tools.
    Sim {
        #[command(subcommand)]
        command: SimCommand,
    },
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    #[command(flatten)]
    pub who: WhoArgs,
    /// Search method.
    #[arg(long, value_enum, default_value_t = SearchMethodArg::Socrates)]
    pub method: SearchMethodArg,
    /// Approach method after the person is confirmed (`none`: the mission ends at the
    /// confirmation).
    #[arg(long, value_enum, default_value_t = ApproachArg::Hybrid)]
    pub approach: ApproachArg,
    /// Demonstrations the approach learns its reward from.
    #[arg(long, env = "SOCRATES_DEMOS")]
    pub demos: Option<PathBuf>,
    /// Perception backend: `sim` (simulator ground truth with noise), `offline` (the ONNX
    /// models; use with --sprites so people are photos), `vlm` or `clip`.
    #[arg(long, value_enum, default_value_t = PerceptionKind::Sim)]
    pub perception: PerceptionKind,
    #[command(flatten)]
    pub perception_args: PerceptionArgs,
    /// Who answers "is this the person?": `sim` (ground truth), `cli` (you, on this
    /// terminal) or `none` (another process: a console or `socrates operator`).
    #[arg(long, default_value = "sim")]
    pub operator: String,
    /// Output folder for the trajectory plot.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 900)]
    pub timeout_s: u64,
    /// Serve the operator console at this address instead of starting a mission: log in at
    /// the printed URL, start missions and answer "is this the person?" with the mouse
    /// (`--console` alone: 127.0.0.1:8080). Runs until Ctrl-C.
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    pub console: Option<std::net::SocketAddr>,
    #[command(flatten)]
    pub console_auth: ConsoleAuthArgs,
    /// Run the ROS 2 bridge beside the mission (see `socrates ros2`).
    #[arg(long)]
    pub ros2: bool,
    #[command(flatten)]
    pub ros2_options: Ros2Options,
    /// Record every message of the mission to this MCAP file (Foxglove opens it;
    /// `socrates replay FILE` prints its timeline).
    #[arg(long)]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub net: CommonArgs,
}

/// How the ROS 2 bridge shows itself.
#[derive(Debug, Clone, clap::Args)]
pub struct Ros2Options {
    /// The ROS domain (`ROS_DOMAIN_ID`).
    #[arg(long = "ros-domain", visible_alias = "domain", env = "ROS_DOMAIN_ID", default_value_t = 0)]
    pub domain: u32,
    /// The ROS 2 distribution the tools run: `humble` (no type hashes in keys), `jazzy`, `kilted`.
    #[arg(long = "ros-distro", default_value = "jazzy")]
    pub distro: String,
    /// The ROS namespace of every topic.
    #[arg(long = "ros-namespace", default_value = "/")]
    pub namespace: String,
    /// Do not drive the robot from `/cmd_vel`.
    #[arg(long)]
    pub no_teleop: bool,
}

#[derive(Debug, clap::Args)]
pub struct Ros2Args {
    #[command(flatten)]
    pub ros2: Ros2Options,
    /// The map to publish on `/map` (a folder, or a name under maps/).
    #[arg(long)]
    pub map: Option<String>,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// An MCAP file.
    pub file: PathBuf,
    /// Every message, not only the mission events.
    #[arg(long)]
    pub all: bool,
}

#[derive(Debug, clap::Args)]
pub struct ConsoleArgs {
    /// HTTP address to serve on (`--listen` is Zenoh's). Loopback by default: put it behind
    /// a TLS proxy, or give 0.0.0.0:8080 on a trusted network, to reach it from elsewhere.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: std::net::SocketAddr,
    /// Folder of map folders.
    #[arg(long, env = "SOCRATES_MAPS", default_value = "maps")]
    pub maps: PathBuf,
    /// Map preselected on the page.
    #[arg(long)]
    pub map: Option<String>,
    /// Demonstrations recorded from the page are appended to this file.
    #[arg(long, default_value = "out/recorded-demonstrations.json")]
    pub demos_out: PathBuf,
    /// Mark the session cookie `Secure` (the console is served over HTTPS by a proxy).
    #[arg(long)]
    pub secure_cookie: bool,
    /// The URL browsers reach the console at when that is a host name (a proxy's
    /// `https://console.lab.example`); repeatable. IP addresses and localhost always work;
    /// any other Host is refused (DNS rebinding).
    #[arg(long = "public-url")]
    pub public_urls: Vec<String>,
    /// Read a password on stdin, print its Argon2id hash (for --password-hash) and exit.
    #[arg(long)]
    pub hash_password: bool,
    #[command(flatten)]
    pub auth: ConsoleAuthArgs,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct TourArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    /// Visit these points `x,y` in order instead of touring the areas (repeatable).
    #[arg(long = "goto", value_parser = parse_point)]
    pub goto: Vec<(f64, f64)>,
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Give up on a leg after this many seconds.
    #[arg(long, default_value_t = 120)]
    pub leg_timeout_s: u64,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct SearchArgs {
    /// Folder of map folders; a mission's map names one.
    #[arg(long, env = "SOCRATES_MAPS", default_value = "maps")]
    pub maps: PathBuf,
    /// Seconds to wait for the operator's answer before skipping a candidate.
    #[arg(long, default_value_t = 60)]
    pub operator_timeout_s: u64,
    /// Record every message on the robot's keys to this MCAP file while the service runs
    /// (completed at Ctrl-C).
    #[arg(long)]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct OperatorArgs {
    /// Answer from the scenario of this map (benchmarks and demos only).
    #[arg(long, conflicts_with = "cli")]
    pub sim: Option<String>,
    /// With --sim: the scenario person being looked for.
    #[arg(long, requires = "sim")]
    pub target: Option<String>,
    /// Ask the person at this terminal.
    #[arg(long)]
    pub cli: bool,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct MissionArgs {
    /// The map the robot is on.
    #[arg(long, default_value = "maps/house")]
    pub map: String,
    #[command(flatten)]
    pub who: WhoArgs,
    #[arg(long, value_enum, default_value_t = SearchMethodArg::Socrates)]
    pub method: SearchMethodArg,
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 900)]
    pub timeout_s: u64,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Map folders, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "maps/house,maps/office")]
    pub maps: Vec<String>,
    /// Methods, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cow,cow-indirect,knowledge-prior,socrates")]
    pub methods: Vec<SearchMethodArg>,
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
    /// Seed of the perception noise (the first one, with `--seeds`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run every episode under this many noise seeds (`--seed`, `--seed` + 1, ...) and report
    /// the spread over seeds and whether the paper's ordering holds beyond it.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub seeds: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Skip the trajectory plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Instead of --maps: generate this many buildings (venues in turn, seeds 0, 1, ...)
    /// into OUT/maps and run on them, reported overall, per split and per venue.
    #[arg(long)]
    pub generated: Option<usize>,
    /// With --generated: only these venues (comma-separated).
    #[arg(long, value_delimiter = ',', requires = "generated")]
    pub venues: Vec<String>,
    /// With --generated: only the `tune` or the `holdout` venues.
    #[arg(long, requires = "generated")]
    pub split: Option<socrates_map::venue::Split>,
    /// Folder of venue files, for --generated.
    #[arg(long, default_value = "maps/venues")]
    pub venue_dir: PathBuf,
    /// People walk: their routes, and everyone without one wanders about the area they stand in;
    /// time passes with the robot's actions (0.5 m/s driving, 1 s a turn, 4 s an answer).
    #[arg(long)]
    pub moving: bool,
    /// The search remembers the people the operator rejected by their colours too, not by
    /// position alone (off by default; docs/search.md, "Walking people").
    #[arg(long)]
    pub reid: bool,
    /// Diagnostic: a prior from an LLM whose every answer names the target's true area
    /// (how well the search does with a perfect language model).
    #[arg(long)]
    pub oracle_llm: bool,
}

#[derive(Debug, clap::Args)]
pub struct RobotArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    #[command(flatten)]
    pub spot: SpotArgs,
    #[command(flatten)]
    pub net: CommonArgs,
}

/// Which robot the robot service drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendKind {
    /// The simulator on `--map`.
    Sim,
    /// A Boston Dynamics Spot over its gRPC API (a build with `--features spot`; docs/robot.md).
    Spot,
}

/// The Spot backend's settings. Credentials never come from the command line.
#[derive(Debug, Clone, clap::Args)]
pub struct SpotArgs {
    #[arg(long, value_enum, default_value = "sim")]
    pub backend: BackendKind,
    /// The Spot's address (with `--backend spot`).
    #[arg(long, env = "SOCRATES_SPOT_HOSTNAME", required_if_eq("backend", "spot"))]
    pub hostname: Option<String>,
    /// The Spot API port.
    #[arg(long, default_value_t = 443)]
    pub spot_port: u16,
    /// The CA certificate (PEM) that signed the robot's certificate.
    #[arg(long, env = "SOCRATES_SPOT_CA", required_if_eq("backend", "spot"))]
    pub spot_ca: Option<PathBuf>,
    /// A file of `username=` and `password=` lines, mode 600; without it the credentials come
    /// from SOCRATES_SPOT_USERNAME and SOCRATES_SPOT_PASSWORD.
    #[arg(long, env = "SOCRATES_SPOT_CREDENTIALS")]
    pub spot_credentials: Option<PathBuf>,
    /// With no E-stop check-in for this long the robot cuts its motors, seconds.
    #[arg(long, default_value_t = 5.0)]
    pub spot_estop_timeout_s: f64,
}

/// `socrates fake-spot`: a fake Spot on the simulator, for trying `--backend spot` without one.
#[derive(Debug, clap::Args)]
pub struct FakeSpotArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    /// Where the fake's API listens.
    #[arg(long, default_value = "127.0.0.1:8443")]
    pub listen: std::net::SocketAddr,
    /// Where to write the fake's CA certificate (PEM), for `--spot-ca`.
    #[arg(long, default_value = "fake-spot-ca.pem")]
    pub ca_out: PathBuf,
    /// Where to write its credentials (mode 600), for `--spot-credentials`.
    #[arg(long, default_value = "fake-spot.cred")]
    pub credentials_out: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct RouterArgs {
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct AliveArgs {
    /// robot, perception, search, approach, console, operator.
    #[arg(required_unless_present = "any")]
    pub service: Option<String>,
    #[arg(long)]
    pub any: bool,
    #[arg(long, default_value_t = 3)]
    pub timeout_s: u64,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct GotoArgs {
    pub x: f64,
    pub y: f64,
    /// The map the robot is on (for planning).
    #[arg(long, default_value = "maps/house")]
    pub map: String,
    #[arg(long, default_value_t = 120)]
    pub timeout_s: u64,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct EstopArgs {
    #[arg(long, default_value = "operator (cli)")]
    pub reason: String,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct ResetArgs {
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct PerceiveArgs {
    pub image: PathBuf,
    #[arg(long)]
    pub appearance: String,
    /// Write the image with boxes and the answer drawn on it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Model folder (default: $SOCRATES_MODELS).
    #[arg(long)]
    pub models: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct AppearanceEvalArgs {
    /// Case files (`image,appearance,expected`); repeat to pool several.
    #[arg(long, required = true)]
    pub cases: Vec<PathBuf>,
    /// Print one JSON object with the metrics (the cross-validation's with `--folds`).
    #[arg(long)]
    pub json: bool,
    /// Write per-case results (with the evidence) to this CSV (held-out answers with `--folds`).
    #[arg(long)]
    pub per_case: Option<PathBuf>,
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Judge with these parameters (JSON, the fields of `params.json`; missing ones keep the
    /// shipped values) instead of the shipped ones.
    #[arg(long, conflicts_with = "folds")]
    pub params: Option<PathBuf>,
    /// K-fold cross-validation of the judge's thresholds: each fold of photos is judged by
    /// parameters fitted on the others; reports the held-out numbers.
    #[arg(long, value_parser = clap::value_parser!(u32).range(2..=50))]
    pub folds: Option<u32>,
    /// The shuffle of photos into folds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// With `--folds`: fitting maximises balanced accuracy less any shortfall of precision
    /// below this (0: balanced accuracy alone).
    #[arg(long, default_value_t = 0.0, requires = "folds")]
    pub precision_floor: f64,
    /// With `--folds`: write `cross_validation.json`, `params.json` (fitted on every case) and
    /// `errors.csv` here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct BenchPerceptionArgs {
    /// Folder of photos.
    #[arg(long)]
    pub photos: PathBuf,
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
    /// The Python reference script (its packages: `requirements.txt` beside it).
    #[arg(long, default_value = "services/perception/bench/reference.py")]
    pub python: PathBuf,
    /// The Python interpreter for the reference; by default the benchmarks' own virtual
    /// environment (`$SOCRATES_BENCH_VENV`, else `~/.cache/socrates/bench-venv`), made and
    /// given the pinned packages on first use.
    #[arg(long)]
    pub python_bin: Option<PathBuf>,
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// ONNX Runtime intra-op threads (both sides).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Frames in flight in the pipelined pass (both sides).
    #[arg(long, default_value_t = socrates_perception::service::PIPELINE_DEPTH)]
    pub in_flight: usize,
    /// Sessions of each model on the Rust side (frames that run one model at once; the
    /// Python side runs concurrent calls on one session).
    #[arg(long, default_value_t = 1)]
    pub sessions: usize,
}

#[derive(Debug, clap::Args)]
pub struct PerceptionServiceArgs {
    /// `offline` (ONNX models, real photos), `vlm` (an OpenAI-compatible multimodal chat
    /// endpoint), `clip` (ONNX CLIP-style towers) — both with the offline models for
    /// detection and gaze — or `sim` (simulator ground truth with noise, for benchmarks).
    #[arg(long, value_enum, default_value_t = PerceptionKind::Offline)]
    pub backend: PerceptionKind,
    #[command(flatten)]
    pub perception_args: PerceptionArgs,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct PriorArgs {
    /// Map folder or name.
    #[arg(long)]
    pub map: String,
    /// Location clue t2, e.g. "a nurse updating patient charts".
    #[arg(long)]
    pub clue: String,
    /// One JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct PriorEvalArgs {
    /// CSV with columns venue,areas,clue,expected (areas separated by `|`).
    #[arg(long, conflicts_with = "venues")]
    pub cases: Option<PathBuf>,
    /// Or every clue of the venue banks in this folder (`maps/venues`).
    #[arg(long)]
    pub venues: Option<PathBuf>,
    /// With --venues: only the `tune` or the `holdout` venues.
    #[arg(long, requires = "venues")]
    pub split: Option<socrates_map::venue::Split>,
    /// Print the JSON report as the last line.
    #[arg(long)]
    pub json: bool,
    /// Also fit the embedding prior's calibration (sharpness x uniform mix) on these cases.
    #[arg(long)]
    pub calibrate: bool,
    /// Write per-case results (cases.csv) and the report (report.json) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum ApproachCli {
    /// Write the scripted expert's (synthetic) demonstration set.
    Demos(ApproachDemosArgs),
    /// Run the approach service: answer `svc/approach` hand-offs from the search service and
    /// drive the robot to the person.
    Serve(ApproachServeArgs),
    /// Benchmark the KDMRL solve and FMT*, and write the problems for the Python references
    /// (`bench/approach/run.sh` runs both and prints them side by side).
    Bench(ApproachBenchArgs),
    /// Record a demonstration from a running robot while someone drives it to a person (this
    /// terminal's teleop with --teleop, or any other driver), and append it to a file.
    Record(ApproachRecordArgs),
    /// Learn the KDMRL reward from demonstrations and save it.
    Learn(ApproachLearnArgs),
    /// Evaluate the approach methods from a ring of starts, with and without gaze: a table of
    /// comfort proxies, trajectory plots (Fig. 7) and reward plots (Fig. 6).
    Eval(ApproachEvalArgs),
}

#[derive(Debug, clap::Args)]
pub struct ApproachDemosArgs {
    #[arg(long, default_value = approach_cli::DEFAULT_DEMOS)]
    pub out: PathBuf,
    /// Demonstrations per gaze value (the paper had 18 in all).
    #[arg(long, default_value_t = 9)]
    pub per_gaze: usize,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

#[derive(Debug, clap::Args)]
pub struct ApproachServeArgs {
    #[arg(long, env = "SOCRATES_MAPS", default_value = "maps")]
    pub maps: PathBuf,
    #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
    pub demos: PathBuf,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct ApproachBenchArgs {
    #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
    pub demos: PathBuf,
    #[arg(long, default_value = "out/bench-approach")]
    pub out: PathBuf,
    /// Seeds per FMT* sample count.
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// FMT* sample counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1000,5000,20000")]
    pub samples: Vec<usize>,
}

#[derive(Debug, clap::Args)]
pub struct ApproachRecordArgs {
    /// The person's pose `x,y,theta` (map frame; theta is where they face).
    #[arg(long, value_parser = parse_pose)]
    pub person: Pose2D,
    /// 1 when the person looks at the robot, 0 when not.
    #[arg(long)]
    pub gaze: u8,
    #[arg(long)]
    pub out: PathBuf,
    /// Who is driving.
    #[arg(long, default_value = "operator")]
    pub demonstrator: String,
    /// Drive from this terminal: w/s forward/back, a/d left/right, q/e turn, x stop, then Enter.
    #[arg(long)]
    pub teleop: bool,
    #[command(flatten)]
    pub net: CommonArgs,
}

#[derive(Debug, clap::Args)]
pub struct ApproachLearnArgs {
    #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
    pub demos: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct ApproachEvalArgs {
    #[arg(long, env = "SOCRATES_DEMOS", default_value = approach_cli::DEFAULT_DEMOS)]
    pub demos: PathBuf,
    #[arg(long, value_enum, value_delimiter = ',', default_value = "baseline,lfd,kd,hybrid")]
    pub methods: Vec<ApproachArg>,
    /// Advice for kd/hybrid: `auto` (the LLM when SOCRATES_LLM_URL is set, else the
    /// synthetic advisor), `llm`, `synthetic` or `none`.
    #[arg(long, default_value = "auto")]
    pub advice: String,
    /// Around the person: `open` floor (the paper's study) or a `cluttered` room (a wall
    /// behind them, a table, a chair, a plant).
    #[arg(long, default_value = "open")]
    pub world: String,
    #[arg(long, default_value = "out/approach")]
    pub out: PathBuf,
    #[arg(long)]
    pub no_plots: bool,
}

#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Generate a building of a venue type (rooms, corridor, doors, furniture, labelled areas,
    /// targets with clues from the venue's bank, look-alikes, people in the way, starts, budget)
    /// as a map folder; prints what it made.
    Generate(MapGenerateArgs),
    /// Write the clue cases of the venue banks as a CSV for `prior-eval --cases`.
    ClueCases(MapClueCasesArgs),
    /// Check a map folder and draw it (areas, people, starts) to a PNG.
    Render(MapRenderArgs),
}

#[derive(Debug, clap::Args)]
pub struct MapGenerateArgs {
    /// Venue name: a file `VENUE.yaml` in --venues (hospital, school, airport, ...).
    #[arg(long)]
    pub venue: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Map folder to write (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Folder of venue files.
    #[arg(long, default_value = "maps/venues")]
    pub venues: PathBuf,
    /// Targets (two starts each).
    #[arg(long, default_value_t = 6)]
    pub targets: usize,
    /// Labelled rooms (at most the venue's areas).
    #[arg(long, default_value_t = 8)]
    pub areas: usize,
    /// Also draw it to this PNG.
    #[arg(long)]
    pub render: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct MapClueCasesArgs {
    /// Folder of venue files.
    #[arg(long, default_value = "maps/venues")]
    pub venues: PathBuf,
    /// Only the `tune` or the `holdout` venues.
    #[arg(long)]
    pub split: Option<socrates_map::venue::Split>,
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, clap::Args)]
pub struct MapRenderArgs {
    pub map: String,
    #[arg(long)]
    pub out: PathBuf,
    /// Pixels per metre.
    #[arg(long, default_value_t = 40.0)]
    pub scale: f64,
}

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// The real detector and appearance model against the sim oracle on simulated people (photo
    /// sprites), by distance.
    DetectionRange(SimDetectionRangeArgs),
    /// Render one camera frame from a pose to a PNG (and print who is in view).
    Snapshot(SimSnapshotArgs),
}

#[derive(Debug, clap::Args)]
pub struct SimDetectionRangeArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    #[arg(long)]
    pub models: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct SimSnapshotArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    /// Camera pose `x,y,theta`.
    #[arg(long, value_parser = parse_pose)]
    pub pose: Pose2D,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn parse_numbers(s: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(format!("expected {n} finite comma-separated numbers, got {s:?}")),
    }
}

pub fn parse_pose(s: &str) -> Result<Pose2D, String> {
    let v = parse_numbers(s, 3)?;
    Ok(Pose2D::new(v[0], v[1], v[2]))
}

pub fn parse_point(s: &str) -> Result<(f64, f64), String> {
    let v = parse_numbers(s, 2)?;
    Ok((v[0], v[1]))
}

/// A map argument: a folder, or a name under `$SOCRATES_MAPS`.
pub fn resolve_map(arg: &str) -> Result<PathBuf> {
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

pub fn parse_probability(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(p) if (0.0..=1.0).contains(&p) => Ok(p),
        _ => Err(format!("{s:?} is not a probability in [0, 1]")),
    }
}

pub fn sim_config(args: &SimArgs) -> Result<SimConfig> {
    let mut cfg = SimConfig::new(resolve_map(&args.map)?);
    cfg.start = args.start;
    cfg.sprites = args.sprites.clone();
    Ok(cfg)
}

pub fn robot_config(args: &SimArgs) -> RobotConfig {
    RobotConfig { camera_hz: args.camera_hz, ..RobotConfig::default() }
}

impl Command {
    /// The Zenoh arguments of a command that opens a session; `None` for offline commands.
    pub fn net(&self) -> Option<&CommonArgs> {
        match self {
            Command::Run(a) => Some(&a.net),
            Command::Console(a) => Some(&a.net),
            Command::Tour(a) => Some(&a.net),
            Command::Search(a) => Some(&a.net),
            Command::Operator(a) => Some(&a.net),
            Command::Mission(a) => Some(&a.net),
            Command::Robot(a) => Some(&a.net),
            Command::Router(a) => Some(&a.net),
            Command::Alive(a) => Some(&a.net),
            Command::Goto(a) => Some(&a.net),
            Command::Estop(a) => Some(&a.net),
            Command::Reset(a) => Some(&a.net),
            Command::Perception(a) => Some(&a.net),
            Command::Ros2(a) => Some(&a.net),
            Command::Approach { command: ApproachCli::Serve(a) } => Some(&a.net),
            Command::Approach { command: ApproachCli::Record(a) } => Some(&a.net),
            _ => None,
        }
    }
}

/// The keys of the robot `--robot` names.
pub fn keys(net: &CommonArgs) -> Result<socrates_proto::Keys> {
    socrates_proto::Keys::new(&net.robot).context("--robot")
}
