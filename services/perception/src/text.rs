//! Parsing an appearance description into checkable constraints.
//!
//! "wearing a white striped shirt with black hair and a hat" →
//! upper colour white, pattern striped, garment shirt, hair black, hat yes.
//! Words the model cannot check ("glasses", "tall") are kept as unverifiable so the answer can
//! say so instead of silently ignoring them.

use socrates_proto::MAX_TEXT_BYTES;

/// What a description asks for.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Constraints {
    pub upper_colour: Option<&'static str>,
    pub garment: Option<String>,
    pub pattern: Option<&'static str>,
    pub hair_colour: Option<&'static str>,
    /// `Some(true)`: wears headwear; `Some(false)`: "without a hat".
    pub hat: Option<bool>,
    /// Content words this model cannot verify.
    pub unverifiable: Vec<String>,
}

/// Why a description cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TextError {
    #[error("the appearance text is empty")]
    Empty,
    #[error("the appearance text is {0} bytes, over the {MAX_TEXT_BYTES}-byte limit")]
    TooLong(usize),
    #[error("the appearance text names nothing this model can check ({0:?})")]
    NothingCheckable(String),
}

const COLOUR_WORDS: &[(&str, &str)] = &[
    ("black", "black"),
    ("dark", "black"),
    ("gray", "gray"),
    ("grey", "gray"),
    ("silver", "gray"),
    ("white", "white"),
    ("cream", "white"),
    ("ivory", "white"),
    ("red", "red"),
    ("maroon", "red"),
    ("burgundy", "red"),
    ("crimson", "red"),
    ("pink", "pink"),
    ("magenta", "pink"),
    ("orange", "orange"),
    ("brown", "brown"),
    ("tan", "beige"),
    ("beige", "beige"),
    ("khaki", "beige"),
    ("camel", "beige"),
    ("yellow", "yellow"),
    ("mustard", "yellow"),
    ("gold", "yellow"),
    ("green", "green"),
    ("olive", "green"),
    ("teal", "green"),
    ("blue", "blue"),
    ("navy", "blue"),
    ("denim", "blue"),
    ("turquoise", "blue"),
    ("purple", "purple"),
    ("violet", "purple"),
    ("lilac", "purple"),
];

const HAIR_WORDS: &[(&str, &str)] = &[
    ("black", "black"),
    ("dark", "black"),
    ("brown", "brown"),
    ("brunette", "brown"),
    ("auburn", "red"),
    ("chestnut", "brown"),
    ("blonde", "blonde"),
    ("blond", "blonde"),
    ("golden", "blonde"),
    ("fair", "blonde"),
    ("gray", "gray"),
    ("grey", "gray"),
    ("silver", "gray"),
    ("white", "white"),
    ("red", "red"),
    ("ginger", "red"),
];

const GARMENTS: &[&str] = &[
    "shirt",
    "tshirt",
    "t-shirt",
    "tee",
    "blouse",
    "coat",
    "jacket",
    "dress",
    "suit",
    "sweater",
    "jumper",
    "knit",
    "vest",
    "top",
    "blazer",
    "cape",
    "hoodie",
    "cardigan",
    "uniform",
    "spacesuit",
    "jumpsuit",
    "parka",
    "polo",
    "tank",
    "sweatshirt",
    "overcoat",
    "trench",
];

const PATTERNS: &[(&str, &str)] = &[("striped", "striped"), ("stripes", "striped"), ("stripy", "striped")];
const UNCHECKED_PATTERNS: &[&str] = &["plaid", "checked", "checkered", "dotted", "floral", "patterned"];
const HATS: &[&str] = &["hat", "cap", "beanie", "helmet", "beret", "fedora", "headscarf", "hood"];
const STOP: &[&str] = &[
    "a", "an", "the", "with", "and", "wearing", "wears", "in", "is", "has", "having", "of", "person", "who", "that",
    "on", "light", "bright", "pale", "deep", "hair", "haired", "colored", "coloured", "some",
];

/// Parses `text` into [`Constraints`].
/// The colour a description means by `word` ("navy" and "denim" mean blue, "grey" gray), as
/// [`parse`] reads it; `None` for a word that names no colour.
pub fn colour_word(word: &str) -> Option<&'static str> {
    let w = word.trim().to_lowercase();
    COLOUR_WORDS.iter().find(|(k, _)| *k == w).map(|(_, c)| *c)
}

