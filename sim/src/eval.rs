//! The paper's simulation benchmark (Table II): every scenario person from each of their start
//! poses, for each method, fast-forward (see [`crate::FastSim`]).
//!
//! Metrics, per method over N episodes (S_i success, p_i path length, l_i shortest path):
//! - SR = (1/N) Σ S_i;
//! - SPL = (1/N) Σ S_i · l_i / max(p_i, l_i) (Anderson et al. 2018), where l_i is the shortest
//!   path from the start to any reachable point within the verification distance (5 m) of the
//!   target that sees them (success needs no more);
//! - #FD = mean number of "no" answers per episode;
//! - SPF = (1/N) Σ S_i · l_i / max(p_i, l_i) / (1 + FD_i): SPL discounted by false detections
//!   (the paper leaves SPF undefined; its Table II fits this).
//!
//! An episode fails when its path exceeds the map's budget, when false detections exceed the
//! budget's maximum, or when every area is searched.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use serde::Serialize;
use socrates_map::{AnnotatedMap, GridPlanner};
use socrates_proto::{ApproachMethod, MissionRequest, Pose2D, SearchMethod};
use socrates_search::mission::{self, Failure, SearchConfig};
use socrates_search::operator::SimOperator;
use socrates_search::prior::Prior;

use crate::fast::{people_planner, standing_people_planner, FastSim};
use crate::oracle::{OracleNoise, SimOracle};
use crate::world::{SimConfig, SimWorld};

/// The method names used on the command line and in results.
pub fn method_name(m: SearchMethod) -> &'static str {
    match m {
        SearchMethod::Cow => "cow",
        SearchMethod::CowIndirect => "cow-indirect",
        SearchMethod::KnowledgePrior => "knowledge-prior",
        SearchMethod::Socrates => "socrates",
    }
}

/// One episode to run.
#[derive(Debug, Clone)]
pub struct EpisodeSpec {
    pub map: usize,
    pub person: String,
    pub start_index: usize,
    pub start: Pose2D,
    pub method: SearchMethod,
    /// Seed of the episode's perception noise.
    pub seed: u64,
}

/// One episode's result.
#[derive(Debug, Clone, Serialize)]
pub struct Episode {
    pub map: String,
    pub person: String,
    pub start: usize,
    pub method: String,
    /// Seed of the perception noise.
    pub seed: u64,
    pub success: bool,
    pub failure: Option<String>,
    pub path_m: f64,
    pub shortest_m: f64,
    pub false_detections: u32,
    pub questions: u32,
    pub prior_source: String,
    #[serde(skip)]
    pub trajectory: Vec<(f64, f64)>,
    /// The mission log: one line per event.
    #[serde(skip)]
    pub log: Vec<String>,
}

impl Episode {
    pub fn spl(&self) -> f64 {
        if self.success {
            self.shortest_m / self.path_m.max(self.shortest_m).max(1e-9)
        } else {
            0.0
        }
    }
    pub fn spf(&self) -> f64 {
        self.spl() / (1.0 + f64::from(self.false_detections))
    }
}

/// Aggregates per method.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MethodResult {
    pub sr: f64,
    pub spl: f64,
    pub spf: f64,
    pub fd: f64,
    pub episodes: usize,
    pub mean_path_m: f64,
}

pub fn aggregate(episodes: &[&Episode]) -> MethodResult {
    let n = episodes.len().max(1) as f64;
    MethodResult {
        sr: episodes.iter().filter(|e| e.success).count() as f64 / n,
        spl: episodes.iter().map(|e| e.spl()).sum::<f64>() / n,
        spf: episodes.iter().map(|e| e.spf()).sum::<f64>() / n,
        fd: episodes.iter().map(|e| f64::from(e.false_detections)).sum::<f64>() / n,
        episodes: episodes.len(),
        mean_path_m: episodes.iter().map(|e| e.path_m).sum::<f64>() / n,
    }
}

/// A loaded map ready for episodes.
#[derive(Debug)]
pub struct EvalMap {
    pub map: Arc<AnnotatedMap>,
    pub world: SimWorld,
    /// Prior per target person id (computed once; the methods that ignore it use uniform).
    pub priors: HashMap<String, Prior>,
    /// People walk (their routes; everyone else wanders about their area): each episode gets
    /// a world of its own, and time passes with the robot's actions.
    pub moving: bool,
    /// The search remembers rejected people by appearance ([`SearchConfig`]'s
    /// `remember_by_appearance`); off compares with position alone.
    pub remember_by_appearance: bool,
}

impl EvalMap {
    pub fn load(dir: &Path) -> Result<Self, String> {
        Self::load_with(dir, false)
    }

