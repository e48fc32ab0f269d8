//! Prints the embedding prior of every scenario person of the given maps, next to where the
//! person really is: `cargo run -p socrates-search --example priors -- maps/house maps/office`.

use socrates_map::AnnotatedMap;
use socrates_search::prior;
use socrates_vision::embed::SentenceEmbedder;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let emb = SentenceEmbedder::from_env()?;
    for dir in std::env::args().skip(1) {
        let map = AnnotatedMap::load(&dir)?;
        let labels = map.labels();
        println!("{}: {}", map.name, labels.join(" | "));
        for p in &map.scenario.people {
            let pose = p.pose();
            let truth = map.area_at(pose.x, pose.y).map_or("-", |a| a.label.as_str());
            let pr = prior::from_clue(&emb, &labels, &p.clue, &prior::Calibration::default())?;
            let best = labels[pr.p.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i)];
            let ps: Vec<String> = pr.p.iter().map(|v| format!("{v:.2}")).collect();
            println!("  {:<40} truth {:<22} best {:<22} {}", p.clue, truth, best, ps.join(" "));
        }
    }
    Ok(())
}
