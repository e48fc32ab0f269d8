//! Generated buildings: `socrates map generate` (one) and the sets `socrates eval --generated`
//! runs on, with their report per split and per venue.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use socrates_map::generate::{self, GenerateOptions};
use socrates_map::venue::{Split, Venue};
use socrates_map::{render, AnnotatedMap};
use socrates_proto::SearchMethod;
use socrates_sim::eval;

/// One generated map of a set.
#[derive(Debug, Clone)]
pub struct Made {
    pub dir: PathBuf,
    pub name: String,
    pub venue: String,
    pub split: Split,
}

fn load_venue(dir: &Path, name: &str) -> Result<Venue> {
    let path = dir.join(format!("{name}.yaml"));
    if !path.exists() {
        let known: Vec<String> =
            Venue::load_dir(dir).map(|v| v.into_iter().map(|v| v.venue).collect()).unwrap_or_default();
        bail!("no venue {name:?} in {} (venues: {})", dir.display(), known.join(", "));
    }
    Ok(Venue::load(&path)?)
}

/// `socrates map generate`.
pub fn generate_one(
    venues: &Path,
    venue: &str,
    seed: u64,
    targets: usize,
    areas: usize,
    out: &Path,
    render_to: Option<&Path>,
) -> Result<()> {
    let v = load_venue(venues, venue)?;
    let m = generate::generate(&v, &GenerateOptions { seed, targets, areas })?;
    m.write(out)?;
    // What was written must load as any map does.
    let map = AnnotatedMap::load(out).with_context(|| format!("the generated map {} does not load", out.display()))?;
    if let Some(png) = render_to {
        let overlay = render::Overlay {
            title: Some(format!("{}: {}", map.name, map.scenario.description)),
            ..Default::default()
        };
        render::render(&map, &overlay, 20.0).save(png).with_context(|| format!("writing {}", png.display()))?;
    }
    println!(
        "{} ({}): {} areas ({}), {} targets, {} distractors, budget {} m -> {}",
        m.name,
        v.split.name(),
        map.areas.len(),
        map.labels().join(", "),
        map.scenario.people.len(),
        map.scenario.distractors.len(),
        map.scenario.budget.path_length_m,
        out.display()
    );
    Ok(())
}

/// `n` buildings, venues in turn (file order), seeds 0, 1, ... per venue, written under `out`.
pub fn generate_set(
    venue_dir: &Path,
    n: usize,
    only: &[String],
    split: Option<Split>,
    out: &Path,
) -> Result<Vec<Made>> {
    let all = Venue::load_dir(venue_dir)?;
    for name in only {
        if !all.iter().any(|v| &v.venue == name) {
            let known: Vec<&str> = all.iter().map(|v| v.venue.as_str()).collect();
            bail!("no venue {name:?} in {} (venues: {})", venue_dir.display(), known.join(", "));
        }
    }
    let picked: Vec<&Venue> = all
        .iter()
        .filter(|v| only.is_empty() || only.contains(&v.venue))
        .filter(|v| split.is_none_or(|s| v.split == s))
        .collect();
    if picked.is_empty() || n == 0 {
        bail!("no buildings to generate (--generated {n}, {} venues picked)", picked.len());
    }
    let mut made = Vec::with_capacity(n);
    for k in 0..n {
        let v = picked[k % picked.len()];
        let seed = (k / picked.len()) as u64;
        let m = generate::generate(v, &GenerateOptions { seed, ..Default::default() })?;
        let dir = out.join(&m.name);
        m.write(&dir)?;
        made.push(Made { dir, name: m.name, venue: v.venue.clone(), split: v.split });
    }
    let venues: std::collections::BTreeSet<&str> = made.iter().map(|m| m.venue.as_str()).collect();
    eprintln!("{} buildings over {} venues -> {}", made.len(), venues.len(), out.display());
    Ok(made)
}

/// The generated benchmark's report: every split and venue on its own (ordering included),
/// printed and written to OUT/generated.md.
pub fn report_generated(methods: &[SearchMethod], episodes: &[eval::Episode], made: &[Made], out: &Path) -> Result<()> {
    let noise = socrates_sim::OracleNoise::default();
    let mut s = String::new();
    let subset = |pred: &dyn Fn(&Made) -> bool| {
        let maps: Vec<String> = made.iter().filter(|m| pred(m)).map(|m| m.name.clone()).collect();
        let eps: Vec<eval::Episode> = episodes.iter().filter(|e| maps.contains(&e.map)).cloned().collect();
        (maps, eps)
    };
    for split in [Split::Tune, Split::Holdout] {
        let (maps, eps) = subset(&|m| m.split == split);
        if eps.is_empty() {
            continue;
        }
        let r = eval::summarise(&maps, methods, &eps, noise);
        s += &format!("## {} venues ({} buildings)\n\n", split.name(), maps.len());
        // The overall table and the ordering; the per-building tables are in results.md.
        let table = eval::table(&r).replace(&format!("Maps: {}\n\n", maps.join(", ")), "");
        let overall =
            maps.first().and_then(|m| table.find(&format!("\n{m}:\n"))).map_or(table.as_str(), |i| &table[..i]);
        s += overall.trim_end();
        s += "\n";
        s += "\n";
    }
    s += "## per venue\n\n| venue | split | buildings | method | SPL | SR | # FD |\n|---|---|---|---|---|---|---|\n";
    let mut venues: Vec<(&str, Split)> = made.iter().map(|m| (m.venue.as_str(), m.split)).collect();
    venues.sort();
    venues.dedup();
    for (venue, split) in venues {
        let (maps, eps) = subset(&|m| m.venue == venue);
        let r = eval::summarise(&maps, methods, &eps, noise);
        for m in &r.methods {
            if let Some(x) = r.overall.get(m) {
                s += &format!(
                    "| {venue} | {} | {} | {m} | {:.3} | {:.3} | {:.2} |\n",
                    split.name(),
                    maps.len(),
                    x.spl,
                    x.sr,
                    x.fd
                );
            }
        }
    }
    std::fs::write(out.join("generated.md"), &s)
        .with_context(|| format!("writing {}", out.join("generated.md").display()))?;
    println!("{s}");
    Ok(())
}

/// `socrates map generate`.
pub fn generate_cmd(args: crate::cli::MapGenerateArgs) -> Result<()> {
    generate_one(&args.venues, &args.venue, args.seed, args.targets, args.areas, &args.out, args.render.as_deref())
}

/// `socrates map clue-cases`.
pub fn clue_cases(args: crate::cli::MapClueCasesArgs) -> Result<()> {
    let cases = crate::prior_cli::cases(None, Some(&args.venues), args.split)?;
    let out = &args.out;
    std::fs::write(out, socrates_map::venue::write_cases(&cases))
        .with_context(|| format!("writing {}", out.display()))?;
    println!("{} clue cases -> {}", cases.len(), out.display());
    Ok(())
}

/// `socrates map render`: check a map folder and draw it.
pub fn render_cmd(args: crate::cli::MapRenderArgs) -> Result<()> {
    let map = AnnotatedMap::load(crate::cli::resolve_map(&args.map)?)?;
    let overlay =
        render::Overlay { title: Some(format!("{}: {}", map.name, map.scenario.description)), ..Default::default() };
    let out = &args.out;
    render::render(&map, &overlay, args.scale).save(out).with_context(|| format!("writing {}", out.display()))?;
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
