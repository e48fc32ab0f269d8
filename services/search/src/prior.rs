//! The search prior p(a_i | t2): how likely the described person is in each labelled area.
//!
//! - **LLM prior** (paper eq. 1-2): the prompt below goes to a chat model M = 20 times; for each
//!   answer s_k, score(a_i, s_k) = max over the answer's word n-grams of cos(w(a_i), w(n-gram)),
//!   and p(a_i | t2) is the mean over answers. Embeddings are sentence vectors (MPNet; the paper
//!   used word2vec); n-grams up to three words, stop words dropped, so a multi-word label like
//!   "living room with TV" can match "living room".
//! - **Embedding prior** (the embedded default, no LLM): the clue and each area are put in
//!   the same kind of sentence, "a person who is {clue}" and "a person in the {label}", and
//!   s_i = exp(κ (cos_i − max_j cos_j)) with κ = [`SCORE_SCALE`]. The sentences compare a
//!   person with a person at a place, so the model weighs what the clue says about where
//!   someone is, not whether its words look like the label's: with MPNet it ranks the true
//!   area first for 0.72 of the tuning venues' clues against 0.61 for the per-n-gram contrast
//!   it replaced (0.69 of the held-back venues' clues; docs/search.md).
//! - **Uniform**: every area alike (CoW and CoW + indirect ignore language).
//!
//! Every prior is a distribution: the scores above are turned into probabilities that sum to 1
//! and never reach 0 ([`Calibration`]), so no area is ruled out by a clue the model misread. An
//! LLM answer that names an area (its label, up to plurals, possessives and case) votes for that
//! area outright; only answers that name none are scored by n-gram similarity.

use socrates_proto::PriorSource;

use crate::embed::{cosine, EmbedError, SentenceEmbedder};

/// The paper's number of LLM answers M.
pub use socrates_llm::ANSWERS_M;

/// An answer is on topic when some area scores at least this; a reply where fewer than a
/// quarter of the answers are on topic is treated as off-topic text (the mission falls back to
/// the embedding prior).
pub const ON_TOPIC_SIMILARITY: f64 = 0.5;

const STOP_WORDS: &[&str] = &[
    "a", "an", "the", "and", "or", "but", "of", "to", "in", "on", "at", "for", "with", "by", "from", "is", "are", "be",
    "was", "were", "it", "its", "this", "that", "they", "he", "she", "his", "her", "them", "their", "x", "can",
    "could", "may", "might", "would", "will", "likely", "most", "probably", "often", "usually", "not", "always",
    "find", "found", "where", "there", "here", "as", "so", "if", "you", "i", "we", "be", "also", "who", "which",
    "what", "when", "into", "near", "about", "some", "any", "all", "other", "than", "then", "because",
];

/// A computed prior.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    pub source: PriorSource,
    /// One probability per label, in the map's label order.
    pub p: Vec<f64>,
}

impl Prior {
    pub fn uniform(n: usize) -> Self {
        Self { source: PriorSource::Uniform, p: vec![1.0 / n.max(1) as f64; n] }
    }
}

/// How raw area scores (each ≥ 0, larger = likelier) become probabilities:
/// q_i ∝ s_i^sharpness, then p_i = (1 − uniform_mix) q_i + uniform_mix / n. Every area keeps at
/// least uniform_mix / n, and the probabilities sum to 1. The defaults were chosen on the tuning
/// venues of `maps/venues` (`socrates prior-eval`, docs/search.md); the held-back venues were
/// measured once with them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub sharpness: f64,
    pub uniform_mix: f64,
}

impl Default for Calibration {
    fn default() -> Self {
        Self { sharpness: DEFAULT_SHARPNESS, uniform_mix: DEFAULT_UNIFORM_MIX }
    }
}

/// Chosen on the tuning venues (docs/search.md, "Calibration").
pub const DEFAULT_SHARPNESS: f64 = 2.0;
/// Chosen on the tuning venues (docs/search.md, "Calibration").
pub const DEFAULT_UNIFORM_MIX: f64 = 0.02;