    /// With `moving`, people walk ([`EvalMap::moving`]).
    pub fn load_with(dir: &Path, moving: bool) -> Result<Self, String> {
        let map = AnnotatedMap::load(dir).map_err(|e| e.to_string())?;
        let config = SimConfig { wander_all: moving, ..SimConfig::new(dir) };
        let world = SimWorld::new(map.clone(), &config).map_err(|e| e.to_string())?;
        Ok(Self { map: Arc::new(map), world, priors: HashMap::new(), moving, remember_by_appearance: false })
    }

    /// Every (person, start) of the scenario, for each method and noise seed.
    pub fn specs(&self, index: usize, methods: &[SearchMethod], seeds: &[u64]) -> Vec<EpisodeSpec> {
        let mut out = Vec::new();
        for &seed in seeds {
            for p in &self.map.scenario.people {
                for (k, s) in p.starts().into_iter().enumerate() {
                    for &method in methods {
                        let person = p.id.clone();
                        out.push(EpisodeSpec { map: index, person, start_index: k, start: s, method, seed });
                    }
                }
            }
        }
        out
    }
}

/// Shortest path from `start` to any reachable point within `radius` of `target` that has a
/// line of sight to them.
pub fn shortest_to_success(
    map: &AnnotatedMap,
    planner: &GridPlanner,
    start: Pose2D,
    target: (f64, f64),
    radius: f64,
) -> f64 {
    let Ok(dist) = planner.distances_from((start.x, start.y)) else { return f64::INFINITY };
    let w = map.grid.width();
    (0..dist.len())
        .filter(|&i| dist[i].is_finite())
        .filter(|&i| {
            let p = map.grid.centre_of(i % w, i / w);
            (p.0 - target.0).hypot(p.1 - target.1) <= radius && map.grid.line_of_sight(p, target)
        })
        .map(|i| dist[i])
        .fold(f64::INFINITY, f64::min)
}

/// Runs one episode to its end under the noise model `noise`, seeded with the spec's seed.
pub fn run_episode(m: &EvalMap, spec: &EpisodeSpec, noise: OracleNoise, planner: &GridPlanner) -> Episode {
    let person = m.map.scenario.person(&spec.person).cloned();
    let (appearance, clue, target) = match &person {
        Some(p) => (p.appearance.clone(), p.clue.clone(), p.pose()),
        None => (String::new(), String::new(), Pose2D::default()),
    };
    let request = MissionRequest {
        mission_id: format!("{}-{}-{}-{}", m.map.name, spec.person, spec.start_index, method_name(spec.method)),
        appearance,
        clue,
        map: m.map.name.clone(),
        search: spec.method,
        approach: ApproachMethod::Baseline,
    };
    let mut cfg = SearchConfig::new(spec.method, m.map.scenario.budget);
    cfg.hfov_rad = m.world.camera.hfov_deg.to_radians();
    cfg.remember_by_appearance = m.remember_by_appearance;
    // Each episode draws its own perception noise.
    let seed = spec.seed ^ hash(&request.mission_id);
    let oracle = SimOracle { noise: OracleNoise { seed, ..noise } };
    let operator = SimOperator::new(&m.map, Some(spec.person.clone()));
    // Walking people need a world of the episode's own (episodes run in parallel), planned
    // around only those who stand still.
    let own_world;
    let own_planner;
    let (world, planner) = if m.moving {
        own_world = m.world.fresh();
        own_planner = standing_people_planner(&own_world);
        (&own_world, &own_planner)
    } else {
        (&m.world, planner)
    };
    let mut platform = FastSim::new(world, planner, spec.start, oracle, operator).moving(m.moving);
    let prior = m.priors.get(&spec.person).cloned().unwrap_or_else(|| Prior::uniform(m.map.areas.len()));
    let shortest = shortest_to_success(&m.map, planner, spec.start, (target.x, target.y), cfg.view_distance_m);
    let outcome = block_on(mission::run(&mut platform, m.map.clone(), &request, prior, &cfg));
    Episode {
        map: m.map.name.clone(),
        person: spec.person.clone(),
        start: spec.start_index,
        method: method_name(spec.method).into(),
        seed: spec.seed,
        success: outcome.result.is_ok(),
        failure: outcome.result.as_ref().err().map(Failure::to_string),
        path_m: outcome.path_length_m,
        shortest_m: shortest,
        false_detections: outcome.false_detections,
        questions: outcome.questions,
        prior_source: format!("{:?}", outcome.prior.source),
        trajectory: platform.trajectory.clone(),
        log: platform
            .events
            .iter()
            .map(|e| {
                let at = e
                    .pose
                    .map(|p| format!(" @({:.1},{:.1},{:+.0}°)", p.x, p.y, p.theta.to_degrees()))
                    .unwrap_or_default();
                format!("{:<18}{at} {}", e.kind, e.message)
            })
            .collect(),
    }
}

