//! Venues: the vocabulary of a kind of building (`maps/venues/*.yaml`) — its area labels, what
//! furniture fills each area, and a bank of location clues per area, of four kinds (role,
//! activity, both, indirect). The map generator draws buildings from a venue; the prior
//! evaluation asks the prior about every clue of the bank.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::MapError;

/// Which side of the development split a venue is on: tuned on, or held back for reporting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Tune,
    Holdout,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Split::Tune => "tune",
            Split::Holdout => "holdout",
        }
    }
}

impl std::str::FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "tune" => Ok(Split::Tune),
            "holdout" => Ok(Split::Holdout),
            _ => Err(format!("unknown split {s:?} (tune, holdout)")),
        }
    }
}

/// What fills an area: it blocks motion and sight, and makes aisles the search must look down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Furniture {
    /// Open floor.
    None,
    /// Rows of desks.
    Desks,
    /// Long shelving rows with aisles between them.
    Shelves,
    /// Beds along the walls.
    Beds,
    /// Benches in rows.
    Benches,
    /// A counter across part of the room.
    Counters,
    /// Tables scattered over the floor.
    Tables,
}

/// The clues of one area, by kind.
#[derive(Debug, Clone, Deserialize)]
pub struct Clues {
    pub role: Vec<String>,
    pub activity: Vec<String>,
    pub both: Vec<String>,
    pub indirect: Vec<String>,
}

impl Clues {
    /// Every clue with its kind, in a fixed order.
    pub fn all(&self) -> impl Iterator<Item = (&'static str, &str)> {
        let kinds =
            [("role", &self.role), ("activity", &self.activity), ("both", &self.both), ("indirect", &self.indirect)];
        kinds.into_iter().flat_map(|(k, v)| v.iter().map(move |c| (k, c.as_str())))
    }
}

/// One area of a venue's vocabulary.
#[derive(Debug, Clone, Deserialize)]
pub struct VenueArea {
    pub label: String,
    pub furniture: Furniture,
    pub clues: Clues,
}

/// A venue file.
#[derive(Debug, Clone, Deserialize)]
pub struct Venue {
    pub venue: String,
    pub split: Split,
    /// The place word of the prompt ("The hospital is composed of ...").
    pub place: String,
    pub areas: Vec<VenueArea>,
}

/// Fewest clues an area must have: enough of each kind to hold some back.
pub const MIN_CLUES_PER_AREA: usize = 8;

impl Venue {
    /// Reads and checks one venue file.
    pub fn load(path: &Path) -> Result<Self, MapError> {
        let text = std::fs::read_to_string(path).map_err(|e| MapError::io(path, e))?;
        let v: Venue = serde_yaml_ng::from_str(&text)
            .map_err(|e| MapError::Yaml { path: path.to_owned(), message: e.to_string() })?;
        let bad = |label: &str, reason: String| MapError::BadArea { label: format!("{}: {label}", v.venue), reason };
        if v.areas.len() < 3 {
            return Err(bad("", format!("a venue needs at least 3 areas, {} has {}", v.venue, v.areas.len())));
        }
        let mut seen: Vec<String> = Vec::new();
        for a in &v.areas {
            let key = a.label.trim().to_lowercase();
            if key.is_empty() {
                return Err(bad(&a.label, "empty label".into()));
            }
            if seen.contains(&key) {
                return Err(MapError::DuplicateLabel(a.label.clone()));
            }
            seen.push(key);
            let n = a.clues.all().filter(|(_, c)| !c.trim().is_empty()).count();
            if n < MIN_CLUES_PER_AREA || a.clues.all().count() != n {
                return Err(bad(&a.label, format!("needs at least {MIN_CLUES_PER_AREA} non-empty clues, has {n}")));
            }
        }
        Ok(v)
    }

    /// Every `*.yaml` venue in `dir`, by name.
    pub fn load_dir(dir: &Path) -> Result<Vec<Self>, MapError> {
        let entries = std::fs::read_dir(dir).map_err(|e| MapError::io(dir, e))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
            .collect();
        paths.sort();
        paths.iter().map(|p| Venue::load(p)).collect()
    }

    pub fn labels(&self) -> Vec<&str> {
        self.areas.iter().map(|a| a.label.as_str()).collect()
    }
}

/// One question for the prior: which of `areas` is someone described by `clue` in?
#[derive(Debug, Clone, PartialEq)]
pub struct ClueCase {
    pub venue: String,
    pub areas: Vec<String>,
    pub clue: String,
    pub expected: String,
    /// role, activity, both or indirect (empty when the CSV has no such column).
    pub kind: String,
}