impl Calibration {
    /// Probabilities from scores; all-zero (or non-finite) scores give the uniform prior.
    pub fn apply(&self, scores: &[f64]) -> Vec<f64> {
        let n = scores.len();
        if n == 0 {
            return Vec::new();
        }
        let mix = self.uniform_mix.clamp(0.0, 1.0);
        let q: Vec<f64> = scores
            .iter()
            .map(|&s| if s.is_finite() && s > 0.0 { s.powf(self.sharpness.max(1e-3)) } else { 0.0 })
            .collect();
        let total: f64 = q.iter().sum();
        if total <= 0.0 || !total.is_finite() {
            return vec![1.0 / n as f64; n];
        }
        q.iter().map(|v| (1.0 - mix) * v / total + mix / n as f64).collect()
    }
}

/// The paper's prompt, with the map's place word ("lab", "house", "office").
pub fn prompt(place: &str, labels: &[&str], clue: &str) -> String {
    let areas = match labels {
        [] => String::new(),
        [one] => (*one).to_owned(),
        [rest @ .., last] => format!("{}, and {last}", rest.join(", ")),
    };
    format!(
        "The {place} is composed of {areas}. X is a {} but not always. Where can I find X in the {place}?",
        clue.trim()
    )
}

/// Lower-case content words of `text`.
pub fn words(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .filter(|w| !STOP_WORDS.contains(&w.as_str()))
        .collect()
}

/// Words that join phrases: an n-gram never spans one.
const CONJUNCTIONS: &[&str] = &["and", "or", "but", "nor"];

/// The phrases of `text`: split at punctuation and at conjunctions, so that "employee and
/// taking a rest" is "employee" | "taking a rest" and "the living room, watching TV" is "the
/// living room" | "watching TV".
pub fn phrases(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for clause in text.split([',', '.', ';', ':', '!', '?', '(', ')', '"', '\n']) {
        let mut phrase: Vec<&str> = Vec::new();
        for w in clause.split(|c: char| !c.is_alphanumeric()).filter(|w| !w.is_empty()) {
            if CONJUNCTIONS.contains(&w.to_lowercase().as_str()) {
                if !phrase.is_empty() {
                    out.push(phrase.join(" "));
                }
                phrase.clear();
            } else {
                phrase.push(w);
            }
        }
        if !phrase.is_empty() {
            out.push(phrase.join(" "));
        }
    }
    out
}

/// Word n-grams (n = 1..=3, stop words dropped) within each phrase of `text`: a gram that ran
/// across "and" ("employee taking") is no phrase of the text, and it voted for the wrong area.
pub fn grams(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for phrase in phrases(text) {
        let w = words(&phrase);
        for n in 1..=3 {
            for win in w.windows(n) {
                out.push(win.join(" "));
            }
        }
    }
    out
}

/// max over `candidates` of cos(label, candidate), per label.
fn best_similarity(emb: &SentenceEmbedder, labels: &[&str], candidates: &[String]) -> Result<Vec<f64>, EmbedError> {
    if candidates.is_empty() {
        return Ok(vec![0.0; labels.len()]);
    }
    let lv = emb.embed(labels)?;
    let refs: Vec<&str> = candidates.iter().map(String::as_str).collect();
    let cv = emb.embed(&refs)?;
    Ok(lv.iter().map(|l| cv.iter().map(|c| cosine(l, c)).fold(f64::NEG_INFINITY, f64::max).clamp(0.0, 1.0)).collect())
}

