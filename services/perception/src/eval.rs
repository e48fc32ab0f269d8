//! Appearance evaluation on a labelled case file (`image,appearance,expected`), as
//! `socrates appearance-eval` runs it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;
use socrates_proto::AppearanceAnswer;

use crate::appearance::{JudgeParams, Measurement};
use crate::text::Constraints;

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
    /// The verifiable attribute whose evidence scored lowest (what decided a "no").
    pub weakest_attribute: Option<String>,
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

impl Report {
    /// Counts one answer in the confusion matrix.
    fn tally(&mut self, expected: bool, predicted: bool) {
        match (expected, predicted) {
            (true, true) => self.tp += 1,
            (false, true) => self.fp += 1,
            (false, false) => self.tn += 1,
            (true, false) => self.fn_ += 1,
        }
    }
}

/// Computes the metrics.
pub fn report(results: &[CaseResult]) -> Report {
    let mut r = Report { cases: results.len(), ..Default::default() };
    for c in results {
        r.tally(c.expected, c.predicted);
        r.failures += usize::from(c.error.is_some());
    }
    finish_metrics(&mut r);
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

/// A case with its image measured once: what judging and cross-validation work from.
#[derive(Debug, Clone)]
pub struct MeasuredCase {
    pub case: Case,
    /// The index of the case's image among the distinct images (cross-validation keeps an
    /// image's cases in one fold).
    pub image_index: usize,
    pub error_attribute: Option<String>,
    pub constraints: Result<Constraints, String>,
    pub measurement: Arc<Result<Measurement, String>>,
}

/// Measures every distinct image of `cases` once through the offline backend (the largest
/// person), calling `progress` after each image.
pub fn measure_cases(
    cases: &[Case],
    backend: &crate::offline::OfflineBackend,
    mut progress: impl FnMut(usize),
) -> Vec<MeasuredCase> {
    let mut by_image: Vec<(PathBuf, Vec<&Case>)> = Vec::new();
    let mut index: HashMap<&Path, usize> = HashMap::new();
    for c in cases {
        match index.get(c.image.as_path()) {
            Some(&i) => by_image[i].1.push(c),
            None => {
                index.insert(c.image.as_path(), by_image.len());
                by_image.push((c.image.clone(), vec![c]));
            }
        }
    }
    let true_text: HashMap<&Path, &str> =
        cases.iter().filter(|c| c.expected).map(|c| (c.image.as_path(), c.appearance.as_str())).collect();
    let mut out = Vec::with_capacity(cases.len());
    for (i, (path, group)) in by_image.iter().enumerate() {
        let measured = std::fs::read(path)
            .map_err(|e| e.to_string())
            .and_then(|b| crate::image_io::decode_file_bytes(&b).map_err(|e| e.message))
            .and_then(|img| match backend.main_person(&img, None) {
                Ok(Some(p)) => Ok(backend.measure(&img, &p)),
                Ok(None) => Err("no person detected".to_owned()),
                Err(e) => Err(e.to_string()),
            });
        let measurement = Arc::new(measured);
        for c in group {
            let error_attribute = if c.expected {
                None
            } else {
                changed_attribute(&c.appearance, true_text.get(path.as_path()).copied())
            };
            out.push(MeasuredCase {
                case: (*c).clone(),
                image_index: i,
                error_attribute,
                constraints: crate::text::parse(&c.appearance).map_err(|e| e.to_string()),
                measurement: Arc::clone(&measurement),
            });
        }
        progress(i + 1);
    }
    out
}

/// Judges measured cases with `params`, with each answer's evidence.
pub fn judge_cases<'a>(measured: impl IntoIterator<Item = &'a MeasuredCase>, params: &JudgeParams) -> Vec<CaseResult> {
    measured
        .into_iter()
        .map(|mc| {
            let base = CaseResult {
                image: mc.case.image.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                appearance: mc.case.appearance.clone(),
                expected: mc.case.expected,
                predicted: false,
                score: 0.0,
                error_attribute: mc.error_attribute.clone(),
                weakest_attribute: None,
                evidence: String::new(),
                error: None,
            };
            match (mc.measurement.as_ref(), &mc.constraints) {
                (Ok(m), Ok(constraints)) => {
                    let a = crate::appearance::judge_with(params, constraints, m);
                    let weakest = a
                        .evidence
                        .iter()
                        .filter(|e| e.verifiable)
                        .min_by(|x, y| x.score.total_cmp(&y.score))
                        .map(|e| e.attribute.clone());
                    CaseResult {
                        predicted: a.matches,
                        score: a.score,
                        weakest_attribute: weakest,
                        evidence: evidence_line(&a),
                        ..base
                    }
                }
                (Err(e), _) | (_, Err(e)) => CaseResult { error: Some(e.clone()), ..base },
            }
        })
        .collect()
}

