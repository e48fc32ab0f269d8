//! Appearance evaluation on a labelled case file (`image,appearance,expected`), as
//! `socrates appearance-eval` runs it.

use std::path::{Path, PathBuf};

use serde::Serialize;
use socrates_proto::AppearanceAnswer;

/// One labelled question.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Case {
    pub image: PathBuf,
    pub appearance: String,
    pub expected: bool,
}

/// Why a case file could not be read (the same error as the clue-case files').
pub use socrates_map::venue::CasesError;

/// Reads a case file; images are relative to its folder. Appearance texts may be quoted.
pub fn read_cases(path: &Path) -> Result<Vec<Case>, CasesError> {
    let text = std::fs::read_to_string(path).map_err(|source| CasesError::Io { path: path.to_owned(), source })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| l.trim().to_lowercase()).unwrap_or_default();
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let idx = |name: &str| {
        cols.iter().position(|c| *c == name).ok_or_else(|| CasesError::Format {
            path: path.to_owned(),
            line: 1,
            message: format!("no {name:?} column (want image,appearance,expected)"),
        })
    };
    let (ci, ca, ce) = (idx("image")?, idx("appearance")?, idx("expected")?);
    let mut cases = Vec::new();
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields = socrates_map::venue::split_csv(line);
        let get = |i: usize| fields.get(i).map(|s| s.trim().to_owned());
        let bad = |message: String| CasesError::Format { path: path.to_owned(), line: n + 1, message };
        let image = get(ci).ok_or_else(|| bad("missing image".into()))?;
        let appearance = get(ca).ok_or_else(|| bad("missing appearance".into()))?;
        let expected = match get(ce).as_deref() {
            Some("yes") => true,
            Some("no") => false,
            other => return Err(bad(format!("expected must be yes or no, got {other:?}"))),
        };
        cases.push(Case { image: dir.join(image), appearance, expected });
    }
    Ok(cases)
}

/// The outcome of one case.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    pub image: String,
    pub appearance: String,
    pub expected: bool,
    pub predicted: bool,
    pub score: f32,
    /// The attribute the false description changed (`upper_colour`, `hair_colour`, `hat`), when
    /// the case is a false one and it can be told from the true description of the same image.
    pub error_attribute: Option<String>,
    pub evidence: String,
    pub error: Option<String>,
}