/// The planner of the map's world with its people ([`people_planner`]), for [`run_episode`].
pub fn planner(m: &EvalMap) -> GridPlanner<'_> {
    people_planner(&m.world)
}

fn hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100000001b3))
}

/// Polls a future that never waits on anything external (the fast-forward platform) to
/// completion on this thread.
pub(crate) fn block_on<F: std::future::Future>(f: F) -> F::Output {
    let mut f = std::pin::pin!(f);
    let waker = std::task::Waker::noop();
    let mut cx = std::task::Context::from_waker(waker);
    loop {
        if let std::task::Poll::Ready(v) = f.as_mut().poll(&mut cx) {
            return v;
        }
        std::thread::yield_now();
    }
}

/// Results of a benchmark run: aggregates per method, overall and per map.
#[derive(Debug, Clone, Serialize)]
pub struct Results {
    pub methods: Vec<String>,
    pub maps: Vec<String>,
    /// Per method over every map.
    pub overall: std::collections::BTreeMap<String, MethodResult>,
    /// Per map, per method.
    pub per_map: std::collections::BTreeMap<String, std::collections::BTreeMap<String, MethodResult>>,
    pub noise: String,
    pub prior_sources: std::collections::BTreeMap<String, String>,
    /// The noise seeds run (every episode once per seed).
    pub seeds: Vec<u64>,
    /// Per method: how SPL and SR vary from seed to seed.
    pub spread: std::collections::BTreeMap<String, SeedSpread>,
    /// The paper's ordering on SPL, one step at a time, on paired episodes.
    pub ordering: Vec<OrderingCheck>,
}

/// How one method's SPL and SR vary with the noise seed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SeedSpread {
    /// SPL of each seed, in [`Results::seeds`] order.
    pub spl: Vec<f64>,
    pub sr: Vec<f64>,
    /// Standard error of the mean over seeds (`None` with one seed).
    pub spl_se: Option<f64>,
    pub sr_se: Option<f64>,
}

/// One step of the paper's ordering (socrates > knowledge-prior > cow-indirect > cow), tested
/// on paired episodes: the same map, person, start and seed under both methods.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OrderingCheck {
    pub better: String,
    pub worse: String,
    /// Mean over the pairs of SPL(better) − SPL(worse).
    pub spl_difference: f64,
    /// Its standard error (`None` with fewer than two pairs).
    pub se: Option<f64>,
    pub pairs: usize,
    pub verdict: Verdict,
}

/// Whether a step of the ordering holds at about 95 % confidence (1.96 standard errors).
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Holds,
    WithinNoise,
    Reversed,
}

impl Verdict {
    pub fn of(difference: f64, se: Option<f64>) -> Self {
        match se {
            Some(se) if difference - 1.96 * se > 0.0 => Self::Holds,
            Some(se) if difference + 1.96 * se < 0.0 => Self::Reversed,
            _ => Self::WithinNoise,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Holds => "holds",
            Self::WithinNoise => "within noise",
            Self::Reversed => "reversed",
        }
    }
}

/// The paper's Table II (simulation) per method: SPF, SPL, SR, # FD.
pub const PAPER: [(&str, [f64; 4]); 4] = [
    ("cow", [0.304, 0.379, 0.423, 0.69]),
    ("cow-indirect", [0.352, 0.50, 0.625, 0.66]),
    ("knowledge-prior", [0.460, 0.615, 0.833, 0.375]),
    ("socrates", [0.564, 0.709, 0.956, 0.260]),
];

/// The paper's SPL for a method, if it has one.
pub fn paper_spl(method: &str) -> Option<f64> {
    PAPER.iter().find(|(m, _)| *m == method).map(|(_, v)| v[1])
}

/// The paper's ranking on SPL, best first.
pub const PAPER_ORDER: [&str; 4] = ["socrates", "knowledge-prior", "cow-indirect", "cow"];

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

/// Standard error of the mean (sample standard deviation / √n); `None` below two values.
pub fn standard_error(xs: &[f64]) -> Option<f64> {
    let n = xs.len();
    (n >= 2).then(|| {
        let m = mean(xs);
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64 / n as f64).sqrt()
    })
}

