//! The search prior p(a_i | t2): how likely the described person is in each labelled area.
//!
//! - **LLM prior** (paper eq. 1-2): the prompt below goes to a chat model M = 20 times; for each
//!   answer s_k, score(a_i, s_k) = max over the answer's word n-grams of cos(w(a_i), w(n-gram)),
//!   and p(a_i | t2) is the mean over answers. Embeddings are MiniLM sentence vectors (the paper
//!   used word2vec); n-grams up to three words, stop words dropped, so a multi-word label like
//!   "living room with TV" can match "living room".
//! - **Embedding prior** (the embedded default, no LLM): the clue itself is the one "answer",
//!   scored contrastively: s_i = sum over the clue's n-grams g (and the whole clue) of
//!   cos(label_i, g) − mean_j cos(label_j, g), at least 0, then divided by the best area's s (the
//!   likeliest area has p = 1). Raw cosines of a short clue sit in a narrow band that w_e = 30
//!   would barely separate; the contrast keeps only what tells the areas apart. Summing (every
//!   gram votes, as every answer does in the LLM prior) rather than taking the best gram keeps
//!   one role word from deciding: "employee" resembles "office desks" more than "rest"
//!   resembles "break room", but "taking a rest" speaks through several grams.
//! - **Uniform**: every area 1 (CoW and CoW + indirect ignore language).

use socrates_proto::PriorSource;

use crate::embed::{cosine, EmbedError, SentenceEmbedder};

/// The paper's number of LLM answers M.
pub const ANSWERS_M: usize = 20;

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
        Self { source: PriorSource::Uniform, p: vec![1.0; n] }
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

/// The paper's p(a_i | t2) from M answers.
pub fn from_answers(emb: &SentenceEmbedder, labels: &[&str], answers: &[String]) -> Result<Prior, PriorError> {
    if answers.is_empty() {
        return Err(PriorError::NoAnswers);
    }
    let mut sum = vec![0.0; labels.len()];
    let mut on_topic = 0;
    for a in answers {
        let s = best_similarity(emb, labels, &grams(a))?;
        if s.iter().any(|&v| v >= ON_TOPIC_SIMILARITY) {
            on_topic += 1;
        }
        sum.iter_mut().zip(&s).for_each(|(t, v)| *t += v);
    }
    if on_topic * 4 < answers.len() {
        return Err(PriorError::OffTopic { on_topic, total: answers.len() });
    }
    let m = answers.len() as f64;
    Ok(Prior { source: PriorSource::Llm, p: sum.into_iter().map(|t| t / m).collect() })
}

/// The embedded default: contrastive clue-to-label similarity, relative to the best area.
pub fn from_clue(emb: &SentenceEmbedder, labels: &[&str], clue: &str) -> Result<Prior, EmbedError> {
    let mut candidates = grams(clue);
    candidates.push(clue.trim().to_lowercase());
    let lv = emb.embed(labels)?;
    let refs: Vec<&str> = candidates.iter().map(String::as_str).collect();
    let cv = emb.embed(&refs)?;
    // How much more each gram resembles this label than the average label, summed over the
    // grams: "employee" leans to the desks, "rest", "taking rest" and the whole clue to the
    // break room.
    let s: Vec<f64> = lv
        .iter()
        .map(|l| {
            cv.iter()
                .map(|c| cosine(l, c) - lv.iter().map(|o| cosine(o, c)).sum::<f64>() / lv.len() as f64)
                .sum::<f64>()
                .max(0.0)
        })
        .collect();
    let best = s.iter().copied().fold(0.0, f64::max);
    let p = if best > 0.0 { s.iter().map(|v| v / best).collect() } else { vec![1.0; labels.len()] };
    Ok(Prior { source: PriorSource::Embedding, p })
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
