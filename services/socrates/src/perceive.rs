//! `socrates perceive` and `socrates appearance-eval`: the perception models from the command
//! line, on real photos.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::{Rgb, RgbImage};
use indicatif::{ProgressBar, ProgressStyle};
use socrates_perception::appearance::JudgeParams;
use socrates_perception::{eval, image_io, onnx, text, OfflineBackend};

/// Loads the offline models from `--models` or `SOCRATES_MODELS`: one session of each model per
/// frame a batch has in flight, the cores shared between them (these models are small: on 2
/// cores two one-thread sessions serve a batch 20 % faster than one two-thread session, and a
/// single frame as fast; docs/perception.md, "Benchmark").
pub fn load_backend(models: Option<&Path>) -> Result<OfflineBackend> {
    let dir = match models {
        Some(d) => d.to_owned(),
        None => onnx::model_dir_from_env()?,
    };
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let sessions = socrates_perception::service::PIPELINE_DEPTH;
    Ok(OfflineBackend::load_pool(&dir, (cores / sessions).max(1), sessions)?)
}

fn rect(img: &mut RgbImage, b: &socrates_proto::BoundingBox, c: [u8; 3], thick: u32) {
    let (w, h) = img.dimensions();
    let (x1, y1) = (b.x1.max(0.0) as u32, b.y1.max(0.0) as u32);
    let (x2, y2) = ((b.x2.max(0.0) as u32).min(w.saturating_sub(1)), (b.y2.max(0.0) as u32).min(h.saturating_sub(1)));
    for t in 0..thick {
        for x in x1..=x2 {
            for y in [y1 + t, y2.saturating_sub(t)] {
                if y < h {
                    img.put_pixel(x, y, Rgb(c));
                }
            }
        }
        for y in y1..=y2 {
            for x in [x1 + t, x2.saturating_sub(t)] {
                if x < w {
                    img.put_pixel(x, y, Rgb(c));
                }
            }
        }
    }
}

/// `socrates perceive IMAGE --appearance TEXT [--out annotated.png]`.
pub fn perceive(image: &Path, appearance: &str, out: Option<&Path>, models: Option<&Path>) -> Result<()> {
    let constraints = text::parse(appearance)?;
    let backend = load_backend(models)?;
    let bytes = std::fs::read(image).with_context(|| format!("reading {}", image.display()))?;
    let img = image_io::decode_file_bytes(&bytes).map_err(|e| anyhow::anyhow!("{}: {}", image.display(), e.message))?;
    let people = backend.people(&img)?;
    println!("{}: {}x{}, {} people", image.display(), img.width(), img.height(), people.len());
    for (i, p) in people.iter().enumerate() {
        let b = p.detection.bbox;
        let gaze = OfflineBackend::gaze(p)
            .map(|g| format!("yaw {:+.0}°, {}", g.yaw_deg, if g.looking_at_robot { "looking" } else { "not looking" }))
            .unwrap_or_else(|| "no face".into());
        println!(
            "  person {i}: score {:.2} box ({:.0},{:.0})-({:.0},{:.0}) {gaze}",
            p.detection.score, b.x1, b.y1, b.x2, b.y2
        );
    }
    let judged = backend.appearance(&img, None, &constraints)?;
    let mut annotated = img.clone();
    for p in &people {
        rect(&mut annotated, &p.detection.bbox, [40, 200, 60], 3);
        if let Some(f) = &p.face {
            rect(&mut annotated, &f.face, [60, 120, 255], 2);
        }
    }
    match &judged {
        Some((answer, m)) => {
            println!(
                "\"Is a person {appearance}?\" -> {} (score {:.2}, threshold {})",
                if answer.matches { "yes" } else { "no" },
                answer.score,
                socrates_perception::appearance::T_C
            );
            for e in &answer.evidence {
                let tag = if e.verifiable { "" } else { " (not verifiable)" };
                println!(
                    "  {}: wanted {}, measured {} in {} -> {:.2}{tag}",
                    e.attribute, e.wanted, e.measured, e.region, e.score
                );
            }
            let colour = if answer.matches { [230, 30, 30] } else { [250, 200, 0] };
            rect(&mut annotated, &m.bbox, colour, 5);
            let label = format!("{} {:.2}", if answer.matches { "MATCH" } else { "no match" }, answer.score);
            socrates_map::render::draw_text(
                &mut annotated,
                m.bbox.x1 as i64 + 6,
                m.bbox.y1 as i64 + 6,
                &label,
                [255, 255, 255],
                Some([0, 0, 0]),
            );
        }
        None => println!("\"Is a person {appearance}?\" -> no (nobody detected)"),
    }
    if let Some(out) = out {
        annotated.save(out).with_context(|| format!("writing {}", out.display()))?;
        println!("annotated image -> {}", out.display());
    }
    Ok(())
}