/// Runs every case through the offline backend with the shipped parameters, measuring each image
/// once, calling `progress` after each image.
pub fn run_offline(
    cases: &[Case],
    backend: &crate::offline::OfflineBackend,
    progress: impl FnMut(usize),
) -> Vec<CaseResult> {
    judge_cases(&measure_cases(cases, backend, progress), &JudgeParams::HAND_SET)
}

/// The confusion counts of `params` on the cases at `idx` (no evidence: the fitting loop).
fn confusion(measured: &[MeasuredCase], idx: &[usize], params: &JudgeParams) -> Report {
    let mut r = Report { cases: idx.len(), ..Default::default() };
    for &i in idx {
        let mc = &measured[i];
        let predicted = match (mc.measurement.as_ref(), &mc.constraints) {
            (Ok(m), Ok(c)) => crate::appearance::score_with(params, c, m) >= crate::appearance::T_C,
            _ => false,
        };
        r.tally(mc.case.expected, predicted);
    }
    finish_metrics(&mut r);
    r
}

fn finish_metrics(r: &mut Report) {
    r.accuracy = ratio(r.tp + r.tn, r.cases);
    r.recall = ratio(r.tp, r.tp + r.fn_);
    let specificity = ratio(r.tn, r.tn + r.fp);
    r.balanced_accuracy = (r.recall + specificity) / 2.0;
    r.precision = ratio(r.tp, r.tp + r.fp);
    r.f1 = if r.precision + r.recall > 0.0 { 2.0 * r.precision * r.recall / (r.precision + r.recall) } else { 0.0 };
}

/// What fitting maximises: balanced accuracy, less any shortfall of precision below
/// `precision_floor` (0: balanced accuracy alone). A floor trades recall for precision: a wrong
/// "yes" sends the robot to a stranger, a wrong "no" costs a look elsewhere.
pub fn objective(r: &Report, precision_floor: f64) -> f64 {
    r.balanced_accuracy - (precision_floor - r.precision).max(0.0)
}

/// The values each parameter is tried at: a grid around the hand-set value.
fn candidates(name: &str, hand: f32) -> Vec<f32> {
    let (lo, hi, n): (f32, f32, usize) = match name {
        "colour_dominance" => (0.25, 0.75, 21),
        "colour_slope" => (4.0, 16.0, 13),
        "median_floor" => (0.3, 0.9, 13),
        "related_weight" => (0.0, 1.0, 11),
        "lower_weight" => (0.5, 1.0, 11),
        "hat_span" => (0.5, 1.2, 15),
        "stripes" => (0.15, 0.6, 10),
        // Hair boundaries are lightness or chroma: ±15 units around the hand-set value.
        n if n.ends_with("_chroma") => (hand - 4.0, hand + 6.0, 11),
        _ => (hand - 14.0, hand + 14.0, 15),
    };
    (0..n).map(|k| lo + (hi - lo) * k as f32 / (n - 1) as f32).collect()
}