/// Why answers could not give a prior.
#[derive(Debug, thiserror::Error)]
pub enum PriorError {
    #[error(transparent)]
    Embed(#[from] EmbedError),
    #[error("no answers")]
    NoAnswers,
    #[error("off-topic answers: only {on_topic} of {total} mention anything like an area")]
    OffTopic { on_topic: usize, total: usize },
}

/// A word as labels and answers are compared: lower case, a plural or possessive ending off
/// ("nurses'", "nurse's" and "nurses" are all "nurse"; "counters" is "counter").
fn stem(word: &str) -> String {
    let w = word.to_lowercase();
    let w = w.trim_end_matches(['\'', '’']);
    let w = w.strip_suffix("'s").or_else(|| w.strip_suffix("’s")).unwrap_or(w);
    if w.len() > 4 && w.ends_with("ies") {
        return format!("{}y", &w[..w.len() - 3]);
    }
    if w.len() > 4 && (w.ends_with("ches") || w.ends_with("shes") || w.ends_with("sses") || w.ends_with("xes")) {
        return w[..w.len() - 2].to_owned();
    }
    if w.len() > 3 && w.ends_with('s') && !w.ends_with("ss") && !w.ends_with("us") && !w.ends_with("is") {
        return w[..w.len() - 1].to_owned();
    }
    w.to_owned()
}

/// The stemmed words of `text`, with apostrophes kept inside words and hyphens splitting them.
fn stemmed_words(text: &str) -> Vec<String> {
    text.split(|c: char| !(c.is_alphanumeric() || c == '\'' || c == '’'))
        .map(|w| w.trim_matches(['\'', '’']))
        .filter(|w| !w.is_empty())
        .map(stem)
        .collect()
}

/// The areas an answer names: labels whose words (stemmed) occur in a row in the answer. A
/// label inside a longer named label ("room" in "waiting room") is not named by it.
pub fn named_areas(labels: &[&str], answer: &str) -> Vec<usize> {
    let words = stemmed_words(answer);
    let mut spans: Vec<(usize, usize, usize)> = Vec::new(); // (label, start, end)
    for (i, label) in labels.iter().enumerate() {
        let lw = stemmed_words(label);
        if lw.is_empty() || lw.len() > words.len() {
            continue;
        }
        for start in 0..=words.len() - lw.len() {
            if words[start..start + lw.len()] == lw[..] {
                spans.push((i, start, start + lw.len()));
            }
        }
    }
    let mut named: Vec<usize> = spans
        .iter()
        .filter(|&&(i, s, e)| !spans.iter().any(|&(j, s2, e2)| j != i && s2 <= s && e <= e2 && e2 - s2 > e - s))
        .map(|&(i, _, _)| i)
        .collect();
    named.sort_unstable();
    named.dedup();
    named
}

/// The paper's p(a_i | t2) from M answers: an answer that names areas votes 1 for each of them;
/// one that names none votes the best n-gram similarity per area. The mean vote is calibrated.
pub fn from_answers(
    emb: &SentenceEmbedder,
    labels: &[&str],
    answers: &[String],
    calibration: &Calibration,
) -> Result<Prior, PriorError> {
    if answers.is_empty() {
        return Err(PriorError::NoAnswers);
    }
    let mut sum = vec![0.0; labels.len()];
    let mut on_topic = 0;
    for a in answers {
        let named = named_areas(labels, a);
        let s = if named.is_empty() {
            best_similarity(emb, labels, &grams(a))?
        } else {
            (0..labels.len()).map(|i| if named.contains(&i) { 1.0 } else { 0.0 }).collect()
        };
        if s.iter().any(|&v| v >= ON_TOPIC_SIMILARITY) {
            on_topic += 1;
        }
        sum.iter_mut().zip(&s).for_each(|(t, v)| *t += v);
    }
    if on_topic * 4 < answers.len() {
        return Err(PriorError::OffTopic { on_topic, total: answers.len() });
    }
    let m = answers.len() as f64;
    let mean: Vec<f64> = sum.into_iter().map(|t| t / m).collect();
    Ok(Prior { source: PriorSource::Llm, p: calibration.apply(&mean) })
}

/// The embedded default: contrastive clue-to-label similarity, calibrated.
pub fn from_clue(
    emb: &SentenceEmbedder,
    labels: &[&str],
    clue: &str,
    calibration: &Calibration,
) -> Result<Prior, EmbedError> {
    Ok(Prior { source: PriorSource::Embedding, p: calibration.apply(&clue_scores(emb, labels, clue)?) })
}

/// The sentence a clue is embedded in for the embedding prior.
pub fn clue_sentence(clue: &str) -> String {
    format!("a person who is {}", clue.trim())
}

/// The sentence an area label is embedded in for the embedding prior.
pub fn area_sentence(label: &str) -> String {
    format!("a person in the {}", label.trim())
}

/// κ of the embedding prior's exp(κ cos): cosines of two sentences of one template differ by
/// tenths, so κ spreads them; the calibration's exponent (chosen on the tuning venues) sets
/// the final sharpness.
pub const SCORE_SCALE: f64 = 10.0;

/// The embedding prior's raw scores (> 0, the likeliest area 1), before calibration.
pub fn clue_scores(emb: &SentenceEmbedder, labels: &[&str], clue: &str) -> Result<Vec<f64>, EmbedError> {
    let areas: Vec<String> = labels.iter().map(|l| area_sentence(l)).collect();
    let refs: Vec<&str> = areas.iter().map(String::as_str).collect();
    let lv = emb.embed(&refs)?;
    let c = clue_sentence(clue);
    let cv = emb.embed(&[c.as_str()])?;
    let Some(cv) = cv.first() else { return Ok(vec![1.0; labels.len()]) };
    let cos: Vec<f64> = lv.iter().map(|l| cosine(l, cv)).collect();
    let best = cos.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok(cos.iter().map(|c| (SCORE_SCALE * (c - best)).exp()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prompt_follows_the_paper_and_the_map() {
        let p = prompt("house", &["kitchen", "bedroom", "living room"], " mom and cooking for dinner ");
        assert_eq!(
            p,
            "The house is composed of kitchen, bedroom, and living room. X is a mom and cooking for dinner but \
             not always. Where can I find X in the house?"
        );
        assert_eq!(
            prompt("lab", &["sofa"], "professor"),
            "The lab is composed of sofa. X is a professor but not always. Where can I find X in the lab?"
        );
    }

    #[test]
    fn grams_drop_stop_words_and_span_three_words() {
        let g = grams("X is most likely in the Living Room, watching TV.");
        assert!(g.contains(&"living room".to_owned()));
        assert!(g.contains(&"watching tv".to_owned()));
        assert!(g.contains(&"tv".to_owned()));
        assert!(!g.iter().any(|w| w == "the" || w == "x"));
        assert!(grams("the and of").is_empty());
    }

    #[test]
    fn an_answer_names_an_area_by_its_label_up_to_plurals_possessives_and_case() {
        let labels = ["waiting room", "nurses' station", "pharmacy", "room", "check-in counters"];
        assert_eq!(named_areas(&labels, "X is most likely in the Waiting Room."), [0]);
        assert_eq!(named_areas(&labels, "at the nurse's station"), [1]);
        assert_eq!(named_areas(&labels, "by the nurses station or in the pharmacies"), [1, 2]);
        assert_eq!(named_areas(&labels, "near the check-in counter"), [4]);
        // "room" alone is named only where no longer label covers it.
        assert_eq!(named_areas(&labels, "in a room next to the waiting room"), [0, 3]);
        assert!(named_areas(&labels, "somewhere in the hospital").is_empty());
    }

    #[test]
    fn calibrated_priors_sum_to_one_and_keep_every_area_above_the_floor() {
        let c = Calibration { sharpness: 1.0, uniform_mix: 0.2 };
        let p = c.apply(&[3.0, 1.0, 0.0, 0.0]);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((p[2] - 0.05).abs() < 1e-12 && p[3] == p[2], "{p:?}");
        assert!((p[0] - (0.8 * 0.75 + 0.05)).abs() < 1e-12, "{p:?}");
        // Nothing to go on: uniform.
        assert_eq!(c.apply(&[0.0, f64::NAN]), [0.5, 0.5]);
        assert!(c.apply(&[]).is_empty());
        let sharp = Calibration { sharpness: 2.0, uniform_mix: 0.0 }.apply(&[2.0, 1.0]);
        assert!((sharp[0] - 0.8).abs() < 1e-12, "{sharp:?}");
    }

    #[test]
    fn grams_stay_inside_phrases() {
        assert_eq!(phrases("employee and taking a rest"), ["employee", "taking a rest"]);
        assert_eq!(
            phrases("In the kitchen, or the living room; maybe (bedroom)"),
            ["In the kitchen", "the living room", "maybe", "bedroom"]
        );
        let g = grams("employee and taking a rest");
        assert_eq!(g, ["employee", "taking", "rest", "taking rest"]);
        // Nothing across the comma or the conjunction.
        let g = grams("X is most likely in the Living Room, watching TV.");
        assert!(!g.contains(&"room watching".to_owned()) && !g.contains(&"living room watching".to_owned()));
        assert!(phrases(" , and . ").is_empty());
    }
}