/// `socrates appearance-eval --cases CASES.csv... [--json] [--per-case FILE] [--params FILE |
/// --folds K [--seed S] [--out DIR]]`.
pub fn appearance_eval_cmd(args: crate::cli::AppearanceEvalArgs) -> Result<()> {
    let mut cases = Vec::new();
    for path in &args.cases {
        cases.extend(eval::read_cases(path)?);
    }
    anyhow::ensure!(!cases.is_empty(), "the case files hold no cases");
    let params = match &args.params {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text).with_context(|| format!("{}: not judge parameters", path.display()))?
        }
        None => JudgeParams::HAND_SET,
    };
    let backend = load_backend(args.models.as_deref())?;
    let pb = ProgressBar::new(eval::image_count(&cases) as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} images {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let measured = eval::measure_cases(&cases, &backend, |n| pb.set_position(n as u64));
    pb.finish_and_clear();
    match args.folds {
        Some(k) => cross_validate(&measured, k as usize, args.seed, &args),
        None => {
            let results = eval::judge_cases(&measured, &params);
            if let Some(path) = &args.per_case {
                write_per_case(path, &results)?;
            }
            let r = eval::report(&results);
            if args.json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                print_report(&r);
                print_errors(&eval::error_table(&results, &measured), 12);
            }
            Ok(())
        }
    }
}

fn cross_validate(
    measured: &[eval::MeasuredCase],
    k: usize,
    seed: u64,
    args: &crate::cli::AppearanceEvalArgs,
) -> Result<()> {
    let pb = ProgressBar::new(k as u64 + 1);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} fits {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let cv = eval::cross_validate(measured, k, seed, args.precision_floor, |n| pb.set_position(n as u64));
    pb.finish_and_clear();
    let held_out = &cv.held_out_cases;
    let errors = eval::error_table(held_out, measured);
    if let Some(path) = &args.per_case {
        write_per_case(path, held_out)?;
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let write = |name: &str, text: String| {
            let path = dir.join(name);
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
        };
        write("cross_validation.json", serde_json::to_string_pretty(&cv)?)?;
        write("params.json", serde_json::to_string_pretty(&cv.fitted_on_all)?)?;
        let mut csv = String::from("kind,attribute,asked,truth,count\n");
        for (kind, a, w, t, n) in &errors {
            csv += &format!("{kind},{a},{w},{t},{n}\n");
        }
        write("errors.csv", csv)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&cv)?);
        return Ok(());
    }
    let images: usize = cv.folds.iter().map(|f| f.images).sum();
    println!(
        "{k}-fold cross-validation over {} cases of {images} images (seed {seed}, precision floor {})",
        measured.len(),
        args.precision_floor
    );
    println!("fold  images  train BA / precision  held-out BA / precision");
    for (f, fold) in cv.folds.iter().enumerate() {
        println!(
            "{f:>4}  {:>6}  {:>9.3} / {:.3}  {:>13.3} / {:.3}",
            fold.images,
            fold.train.balanced_accuracy,
            fold.train.precision,
            fold.test.balanced_accuracy,
            fold.test.precision
        );
    }
    let row = |name: &str, r: &eval::Report| {
        println!(
            "{name:<38} BA {:.3}  precision {:.3}  recall {:.3}  (TP {} FP {} TN {} FN {})",
            r.balanced_accuracy, r.precision, r.recall, r.tp, r.fp, r.tn, r.fn_
        )
    };
    row("held out (the number to quote)", &cv.held_out);
    row("hand-set (shipped) values, every case", &cv.hand_set);
    row("fitted on every case, in-sample", &cv.fitted_on_all_in_sample);
    print_errors(&errors, 15);
    Ok(())
}