/// Summary metrics (`--json` prints this).
#[derive(Debug, Clone, Serialize, Default)]
pub struct Report {
    pub cases: usize,
    pub tp: usize,
    pub fp: usize,
    pub tn: usize,
    #[serde(rename = "fn")]
    pub fn_: usize,
    pub accuracy: f64,
    pub balanced_accuracy: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    /// Per changed attribute of the false cases: (cases, wrongly accepted).
    pub false_cases_by_attribute: Vec<(String, usize, usize)>,
    /// Cases that could not be judged (no person found, unreadable image): counted as "no".
    pub failures: usize,
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Computes the metrics.
pub fn report(results: &[CaseResult]) -> Report {
    let mut r = Report { cases: results.len(), ..Default::default() };
    for c in results {
        match (c.expected, c.predicted) {
            (true, true) => r.tp += 1,
            (false, true) => r.fp += 1,
            (false, false) => r.tn += 1,
            (true, false) => r.fn_ += 1,
        }
        r.failures += usize::from(c.error.is_some());
    }
    r.accuracy = ratio(r.tp + r.tn, r.cases);
    r.recall = ratio(r.tp, r.tp + r.fn_);
    let specificity = ratio(r.tn, r.tn + r.fp);
    r.balanced_accuracy = (r.recall + specificity) / 2.0;
    r.precision = ratio(r.tp, r.tp + r.fp);
    r.f1 = if r.precision + r.recall > 0.0 { 2.0 * r.precision * r.recall / (r.precision + r.recall) } else { 0.0 };
    let mut by: Vec<(String, usize, usize)> = Vec::new();
    for c in results.iter().filter(|c| !c.expected) {
        let a = c.error_attribute.clone().unwrap_or_else(|| "other".into());
        match by.iter_mut().find(|(n, _, _)| *n == a) {
            Some(e) => {
                e.1 += 1;
                e.2 += usize::from(c.predicted);
            }
            None => by.push((a, 1, usize::from(c.predicted))),
        }
    }
    by.sort();
    r.false_cases_by_attribute = by;
    r
}

/// Which attribute a false description changed relative to the image's true one.
pub fn changed_attribute(false_text: &str, true_text: Option<&str>) -> Option<String> {
    let f = crate::text::parse(false_text).ok()?;
    let t = true_text.and_then(|t| crate::text::parse(t).ok());
    if f.hat == Some(true) && t.as_ref().is_none_or(|t| t.hat != Some(true)) {
        return Some("hat".into());
    }
    let t = t?;
    if f.upper_colour != t.upper_colour {
        return Some("upper_colour".into());
    }
    if f.hair_colour != t.hair_colour {
        return Some("hair_colour".into());
    }
    if f.pattern != t.pattern {
        return Some("pattern".into());
    }
    None
}

/// One line of evidence for the per-case CSV.
pub fn evidence_line(a: &AppearanceAnswer) -> String {
    a.evidence
        .iter()
        .filter(|e| e.verifiable)
        .map(|e| format!("{}: wanted {} measured {} -> {:.2}", e.attribute, e.wanted, e.measured, e.score))
        .collect::<Vec<_>>()
        .join("; ")
}

/// Runs every case through the offline backend, measuring each image once, calling `progress`
/// after each image.
pub fn run_offline(
    cases: &[Case],
    backend: &crate::offline::OfflineBackend,
    mut progress: impl FnMut(usize),
) -> Vec<CaseResult> {
    use std::collections::HashMap;
    let mut by_image: Vec<(PathBuf, Vec<&Case>)> = Vec::new();
    for c in cases {
        match by_image.iter_mut().find(|(p, _)| *p == c.image) {
            Some((_, v)) => v.push(c),
            None => by_image.push((c.image.clone(), vec![c])),
        }
    }
    let true_text: HashMap<&Path, &str> =
        cases.iter().filter(|c| c.expected).map(|c| (c.image.as_path(), c.appearance.as_str())).collect();
    let mut results = Vec::new();
    for (i, (path, group)) in by_image.iter().enumerate() {
        let measured = std::fs::read(path)
            .map_err(|e| e.to_string())
            .and_then(|b| crate::image_io::decode_file_bytes(&b).map_err(|e| e.message))
            .and_then(|img| match backend.main_person(&img, None) {
                Ok(Some(p)) => Ok(backend.measure(&img, &p)),
                Ok(None) => Err("no person detected".to_owned()),
                Err(e) => Err(e.to_string()),
            });
        for c in group {
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let error_attribute = if c.expected {
                None
            } else {
                changed_attribute(&c.appearance, true_text.get(path.as_path()).copied())
            };
            let base = CaseResult {
                image: name,
                appearance: c.appearance.clone(),
                expected: c.expected,
                predicted: false,
                score: 0.0,
                error_attribute,
                evidence: String::new(),
                error: None,
            };
            let r = match (&measured, crate::text::parse(&c.appearance)) {
                (Ok(m), Ok(constraints)) => {
                    let a = crate::appearance::judge(&constraints, m);
                    CaseResult { predicted: a.matches, score: a.score, evidence: evidence_line(&a), ..base }
                }
                (Err(e), _) => CaseResult { error: Some(e.clone()), ..base },
                (_, Err(e)) => CaseResult { error: Some(e.to_string()), ..base },
            };
            results.push(r);
        }
        progress(i + 1);
    }
    results
}

/// Number of distinct images in `cases`.
pub fn image_count(cases: &[Case]) -> usize {
    let mut seen: Vec<&Path> = cases.iter().map(|c| c.image.as_path()).collect();
    seen.sort();
    seen.dedup();
    seen.len()
}