pub fn parse(text: &str) -> Result<Constraints, TextError> {
    let trimmed = text.trim();
    if trimmed.is_empty() {
        return Err(TextError::Empty);
    }
    if trimmed.len() > MAX_TEXT_BYTES {
        return Err(TextError::TooLong(trimmed.len()));
    }
    let lower = trimmed.to_lowercase();
    let words: Vec<&str> =
        lower.split(|c: char| !(c.is_alphanumeric() || c == '-')).filter(|w| !w.is_empty()).collect();
    let mut c = Constraints::default();
    let mut pending_colour: Option<&'static str> = None;
    let mut negate_next_hat = false;
    for (i, &w) in words.iter().enumerate() {
        let next = words.get(i + 1).copied();
        if w == "without" || w == "no" {
            negate_next_hat = true;
            continue;
        }
        if next == Some("hair") || next == Some("haired") {
            if let Some((_, h)) = HAIR_WORDS.iter().find(|(k, _)| *k == w) {
                c.hair_colour = Some(h);
                continue;
            }
        }
        if let Some((_, col)) = COLOUR_WORDS.iter().find(|(k, _)| *k == w) {
            pending_colour = Some(col);
            continue;
        }
        if let Some((_, p)) = PATTERNS.iter().find(|(k, _)| *k == w) {
            c.pattern = Some(p);
            continue;
        }
        if GARMENTS.contains(&w) {
            c.garment = Some(w.to_owned());
            if let Some(col) = pending_colour.take() {
                c.upper_colour.get_or_insert(col);
            }
            continue;
        }
        if HATS.contains(&w) {
            c.hat = Some(!negate_next_hat);
            negate_next_hat = false;
            pending_colour = None; // a hat's colour is not checked
            continue;
        }
        if STOP.contains(&w) {
            continue;
        }
        if UNCHECKED_PATTERNS.contains(&w) {
            c.unverifiable.push(w.to_owned());
            continue;
        }
        c.unverifiable.push(w.to_owned());
    }
    // "a blonde" / "blonde woman": a lone hair word with no garment after it.
    if c.upper_colour.is_none() && c.garment.is_none() {
        if let Some(col) = pending_colour {
            c.upper_colour = Some(col);
        }
    }
    if c.upper_colour.is_none() && c.hair_colour.is_none() && c.hat.is_none() && c.pattern.is_none() {
        return Err(TextError::NothingCheckable(trimmed.chars().take(80).collect()));
    }
    Ok(c)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_papers_prompts() {
        let c = parse("wearing a white shirt with black hair").unwrap();
        assert_eq!(
            (c.upper_colour, c.garment.as_deref(), c.hair_colour, c.hat),
            (Some("white"), Some("shirt"), Some("black"), None)
        );
        let c = parse("wearing a striped shirt with brown hair").unwrap();
        assert_eq!((c.pattern, c.upper_colour, c.hair_colour), (Some("striped"), None, Some("brown")));
        let c = parse("wearing a black shirt with a hat").unwrap();
        assert_eq!((c.upper_colour, c.hat), (Some("black"), Some(true)));
        let c = parse("wearing a red knit with black hair").unwrap();
        assert_eq!((c.upper_colour, c.garment.as_deref()), (Some("red"), Some("knit")));
        let c = parse("Wearing a grey coat and a hat").unwrap();
        assert_eq!((c.upper_colour, c.hat), (Some("gray"), Some(true)));
    }

    #[test]
    fn unknown_words_are_reported_not_ignored() {
        let c = parse("wearing a blue coat with glasses and a scarf").unwrap();
        assert_eq!(c.upper_colour, Some("blue"));
        assert_eq!(c.unverifiable, vec!["glasses".to_owned(), "scarf".to_owned()]);
        let c = parse("a blue shirt without a hat").unwrap();
        assert_eq!(c.hat, Some(false));
    }

    #[test]
    fn empty_huge_and_uncheckable_texts_are_errors() {
        assert_eq!(parse("   "), Err(TextError::Empty));
        assert!(matches!(parse(&"blue ".repeat(3000)), Err(TextError::TooLong(_))));
        assert!(matches!(parse("a very tall person"), Err(TextError::NothingCheckable(_))));
    }
}