fn write_per_case(path: &Path, results: &[eval::CaseResult]) -> Result<()> {
    let mut w = String::from("image,appearance,expected,predicted,score,changed_attribute,evidence,error\n");
    let q = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for c in results {
        w += &format!(
            "{},{},{},{},{:.3},{},{},{}\n",
            c.image,
            q(&c.appearance),
            if c.expected { "yes" } else { "no" },
            if c.predicted { "yes" } else { "no" },
            c.score,
            c.error_attribute.as_deref().unwrap_or(""),
            q(&c.evidence),
            q(c.error.as_deref().unwrap_or(""))
        );
    }
    std::fs::write(path, w).with_context(|| format!("writing {}", path.display()))
}

fn print_report(r: &eval::Report) {
    println!("cases {}  (failures counted as no: {})", r.cases, r.failures);
    println!("accuracy {:.3}  balanced accuracy {:.3}", r.accuracy, r.balanced_accuracy);
    println!("precision {:.3}  recall {:.3}  F1 {:.3}", r.precision, r.recall, r.f1);
    println!("confusion matrix     predicted yes  predicted no");
    println!("  expected yes       {:>13}  {:>12}", r.tp, r.fn_);
    println!("  expected no        {:>13}  {:>12}", r.fp, r.tn);
    println!("false descriptions wrongly accepted, by the attribute they change:");
    for (a, n, accepted) in &r.false_cases_by_attribute {
        println!("  {a:<14} {accepted:>3} of {n}");
    }
}

fn print_errors(rows: &[(String, String, String, String, usize)], most: usize) {
    if rows.is_empty() {
        return;
    }
    println!("most frequent errors (kind, attribute, asked, truth):");
    for (kind, a, w, t, n) in rows.iter().take(most) {
        println!("  {n:>4}  {kind:<14} {a:<13} asked {w:<8} truth {t}");
    }
}

/// `socrates bench-perception`'s options.
#[derive(Debug)]
pub struct BenchOptions {
    pub photos: PathBuf,
    pub iterations: usize,
    /// The Python reference script.
    pub script: PathBuf,
    /// The Python that runs it; `None`: the benchmark's own environment (made on first use).
    pub python: Option<PathBuf>,
    pub models: Option<PathBuf>,
    pub threads: usize,
    pub in_flight: usize,
    pub sessions: usize,
}

/// The packages the reference imports, as a Python statement.
const REFERENCE_IMPORTS: &str = "import onnxruntime, numpy, PIL";

/// The virtual environment the benchmarks' Python references run in (`bench/approach/run.sh`
/// uses the same one): `$SOCRATES_BENCH_VENV`, else `~/.cache/socrates/bench-venv`.
fn bench_venv() -> PathBuf {
    if let Some(v) = std::env::var_os("SOCRATES_BENCH_VENV") {
        return PathBuf::from(v);
    }
    socrates_runtime::cache_dir().unwrap_or_else(|| std::env::temp_dir().join("socrates")).join("bench-venv")
}