/// Fits [`JudgeParams`] on the cases at `idx` by coordinate ascent on [`objective`], starting
/// from `start`: each parameter in turn takes the grid value that scores best with the others
/// held (ties go to the value nearest the current one), until a sweep changes nothing (at most
/// `sweeps`).
pub fn fit(
    measured: &[MeasuredCase],
    idx: &[usize],
    start: &JudgeParams,
    sweeps: usize,
    precision_floor: f64,
) -> JudgeParams {
    let mut p = *start;
    let hand = JudgeParams::HAND_SET;
    for _ in 0..sweeps {
        let mut changed = false;
        for name in PARAM_NAMES {
            let current = get(&p, name);
            let mut best = (objective(&confusion(measured, idx, &p), precision_floor), 0.0f32, current);
            for v in candidates(name, get(&hand, name)) {
                let mut q = p;
                set(&mut q, name, v);
                let o = objective(&confusion(measured, idx, &q), precision_floor);
                let d = (v - current).abs();
                if o > best.0 + 1e-12 || ((o - best.0).abs() <= 1e-12 && d < best.1) {
                    best = (o, d, v);
                }
            }
            if best.2 != current {
                set(&mut p, name, best.2);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    p
}

/// The fitted parameters, by name (the order fitting visits them).
pub const PARAM_NAMES: [&str; 16] = [
    "colour_dominance",
    "colour_slope",
    "median_floor",
    "related_weight",
    "lower_weight",
    "hair_black_l",
    "hair_brown_l",
    "hair_sunlit_brown_l",
    "hair_brown_chroma",
    "hair_blonde_l",
    "hair_blonde_chroma",
    "hair_gray_l",
    "hair_grey_chroma",
    "hair_white_l",
    "hat_span",
    "stripes",
];

fn field<'a>(p: &'a mut JudgeParams, name: &str) -> Option<&'a mut f32> {
    Some(match name {
        "colour_dominance" => &mut p.colour_dominance,
        "colour_slope" => &mut p.colour_slope,
        "median_floor" => &mut p.median_floor,
        "related_weight" => &mut p.related_weight,
        "lower_weight" => &mut p.lower_weight,
        "hair_black_l" => &mut p.hair_black_l,
        "hair_brown_l" => &mut p.hair_brown_l,
        "hair_sunlit_brown_l" => &mut p.hair_sunlit_brown_l,
        "hair_brown_chroma" => &mut p.hair_brown_chroma,
        "hair_blonde_l" => &mut p.hair_blonde_l,
        "hair_blonde_chroma" => &mut p.hair_blonde_chroma,
        "hair_gray_l" => &mut p.hair_gray_l,
        "hair_grey_chroma" => &mut p.hair_grey_chroma,
        "hair_white_l" => &mut p.hair_white_l,
        "hat_span" => &mut p.hat_span,
        "stripes" => &mut p.stripes,
        _ => return None,
    })
}

fn get(p: &JudgeParams, name: &str) -> f32 {
    let mut q = *p;
    field(&mut q, name).map_or(f32::NAN, |v| *v)
}

fn set(p: &mut JudgeParams, name: &str, value: f32) {
    if let Some(v) = field(p, name) {
        *v = value;
    }
}

/// One fold of a cross-validation.
#[derive(Debug, Clone, Serialize)]
pub struct Fold {
    pub images: usize,
    pub params: JudgeParams,
    /// The fitted parameters on the cases they were fitted on.
    pub train: Report,
    /// ... and on the fold held out.
    pub test: Report,
}

/// A k-fold cross-validation of [`fit`].
#[derive(Debug, Clone, Serialize)]
pub struct CrossValidation {
    /// The objective's precision floor.
    pub precision_floor: f64,
    pub folds: Vec<Fold>,
    /// Every case judged by the parameters fitted without its fold: the number to quote.
    pub held_out: Report,
    /// Those answers, with their evidence, in case order.
    #[serde(skip)]
    pub held_out_cases: Vec<CaseResult>,
    /// The hand-set (shipped) parameters on every case, for comparison: in-sample on the photos
    /// they were set on.
    pub hand_set: Report,
    /// The parameters fitted on every case (what to ship).
    pub fitted_on_all: JudgeParams,
    pub fitted_on_all_in_sample: Report,
}

/// The fold of each case: images (with all their cases) dealt into `k` folds in an order
/// shuffled by `seed`.
pub fn fold_of_cases(measured: &[MeasuredCase], k: usize, seed: u64) -> Vec<usize> {
    let images = measured.iter().map(|m| m.image_index + 1).max().unwrap_or(0);
    // A splitmix64 key per image: a fixed, seedable shuffle with no dependency.
    let key = |i: usize| {
        let mut z = seed.wrapping_add((i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut order: Vec<usize> = (0..images).collect();
    order.sort_by_key(|&i| key(i));
    let mut fold_of_image = vec![0usize; images];
    for (rank, &i) in order.iter().enumerate() {
        fold_of_image[i] = rank % k.max(1);
    }
    measured.iter().map(|m| fold_of_image[m.image_index]).collect()
}

/// K-fold cross-validation of [`fit`] (folds from [`fold_of_cases`]): each fold is judged by
/// parameters fitted on the others, starting from the hand-set values.
pub fn cross_validate(
    measured: &[MeasuredCase],
    k: usize,
    seed: u64,
    precision_floor: f64,
    mut progress: impl FnMut(usize),
) -> CrossValidation {
    let k = k.max(2);
    let fold_of = fold_of_cases(measured, k, seed);
    let start = JudgeParams::HAND_SET;
    let mut folds = Vec::with_capacity(k);
    let mut held_out_cases: Vec<Option<CaseResult>> = vec![None; measured.len()];
    for f in 0..k {
        let (test, train): (Vec<usize>, Vec<usize>) = (0..measured.len()).partition(|&i| fold_of[i] == f);
        let params = fit(measured, &train, &start, 4, precision_floor);
        for (&i, r) in test.iter().zip(judge_cases(test.iter().map(|&i| &measured[i]), &params)) {
            held_out_cases[i] = Some(r);
        }
        let mut images: Vec<usize> = test.iter().map(|&i| measured[i].image_index).collect();
        images.sort_unstable();
        images.dedup();
        folds.push(Fold {
            images: images.len(),
            params,
            train: confusion(measured, &train, &params),
            test: confusion(measured, &test, &params),
        });
        progress(f + 1);
    }
    let held_out_cases: Vec<CaseResult> = held_out_cases.into_iter().flatten().collect();
    let all: Vec<usize> = (0..measured.len()).collect();
    let fitted_on_all = fit(measured, &all, &start, 4, precision_floor);
    progress(k + 1);
    CrossValidation {
        precision_floor,
        folds,
        held_out: report(&held_out_cases),
        held_out_cases,
        hand_set: confusion(measured, &all, &JudgeParams::HAND_SET),
        fitted_on_all_in_sample: confusion(measured, &all, &fitted_on_all),
        fitted_on_all,
    }
}

/// Where the errors are: for each verifiable attribute, the wrongly accepted false descriptions
/// and the wrongly rejected true ones, by the colour asked for and (for false ones) the true
/// colour. Rows are `(kind, attribute, asked, truth, count)`, most frequent first; a rejected
/// true description is charged to its lowest-scoring attribute.
pub fn error_table(results: &[CaseResult], cases: &[MeasuredCase]) -> Vec<(String, String, String, String, usize)> {
    let mut truth_of: HashMap<usize, &Constraints> = HashMap::new();
    for mc in cases.iter().filter(|m| m.case.expected) {
        if let Ok(c) = &mc.constraints {
            truth_of.insert(mc.image_index, c);
        }
    }
    let mut counts: HashMap<(String, String, String, String), usize> = HashMap::new();
    for (r, mc) in results.iter().zip(cases) {
        if r.predicted == r.expected || r.error.is_some() {
            continue;
        }
        let Ok(asked) = &mc.constraints else { continue };
        let truth = truth_of.get(&mc.image_index);
        let (kind, attribute) = if r.expected {
            ("rejected true", r.weakest_attribute.clone().unwrap_or_else(|| "none".into()))
        } else {
            ("accepted false", r.error_attribute.clone().unwrap_or_else(|| "other".into()))
        };
        let value = |c: &Constraints| match attribute.as_str() {
            "upper_colour" => c.upper_colour.unwrap_or("-").to_owned(),
            "hair_colour" => c.hair_colour.unwrap_or("-").to_owned(),
            "hat" => c.hat.map_or("-", |h| if h { "hat" } else { "no hat" }).to_owned(),
            "pattern" => c.pattern.unwrap_or("plain").to_owned(),
            _ => "-".to_owned(),
        };
        let truth_value = truth.map_or("?".to_owned(), |t| value(t));
        *counts.entry((kind.to_owned(), attribute.clone(), value(asked), truth_value)).or_default() += 1;
    }
    let mut rows: Vec<_> = counts.into_iter().map(|((k, a, w, t), n)| (k, a, w, t, n)).collect();
    rows.sort_by(|a, b| b.4.cmp(&a.4).then_with(|| (&a.0, &a.1, &a.2, &a.3).cmp(&(&b.0, &b.1, &b.2, &b.3))));
    rows
}

/// Number of distinct images in `cases`.
pub fn image_count(cases: &[Case]) -> usize {
    let mut seen: Vec<&Path> = cases.iter().map(|c| c.image.as_path()).collect();
    seen.sort();
    seen.dedup();
    seen.len()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::appearance::ColourStats;
    use crate::colour::Lch;

    /// A photo whose hair sample has median lightness `l` (neutral, chroma 2), asked "black hair"
    /// (true when `black`) and "gray hair" (the other way round).
    fn hair_photo(i: usize, l: f32, black: bool) -> Vec<MeasuredCase> {
        let hair = ColourStats { median: Some(Lch { l, c: 2.0, h: 200.0 }), pixels: 500, ..Default::default() };
        let m = Arc::new(Ok(Measurement { hair, regions_from: "face", ..Default::default() }));
        [("with black hair", black), ("with gray hair", !black)]
            .into_iter()
            .map(|(text, expected)| MeasuredCase {
                case: Case { image: PathBuf::from(format!("p{i}.jpg")), appearance: text.into(), expected },
                image_index: i,
                error_attribute: (!expected).then(|| "hair_colour".to_owned()),
                constraints: crate::text::parse(text).map_err(|e| e.to_string()),
                measurement: Arc::clone(&m),
            })
            .collect()
    }

    /// Black hair that photographs up to L 45 and gray from L 50: the hand-set boundaries
    /// (black below 38, gray above 40) call the L 39-45 heads gray.
    fn hair_set(n: usize) -> Vec<MeasuredCase> {
        (0..n)
            .flat_map(|i| {
                let black = i % 2 == 0;
                let l = if black { 30.0 + (i % 16) as f32 } else { 50.0 + (i % 20) as f32 };
                hair_photo(i, l, black)
            })
            .collect()
    }

    #[test]
    fn fitting_moves_a_misplaced_boundary_and_the_held_out_folds_show_the_gain() {
        let cases = hair_set(80);
        let all: Vec<usize> = (0..cases.len()).collect();
        let hand = confusion(&cases, &all, &JudgeParams::HAND_SET);
        assert!(hand.balanced_accuracy < 0.9, "the hand-set boundary should misjudge: {hand:?}");
        let fitted = fit(&cases, &all, &JudgeParams::HAND_SET, 4, 0.0);
        // Black heads reach L 44 and gray ones start at L 51: the line must fall between.
        assert!((44.0..51.0).contains(&fitted.hair_black_l), "{fitted:?}");
        assert!(objective(&confusion(&cases, &all, &fitted), 0.0) > objective(&hand, 0.0));
        // Parameters nothing here depends on stay where they were.
        assert_eq!(fitted.hat_span, JudgeParams::HAND_SET.hat_span);
        assert_eq!(fitted.colour_dominance, JudgeParams::HAND_SET.colour_dominance);

        let cv = cross_validate(&cases, 5, 7, 0.0, |_| {});
        assert_eq!(cv.folds.len(), 5);
        assert_eq!(cv.held_out.cases, cases.len());
        assert_eq!(cv.held_out_cases.len(), cases.len());
        assert_eq!(cv.folds.iter().map(|f| f.images).sum::<usize>(), 80);
        assert!(cv.held_out.balanced_accuracy > 0.95, "{:?}", cv.held_out);
        assert!((cv.hand_set.balanced_accuracy - hand.balanced_accuracy).abs() < 1e-12);
        // Each held-out answer came from a fold that did not see its photo.
        for (r, mc) in cv.held_out_cases.iter().zip(&cases) {
            assert_eq!(r.appearance, mc.case.appearance);
        }
    }

    #[test]
    fn folds_keep_each_photo_whole_and_are_balanced_and_seeded() {
        let cases = hair_set(23);
        let folds = fold_of_cases(&cases, 5, 1);
        for pair in cases.chunks(2).zip(folds.chunks(2)) {
            assert_eq!(pair.1[0], pair.1[1], "both cases of a photo in one fold");
        }
        let mut per_fold = [0usize; 5];
        for f in folds.iter().step_by(2) {
            per_fold[*f] += 1;
        }
        assert!(per_fold.iter().all(|&n| n == 4 || n == 5), "{per_fold:?}");
        assert_eq!(folds, fold_of_cases(&cases, 5, 1));
        assert_ne!(folds, fold_of_cases(&cases, 5, 2));
    }

    #[test]
    fn errors_are_tabled_by_attribute_and_colour_pair() {
        let cases = hair_set(20);
        let results = judge_cases(&cases, &JudgeParams::HAND_SET);
        let rows = error_table(&results, &cases);
        let wrong = results.iter().filter(|r| r.predicted != r.expected).count();
        assert_eq!(rows.iter().map(|r| r.4).sum::<usize>(), wrong);
        assert!(wrong > 0);
        for (kind, attribute, asked, truth, _) in &rows {
            assert_eq!(attribute, "hair_colour");
            match kind.as_str() {
                "rejected true" => assert_eq!((asked.as_str(), truth.as_str()), ("black", "black")),
                "accepted false" => assert_eq!((asked.as_str(), truth.as_str()), ("gray", "black")),
                other => panic!("{other}"),
            }
        }
    }
}