/// Every clue of every venue, asked over the venue's whole label list.
pub fn clue_cases<'a>(venues: impl IntoIterator<Item = &'a Venue>) -> Vec<ClueCase> {
    let mut out = Vec::new();
    for v in venues {
        let labels: Vec<String> = v.labels().into_iter().map(str::to_owned).collect();
        for a in &v.areas {
            for (kind, clue) in a.clues.all() {
                out.push(ClueCase {
                    venue: v.venue.clone(),
                    areas: labels.clone(),
                    clue: clue.to_owned(),
                    expected: a.label.clone(),
                    kind: kind.to_owned(),
                });
            }
        }
    }
    out
}

/// Why a cases CSV (clue cases here, appearance cases in perception) was refused.
#[derive(Debug, thiserror::Error)]
pub enum CasesError {
    #[error("reading {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} line {line}: {message}")]
    Format { path: PathBuf, line: usize, message: String },
}

/// Reads `venue,areas,clue,expected[,kind]` (`areas` separated by `|`; `expected` must be one
/// of them). Fields may be double-quoted, with `""` for a quote.
pub fn read_cases(path: &Path) -> Result<Vec<ClueCase>, CasesError> {
    let text = std::fs::read_to_string(path).map_err(|source| CasesError::Io { path: path.to_owned(), source })?;
    parse_cases(&text).map_err(|(line, message)| CasesError::Format { path: path.to_owned(), line, message })
}

fn parse_cases(text: &str) -> Result<Vec<ClueCase>, (usize, String)> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<String> =
        lines.next().map(|(_, l)| split_csv(l)).unwrap_or_default().iter().map(|c| c.trim().to_lowercase()).collect();
    let col = |name: &str| header.iter().position(|c| c == name);
    let need =
        |name: &str| col(name).ok_or_else(|| (1, format!("no {name:?} column (want venue,areas,clue,expected)")));
    let (cv, ca, cc, ce) = (need("venue")?, need("areas")?, need("clue")?, need("expected")?);
    let ck = col("kind");
    let mut out = Vec::new();
    for (n, line) in lines {
        let f = split_csv(line);
        let get = |i: usize| f.get(i).map(|s| s.trim().to_owned()).unwrap_or_default();
        let areas: Vec<String> = get(ca).split('|').map(|a| a.trim().to_owned()).filter(|a| !a.is_empty()).collect();
        let (clue, expected) = (get(cc), get(ce));
        if areas.is_empty() || clue.is_empty() || expected.is_empty() {
            return Err((n + 1, "areas, clue and expected must not be empty".into()));
        }
        if !areas.iter().any(|a| a.eq_ignore_ascii_case(&expected)) {
            return Err((n + 1, format!("expected {expected:?} is not one of the areas {areas:?}")));
        }
        out.push(ClueCase { venue: get(cv), areas, clue, expected, kind: ck.map(get).unwrap_or_default() });
    }
    Ok(out)
}

/// Writes cases in the format [`read_cases`] reads.
pub fn write_cases(cases: &[ClueCase]) -> String {
    let mut s = String::from("venue,areas,clue,expected,kind\n");
    for c in cases {
        let row = [c.venue.clone(), c.areas.join("|"), c.clue.clone(), c.expected.clone(), c.kind.clone()];
        let row: Vec<String> = row.iter().map(|f| quote_csv(f)).collect();
        s += &row.join(",");
        s.push('\n');
    }
    s
}

fn quote_csv(field: &str) -> String {
    if field.contains([',', '"', '\n']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_owned()
    }
}

/// Splits one CSV line: commas outside double quotes, `""` inside quotes is a quote (also the
/// perception case files' reader).
pub fn split_csv(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                if let Some(f) = out.last_mut() {
                    f.push('"');
                }
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(String::new()),
            _ => {
                if let Some(f) = out.last_mut() {
                    f.push(c);
                }
            }
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn cases_round_trip_through_csv_with_quotes_and_commas() {
        let cases = vec![ClueCase {
            venue: "station".into(),
            areas: vec!["platform".into(), "ticket office".into()],
            clue: "a commuter, waiting for the \"8:15\"".into(),
            expected: "platform".into(),
            kind: "both".into(),
        }];
        assert_eq!(parse_cases(&write_cases(&cases)).unwrap(), cases);
    }

    #[test]
    fn a_case_whose_answer_is_not_among_its_areas_is_refused_with_its_line() {
        let text = "venue,areas,clue,expected\nhouse,kitchen|bedroom,a cook,kitchen\nhouse,kitchen,a sleeper,bedroom\n";
        let err = parse_cases(text).unwrap_err();
        assert_eq!(err.0, 3);
        assert!(err.1.contains("bedroom"), "{}", err.1);
        assert!(parse_cases("venue,clue,expected\n").unwrap_err().1.contains("areas"));
    }
}