fn imports_work(python: &Path) -> bool {
    std::process::Command::new(python)
        .args(["-c", REFERENCE_IMPORTS])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The Python for the reference: the one given (which must have the packages), else the bench
/// environment, which is created and given `requirements` (pinned onnxruntime, numpy, Pillow)
/// the first time, so a fresh machine needs no manual install.
pub fn reference_python(given: Option<&Path>, requirements: &Path) -> Result<PathBuf> {
    if let Some(python) = given {
        anyhow::ensure!(
            imports_work(python),
            "{} cannot `{REFERENCE_IMPORTS}`: install {} into it, or leave out --python-bin",
            python.display(),
            requirements.display()
        );
        return Ok(python.to_owned());
    }
    let venv = bench_venv();
    let python = venv.join("bin").join("python");
    if imports_work(&python) {
        return Ok(python);
    }
    eprintln!("setting up the Python reference's environment in {} (once)", venv.display());
    let run = |cmd: &mut std::process::Command, what: &str| -> Result<()> {
        let out = cmd.output().with_context(|| format!("{what}: could not run {cmd:?}"))?;
        anyhow::ensure!(
            out.status.success(),
            "{what} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
        Ok(())
    };
    if !python.exists() {
        run(std::process::Command::new("python3").args(["-m", "venv"]).arg(&venv), "creating the virtual environment")?;
    }
    run(
        std::process::Command::new(&python).args(["-m", "pip", "install", "--quiet", "-r"]).arg(requirements),
        "installing the reference's packages",
    )?;
    anyhow::ensure!(imports_work(&python), "{} still cannot `{REFERENCE_IMPORTS}` after installing", python.display());
    Ok(python)
}

/// `socrates bench-perception`: per-frame time of detect + appearance + gaze on a folder of
/// photos, Rust and the Python reference side by side in one run.
pub fn bench(opts: &BenchOptions) -> Result<()> {
    let BenchOptions { photos, iterations, script, python, models, threads, in_flight, sessions } = opts;
    let (iterations, threads, in_flight, sessions) = (*iterations, *threads, *in_flight, *sessions);
    // Before the Rust pass, so a missing package costs no waiting.
    let interpreter = reference_python(python.as_deref(), &script.with_file_name("requirements.txt"))?;
    let dir = match models {
        Some(d) => d.to_owned(),
        None => onnx::model_dir_from_env()?,
    };
    let backend = OfflineBackend::load_pool(&dir, threads, sessions)?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(photos)
        .with_context(|| format!("reading {}", photos.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "jpg" || x == "png"))
        .collect();
    files.sort();
    anyhow::ensure!(!files.is_empty(), "no .jpg or .png photos in {}", photos.display());
    let constraints = text::parse("wearing a white shirt with black hair")?;
    // One frame: decode, detect, faces and landmarks, appearance, gaze. Returns (people, faces).
    let frame = |f: &PathBuf| -> Result<(usize, usize)> {
        let bytes = std::fs::read(f).with_context(|| format!("reading {}", f.display()))?;
        let img = image_io::decode_file_bytes(&bytes).map_err(|e| anyhow::anyhow!(e.message))?;
        let found = backend.people(&img)?;
        for p in &found {
            let m = backend.measure(&img, p);
            std::hint::black_box(socrates_perception::appearance::judge(&constraints, &m));
            std::hint::black_box(OfflineBackend::gaze(p));
        }
        Ok((found.len(), found.iter().filter(|p| p.face.is_some()).count()))
    };
    let pb = ProgressBar::new(((2 * iterations + 1) * files.len()) as u64);
    // Warm-up pass (first runs allocate ONNX Runtime's arenas), not timed.
    let mut people_faces = (0, 0);
    for f in &files {
        let (p, fc) = frame(f)?;
        people_faces = (people_faces.0 + p, people_faces.1 + fc);
        pb.inc(1);
    }
    let (people, faces) = people_faces;
    // Latency: one frame at a time, as a single camera query is answered.
    let (started, ort_at_start) = (std::time::Instant::now(), onnx::ort_busy_time());
    for _ in 0..iterations {
        for f in &files {
            frame(f)?;
            pb.inc(1);
        }
    }
    let sequential = (started.elapsed(), onnx::ort_busy_time() - ort_at_start);
    // Throughput: the service's batch path, PIPELINE_DEPTH frames in flight, so one frame's
    // decoding and measuring overlap another's inference.
    let batch: Vec<PathBuf> = (0..iterations).flat_map(|_| files.iter().cloned()).collect();
    let (started, ort_at_start) = (std::time::Instant::now(), onnx::ort_busy_time());
    let results = socrates_perception::service::map_batch(&batch, in_flight, |f| {
        let r = frame(f);
        pb.inc(1);
        r
    });
    let pipelined = (started.elapsed(), onnx::ort_busy_time() - ort_at_start);
    results.into_iter().collect::<Result<Vec<_>>>()?;
    pb.finish_and_clear();
    let frames = (iterations * files.len()) as f64;
    let per_frame = |d: std::time::Duration| d.as_secs_f64() * 1000.0 / frames;
    let (rust_ms, rust_ort) = (per_frame(sequential.0), per_frame(sequential.1));
    let (piped_ms, piped_ort) = (per_frame(pipelined.0), per_frame(pipelined.1));

    let out = std::process::Command::new(&interpreter)
        .arg(script)
        .arg("--models")
        .arg(&dir)
        .arg("--photos")
        .arg(photos)
        .arg("--iterations")
        .arg(iterations.to_string())
        .arg("--threads")
        .arg(threads.to_string())
        .arg("--in-flight")
        .arg(in_flight.to_string())
        .output()
        .with_context(|| format!("running {}", script.display()))?;
    anyhow::ensure!(out.status.success(), "python reference failed: {}", String::from_utf8_lossy(&out.stderr));
    let py: serde_json::Value = serde_json::from_slice(&out.stdout).context("python reference output")?;
    let py_ms = py["ms_per_frame"].as_f64().unwrap_or(f64::NAN);
    let py_ort = py["ort_ms_per_frame"].as_f64().unwrap_or(f64::NAN);
    println!(
        "{} photos x {iterations} iterations, {threads} ONNX Runtime threads, {sessions} session(s) per model (Rust)",
        files.len()
    );
    let py_piped_ms = py["pipelined_ms_per_frame"].as_f64().unwrap_or(f64::NAN);
    let py_piped_ort = py["pipelined_ort_ms_per_frame"].as_f64().unwrap_or(f64::NAN);
    let (py_people, py_faces) = (py["people"].to_string(), py["faces"].to_string());
    let (people, faces) = (people.to_string(), faces.to_string());
    println!("{:<10} {:>10} {:>10} {:>12} {:>7} {:>6}", "", "ms/frame", "ORT ms", "outside ORT", "people", "faces");
    let row = |name: &str, ms: f64, ort: f64, people: &str, faces: &str| {
        println!("{name:<10} {ms:>10.1} {ort:>10.1} {:>11.1}% {people:>7} {faces:>6}", 100.0 * (ms - ort) / ms);
    };
    row("rust", rust_ms, rust_ort, &people, &faces);
    row("python", py_ms, py_ort, &py_people, &py_faces);
    row(&format!("rust x{in_flight}"), piped_ms, piped_ort, &people, &faces);
    row(&format!("python x{in_flight}"), py_piped_ms, py_piped_ort, &py_people, &py_faces);
    println!(
        "x{in_flight}: {in_flight} frames in flight (the service's batch path); ORT ms there is the wall time with a run in flight"
    );
    println!("rust / python time: {:.2} one frame at a time, {:.2} pipelined", rust_ms / py_ms, piped_ms / py_piped_ms);
    Ok(())
}

/// `socrates sim detection-range`: how often the real detector finds simulated people (drawn as
/// photo sprites) at each distance, and how often the real appearance model accepts their own
/// description and wrongly accepts another's: the camera is placed at 1.5..8 m from each
/// scenario person, looking at them, along every free bearing around them. The sim oracle
/// (`OracleNoise::default()`, the benchmark's perception) answers about the same frames, side
/// by side, so its noise model can be checked against the real models.
pub fn detection_range(sim: socrates_sim::SimConfig, models: Option<&Path>) -> Result<()> {
    use socrates_perception::PerceptionBackend;
    use socrates_robot::RobotBackend;
    use socrates_sim::{OracleNoise, SimOracle};
    let backend = load_backend(models)?;
    let oracle = SimOracle::default();
    let truth_oracle = SimOracle { noise: OracleNoise::exact() };
    let robot = socrates_sim::SimRobot::new(&sim)?;
    let world = robot.world().clone();
    let sensors = robot.sensors();
    // Every description in the scenario: a person's own, and the others they must be refused for.
    let mut descriptions: Vec<String> = world.map.scenario.people.iter().map(|p| p.appearance.clone()).collect();
    descriptions.sort();
    descriptions.dedup();
    let distances = [1.5f64, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
    #[derive(Default)]
    struct Row {
        shown: usize,
        found: usize,
        oracle_found: usize,
        asked: usize,
        matched: usize,
        oracle_matched: usize,
        others: usize,
        false_accepted: usize,
        oracle_false_accepted: usize,
    }
    let mut rows = Vec::new();
    let pb = ProgressBar::new(distances.len() as u64);
    for &d in &distances {
        let mut row = Row::default();
        for p in world.people().iter().filter(|p| p.sprite.is_some()) {
            let appearance = world.map.scenario.person(&p.id).map(|t| t.appearance.clone());
            for k in 0..12 {
                let a = k as f64 * std::f64::consts::TAU / 12.0;
                let (x, y) = (p.pose.x + d * a.cos(), p.pose.y + d * a.sin());
                if !world.robot_fits(x, y) || !world.map.grid.line_of_sight((x, y), (p.pose.x, p.pose.y)) {
                    continue;
                }
                let cam = socrates_proto::Pose2D::new(x, y, (p.pose.y - y).atan2(p.pose.x - x));
                let Some(frame) = sensors.camera(cam, 0) else { continue };
                let Some(truth) =
                    frame.sim_truth.as_ref().and_then(|t| t.iter().find(|t| t.person_id == p.id)).cloned()
                else {
                    continue;
                };
                if truth.visible_fraction < 0.9 {
                    continue;
                }
                let img = image_io::decode(&frame.image).map_err(|e| anyhow::anyhow!(e.message))?;
                let input =
                    socrates_proto::PerceptionInput { image: frame.image.clone(), sim_truth: frame.sim_truth.clone() };
                let people = backend.models().detect_people(&img)?;
                row.shown += 1;
                if people.iter().any(|q| socrates_perception::models::iou(&q.bbox, &truth.bbox) > 0.4) {
                    row.found += 1;
                }
                let oracle_seen = oracle.detect(&input).map_err(|e| anyhow::anyhow!(e.message))?;
                if oracle_seen.iter().any(|q| socrates_perception::models::iou(&q.bbox, &truth.bbox) > 0.4) {
                    row.oracle_found += 1;
                }
                // The exact oracle on the same frame with everyone fully visible (so it always
                // sees them) is the truth of whether a description fits.
                let mut whole = input.clone();
                whole.sim_truth.iter_mut().flatten().for_each(|t| t.visible_fraction = 1.0);
                let oracle_says = |o: &SimOracle,
                                   input: &socrates_proto::PerceptionInput,
                                   text: &str|
                 -> Result<bool> {
                    Ok(o.appearance(input, Some(&truth.bbox), text).map_err(|e| anyhow::anyhow!(e.message))?.matches)
                };
                for text in &descriptions {
                    let own = appearance.as_deref() == Some(text.as_str());
                    // Another's description that this person (a distractor too) does not fit.
                    if !own && oracle_says(&truth_oracle, &whole, text)? {
                        continue;
                    }
                    let c = text::parse(text)?;
                    let Some((answer, _)) = backend.appearance(&img, Some(&truth.bbox), &c)? else { continue };
                    let oracle_yes = oracle_says(&oracle, &input, text)?;
                    if own {
                        row.asked += 1;
                        row.matched += usize::from(answer.matches);
                        row.oracle_matched += usize::from(oracle_yes);
                    } else {
                        row.others += 1;
                        row.false_accepted += usize::from(answer.matches);
                        row.oracle_false_accepted += usize::from(oracle_yes);
                    }
                }
            }
        }
        rows.push((d, row));
        pb.inc(1);
    }
    pb.finish_and_clear();
    println!(
        "distance  views  detected (oracle)  target views  own accepted (oracle)  others asked  other accepted (oracle)"
    );
    let r = |a: usize, b: usize| if b > 0 { format!("{:.2}", a as f64 / b as f64) } else { "-".into() };
    for (d, w) in rows {
        println!(
            "{d:>6.1} m {:>6}  {:>5} ({:>5})  {:>12}  {:>11} ({:>5})  {:>12}  {:>13} ({:>5})",
            w.shown,
            r(w.found, w.shown),
            r(w.oracle_found, w.shown),
            w.asked,
            r(w.matched, w.asked),
            r(w.oracle_matched, w.asked),
            w.others,
            r(w.false_accepted, w.others),
            r(w.oracle_false_accepted, w.others),
        );
    }
    Ok(())
}

/// `socrates perceive`.
pub fn perceive_cmd(args: crate::cli::PerceiveArgs) -> Result<()> {
    perceive(&args.image, &args.appearance, args.out.as_deref(), args.models.as_deref())
}

/// `socrates bench-perception`.
pub fn bench_cmd(args: crate::cli::BenchPerceptionArgs) -> Result<()> {
    bench(&BenchOptions {
        photos: args.photos,
        iterations: args.iterations.max(1),
        script: args.python,
        python: args.python_bin,
        models: args.models,
        threads: args.threads,
        in_flight: args.in_flight.max(1),
        sessions: args.sessions.max(1),
    })
}

/// `socrates perception`: the perception service alone.
pub async fn serve(args: crate::cli::PerceptionServiceArgs) -> Result<()> {
    let keys = crate::cli::keys(&args.net)?;
    let backend = args.perception_args.backend(args.backend)?;
    let session = args.net.open_session().await?;
    socrates_perception::service::run(session, keys, backend, socrates_runtime::shutdown_signal()).await?;
    Ok(())
}