/// SPL(better) − SPL(worse) over the episodes both methods ran.
pub fn compare(episodes: &[Episode], better: &str, worse: &str) -> OrderingCheck {
    fn key(e: &Episode) -> (&str, &str, usize, u64) {
        (e.map.as_str(), e.person.as_str(), e.start, e.seed)
    }
    let worse_spl: HashMap<_, f64> = episodes.iter().filter(|e| e.method == worse).map(|e| (key(e), e.spl())).collect();
    let diffs: Vec<f64> = episodes
        .iter()
        .filter(|e| e.method == better)
        .filter_map(|e| worse_spl.get(&key(e)).map(|w| e.spl() - w))
        .collect();
    let (spl_difference, se) = (mean(&diffs), standard_error(&diffs));
    OrderingCheck {
        better: better.to_owned(),
        worse: worse.to_owned(),
        spl_difference,
        se,
        pairs: diffs.len(),
        verdict: Verdict::of(spl_difference, se),
    }
}

pub fn summarise(maps: &[String], methods: &[SearchMethod], episodes: &[Episode], noise: OracleNoise) -> Results {
    let names: Vec<String> = methods.iter().map(|m| method_name(*m).to_owned()).collect();
    let mut overall = std::collections::BTreeMap::new();
    let mut per_map = std::collections::BTreeMap::new();
    let mut prior_sources = std::collections::BTreeMap::new();
    for n in &names {
        let e: Vec<&Episode> = episodes.iter().filter(|e| &e.method == n).collect();
        overall.insert(n.clone(), aggregate(&e));
        let mut sources: Vec<&str> = e.iter().map(|e| e.prior_source.as_str()).collect();
        sources.sort();
        sources.dedup();
        prior_sources.insert(n.clone(), sources.join("+"));
    }
    for m in maps {
        let mut by = std::collections::BTreeMap::new();
        for n in &names {
            let e: Vec<&Episode> = episodes.iter().filter(|e| &e.method == n && &e.map == m).collect();
            by.insert(n.clone(), aggregate(&e));
        }
        per_map.insert(m.clone(), by);
    }
    let mut seeds: Vec<u64> = episodes.iter().map(|e| e.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut spread = std::collections::BTreeMap::new();
    for n in &names {
        let per_seed: Vec<MethodResult> = seeds
            .iter()
            .map(|s| aggregate(&episodes.iter().filter(|e| &e.method == n && e.seed == *s).collect::<Vec<_>>()))
            .collect();
        let spl: Vec<f64> = per_seed.iter().map(|r| r.spl).collect();
        let sr: Vec<f64> = per_seed.iter().map(|r| r.sr).collect();
        let (spl_se, sr_se) = (standard_error(&spl), standard_error(&sr));
        spread.insert(n.clone(), SeedSpread { spl, sr, spl_se, sr_se });
    }
    let ranked: Vec<&str> = PAPER_ORDER.into_iter().filter(|m| names.iter().any(|n| n == m)).collect();
    let ordering = ranked.windows(2).map(|w| compare(episodes, w[0], w[1])).collect();
    Results {
        methods: names,
        maps: maps.to_vec(),
        overall,
        per_map,
        noise: format!("{noise:?}"),
        prior_sources,
        seeds,
        spread,
        ordering,
    }
}

/// The paper's Table II, as Markdown, with the paper's numbers beside ours.
pub fn table(r: &Results) -> String {
    let paper: HashMap<&str, [f64; 4]> = PAPER.into_iter().collect();
    let mut s = format!("Maps: {}\n\n", r.maps.join(", "));
    s += "| Method | SPF ↑ | SPL ↑ | SR ↑ | # FD ↓ | episodes | prior | paper SPF / SPL / SR / # FD |\n";
    s += "|---|---|---|---|---|---|---|---|\n";
    for m in &r.methods {
        if let Some(x) = r.overall.get(m) {
            let p = paper
                .get(m.as_str())
                .map_or("-".into(), |p| format!("{:.3} / {:.3} / {:.3} / {:.2}", p[0], p[1], p[2], p[3]));
            let prior = r.prior_sources.get(m).map_or("", String::as_str);
            s += &format!(
                "| {m} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {prior} | {p} |\n",
                x.spf, x.spl, x.sr, x.fd, x.episodes
            );
        }
    }
    if r.seeds.len() > 1 {
        let seeds: Vec<String> = r.seeds.iter().map(u64::to_string).collect();
        s += &format!(
            "\nNoise seeds {} ({} runs of every episode; ± is one standard error over seeds):\n\n",
            seeds.join(", "),
            r.seeds.len()
        );
        s += "| Method | SPL | SR | SPL per seed |\n|---|---|---|---|\n";
        for m in &r.methods {
            if let (Some(x), Some(sp)) = (r.overall.get(m), r.spread.get(m)) {
                let per: Vec<String> = sp.spl.iter().map(|v| format!("{v:.3}")).collect();
                s += &format!(
                    "| {m} | {:.3} ± {:.3} | {:.3} ± {:.3} | {} |\n",
                    x.spl,
                    sp.spl_se.unwrap_or(0.0),
                    x.sr,
                    sp.sr_se.unwrap_or(0.0),
                    per.join(" ")
                );
            }
        }
    }
    if !r.ordering.is_empty() {
        s += "\nThe paper's ordering on SPL, on paired episodes (same map, person, start and seed; 95 %: ± 1.96 standard errors):\n\n";
        s += "| step | SPL difference | 95 % interval | pairs | verdict |\n|---|---|---|---|---|\n";
        for o in &r.ordering {
            let interval = o.se.map_or("-".into(), |se| {
                format!("{:+.3} .. {:+.3}", o.spl_difference - 1.96 * se, o.spl_difference + 1.96 * se)
            });
            s += &format!(
                "| {} > {} | {:+.3} | {interval} | {} | {} |\n",
                o.better,
                o.worse,
                o.spl_difference,
                o.pairs,
                o.verdict.as_str()
            );
        }
    }
    for (map, by) in &r.per_map {
        s += &format!("\n{map}:\n\n| Method | SPF | SPL | SR | # FD | mean path (m) |\n|---|---|---|---|---|---|\n");
        for m in &r.methods {
            if let Some(x) = by.get(m) {
                s += &format!(
                    "| {m} | {:.3} | {:.3} | {:.3} | {:.2} | {:.1} |\n",
                    x.spf, x.spl, x.sr, x.fd, x.mean_path_m
                );
            }
        }
    }
    s
}

/// Per-episode CSV.
pub fn csv(episodes: &[Episode]) -> String {
    let mut s = String::from(
        "map,person,start,seed,method,success,failure,path_m,shortest_m,spl,spf,false_detections,questions,prior\n",
    );
    for e in episodes {
        s += &format!(
            "{},{},{},{},{},{},{},{:.2},{:.2},{:.3},{:.3},{},{},{}\n",
            e.map,
            e.person,
            e.start,
            e.seed,
            e.method,
            e.success,
            e.failure.as_deref().unwrap_or("").replace(',', ";"),
            e.path_m,
            e.shortest_m,
            e.spl(),
            e.spf(),
            e.false_detections,
            e.questions,
            e.prior_source
        );
    }
    s
}

/// Colour of each method in plots.
pub fn method_colour(name: &str) -> [u8; 3] {
    match name {
        "cow" => [228, 26, 28],
        "cow-indirect" => [255, 127, 0],
        "knowledge-prior" => [55, 126, 184],
        _ => [77, 175, 74],
    }
}

/// One plot per (map, person, start) with every method's trajectory, like the paper's Fig. 4.
/// Colours: cow red, cow-indirect orange, knowledge-prior blue, socrates green.
pub fn trajectory_plots(maps: &[&EvalMap], episodes: &[Episode]) -> Vec<(String, image::RgbImage)> {
    let mut groups: std::collections::BTreeMap<(String, String, usize), Vec<&Episode>> = Default::default();
    for e in episodes {
        groups.entry((e.map.clone(), e.person.clone(), e.start)).or_default().push(e);
    }
    let mut out = Vec::new();
    for ((map, person, start), eps) in groups {
        let Some(m) = maps.iter().find(|m| m.map.name == map) else { continue };
        let weights = m
            .priors
            .get(&person)
            .map(|p| m.map.labels().iter().zip(&p.p).map(|(l, v)| ((*l).to_owned(), *v)).collect::<Vec<_>>());
        let short = |m: &str| match m {
            "cow" => "cow",
            "cow-indirect" => "c-ind",
            "knowledge-prior" => "kp",
            _ => "soc",
        };
        let legend: Vec<String> = eps
            .iter()
            .map(|e| format!("{} {:.0}m {}", short(&e.method), e.path_m, if e.success { "ok" } else { "X" }))
            .collect();
        let overlay = socrates_map::render::Overlay {
            paths: eps.iter().map(|e| (e.trajectory.clone(), method_colour(&e.method))).collect(),
            markers: Vec::new(),
            title: Some(format!("{person}/{start}: {}", legend.join(" | "))),
            area_weights: weights.unwrap_or_default(),
        };
        out.push((format!("{map}_{person}_{start}.png"), socrates_map::render::render(&m.map, &overlay, 40.0)));
    }
    out
}
