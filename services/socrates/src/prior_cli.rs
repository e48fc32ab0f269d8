//! The prior commands: `socrates prior` (one clue over one map's areas) and `socrates
//! prior-eval` (top-1, top-3 and p of the truth over clue cases, optionally fitting the
//! calibration).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use socrates_map::venue::{self, ClueCase, Split, Venue};
use socrates_map::AnnotatedMap;
use socrates_search::prior;
use socrates_search::prior_eval::{self, Answered};
use socrates_search::service::PriorEngine;

/// `socrates prior`: each area's probability, likeliest first.
pub async fn show(map: &AnnotatedMap, clue: &str, json: bool) -> Result<()> {
    if clue.trim().is_empty() {
        bail!("the clue is empty");
    }
    let engine = PriorEngine::from_env();
    let report = engine.prior(map, clue).await;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    for n in &report.notes {
        eprintln!("{n}");
    }
    let labels = map.labels();
    let mut rows: Vec<(&str, f64)> = labels.iter().copied().zip(report.prior.p.iter().copied()).collect();
    rows.sort_by(|a, b| b.1.total_cmp(&a.1));
    if json {
        let areas: Vec<serde_json::Value> =
            rows.iter().map(|(l, p)| serde_json::json!({ "label": l, "probability": p })).collect();
        let v = serde_json::json!({ "source": format!("{:?}", report.prior.source), "areas": areas });
        println!("{v}");
    } else {
        println!("{:?} prior for {clue:?} over {} ({} areas):", report.prior.source, map.name, labels.len());
        for (l, p) in rows {
            println!("  {p:6.3}  {l}");
        }
    }
    Ok(())
}

/// The cases of a CSV, or of every venue in a folder (optionally one split of them).
pub fn cases(csv: Option<&Path>, venues: Option<&Path>, split: Option<Split>) -> Result<Vec<ClueCase>> {
    match (csv, venues) {
        (Some(f), None) => Ok(venue::read_cases(f)?),
        (None, Some(dir)) => {
            let all = Venue::load_dir(dir)?;
            let picked: Vec<&Venue> = all.iter().filter(|v| split.is_none_or(|s| v.split == s)).collect();
            if picked.is_empty() {
                bail!("no venues in {} (split {:?})", dir.display(), split.map(Split::name));
            }
            Ok(venue::clue_cases(picked))
        }
        _ => bail!("give either --cases CSV or --venues DIR"),
    }
}

/// `socrates prior-eval`.
pub async fn eval(cases: &[ClueCase], json: bool, calibrate: bool, out: Option<&PathBuf>) -> Result<()> {
    if cases.is_empty() {
        bail!("no cases");
    }
    let engine = PriorEngine::from_env();
    if engine.embedder.is_none() {
        bail!("prior-eval needs the sentence-embedding model: set SOCRATES_EMBEDDINGS (eval \"$(bash deploy/fetch-models.sh)\")");
    }
    let pb = progress(cases.len(), "cases");
    let mut answered = Vec::with_capacity(cases.len());
    let mut sources = std::collections::BTreeSet::new();
    for c in cases {
        let labels: Vec<&str> = c.areas.iter().map(String::as_str).collect();
        let r = engine.prior_over(&c.venue, &labels, &c.clue).await;
        sources.insert(format!("{:?}", r.prior.source));
        for w in &r.warnings {
            pb.suspend(|| eprintln!("warning: {:?}: {w}", c.clue));
        }
        answered.push(Answered { case: c.clone(), p: r.prior.p });
        pb.inc(1);
    }
    pb.finish_and_clear();
    let report = prior_eval::report(&answered);
    let sources: Vec<String> = sources.into_iter().collect();
    println!("prior: {} (calibration {:?})\n", sources.join("+"), engine.calibration);
    println!("{}", prior_eval::table(&report));
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut csv = String::from("venue,kind,clue,expected,rank,p_truth,top_area,top_p\n");
        for a in &answered {
            let (top, tp) = a.p.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).map_or((0, 0.0), |(i, v)| (i, *v));
            csv += &format!(
                "{},{},\"{}\",{},{},{:.4},{},{:.4}\n",
                a.case.venue,
                a.case.kind,
                a.case.clue.replace('"', "\"\""),
                a.case.expected,
                a.rank(),
                a.p_truth(),
                a.case.areas[top],
                tp
            );
        }
        std::fs::write(dir.join("cases.csv"), csv)?;
        std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&report)?)?;
    }
    if calibrate {
        let emb = engine.embedder.clone().context("no embedder")?;
        let pb = progress(cases.len(), "raw scores");
        let mut raw = Vec::with_capacity(cases.len());
        for c in cases {
            let labels: Vec<&str> = c.areas.iter().map(String::as_str).collect();
            raw.push((c.clone(), prior::clue_scores(&emb, &labels, &c.clue)?));
            pb.inc(1);
        }
        pb.finish_and_clear();
        println!("calibration of the embedding prior on these cases (best mean ln p(truth) first):\n");
        println!("| sharpness | uniform mix | top-1 | mean p(truth) | mean ln p(truth) | truth < 0.05 |");
        println!("|---|---|---|---|---|---|");
        for (c, s) in prior_eval::fit_calibration(&raw, &prior_eval::calibration_grid()).iter().take(12) {
            println!(
                "| {} | {} | {:.3} | {:.3} | {:.3} | {} |",
                c.sharpness, c.uniform_mix, s.top1, s.mean_p_truth, s.mean_log_p_truth, s.truth_below_0_05
            );
        }
        println!();
    }
    // The machine-readable line last, for scripts.
    if json {
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(())
}

fn progress(n: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what} {{elapsed}}"))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// `socrates prior`.
pub async fn show_cmd(args: crate::cli::PriorArgs) -> Result<()> {
    let map = AnnotatedMap::load(crate::cli::resolve_map(&args.map)?)?;
    show(&map, &args.clue, args.json).await
}

/// `socrates prior-eval`.
pub async fn eval_cmd(args: crate::cli::PriorEvalArgs) -> Result<()> {
    let cases = cases(args.cases.as_deref(), args.venues.as_deref(), args.split)?;
    eval(&cases, args.json, args.calibrate, args.out.as_ref()).await
}
