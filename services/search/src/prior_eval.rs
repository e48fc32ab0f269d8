//! How good a prior is, measured on clue cases (`venue,areas,clue,expected`): is the true area
//! ranked first (top-1) or among the first three (top-3), how much probability it gets, and how
//! often it gets almost none (below 0.05, where the search leaves it for last).

use std::collections::BTreeMap;

use serde::Serialize;
use socrates_map::venue::ClueCase;

use crate::prior::Calibration;

/// Below this the true area counts as "ruled out" by the prior.
pub const RULED_OUT_P: f64 = 0.05;

/// One case, answered.
#[derive(Debug, Clone)]
pub struct Answered {
    pub case: ClueCase,
    /// Probabilities (summing to 1), in the case's area order.
    pub p: Vec<f64>,
}

impl Answered {
    fn truth(&self) -> usize {
        self.case.areas.iter().position(|a| a.eq_ignore_ascii_case(&self.case.expected)).unwrap_or(0)
    }
    /// 1-based rank of the true area (ties count against it).
    pub fn rank(&self) -> usize {
        let t = self.p[self.truth()];
        1 + self.p.iter().enumerate().filter(|&(i, &v)| i != self.truth() && v >= t).count()
    }
    pub fn p_truth(&self) -> f64 {
        let total: f64 = self.p.iter().sum();
        if total > 0.0 {
            self.p[self.truth()] / total
        } else {
            0.0
        }
    }
}

/// The numbers over a set of cases.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub cases: usize,
    pub top1: f64,
    pub top3: f64,
    /// Mean probability of the true area (prior normalised to sum 1).
    pub mean_p_truth: f64,
    /// Mean natural log of it: the proper score the calibration is chosen on.
    pub mean_log_p_truth: f64,
    /// Cases whose true area got less than [`RULED_OUT_P`].
    pub truth_below_0_05: usize,
}

/// Overall, per venue and per clue kind.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    #[serde(flatten)]
    pub overall: Summary,
    pub by_venue: BTreeMap<String, Summary>,
    pub by_kind: BTreeMap<String, Summary>,
}

pub fn summarise(answered: &[Answered]) -> Summary {
    let n = answered.len();
    let mean = |f: &dyn Fn(&Answered) -> f64| if n == 0 { 0.0 } else { answered.iter().map(f).sum::<f64>() / n as f64 };
    Summary {
        cases: n,
        top1: mean(&|a| f64::from(u8::from(a.rank() == 1))),
        top3: mean(&|a| f64::from(u8::from(a.rank() <= 3))),
        mean_p_truth: mean(&|a| a.p_truth()),
        mean_log_p_truth: mean(&|a| a.p_truth().max(1e-12).ln()),
        truth_below_0_05: answered.iter().filter(|a| a.p_truth() < RULED_OUT_P).count(),
    }
}

pub fn report(answered: &[Answered]) -> Report {
    let group = |key: &dyn Fn(&Answered) -> String| {
        let mut m: BTreeMap<String, Vec<Answered>> = BTreeMap::new();
        for a in answered {
            m.entry(key(a)).or_default().push(a.clone());
        }
        m.into_iter().map(|(k, v)| (k, summarise(&v))).collect::<BTreeMap<_, _>>()
    };
    Report {
        overall: summarise(answered),
        by_venue: group(&|a| a.case.venue.clone()),
        by_kind: group(&|a| if a.case.kind.is_empty() { "-".into() } else { a.case.kind.clone() }),
    }
}

/// A Markdown table of a report.
pub fn table(r: &Report) -> String {
    let row = |name: &str, s: &Summary| {
        format!(
            "| {name} | {} | {:.3} | {:.3} | {:.3} | {:.2} | {} |\n",
            s.cases, s.top1, s.top3, s.mean_p_truth, s.mean_log_p_truth, s.truth_below_0_05
        )
    };
    let mut out = String::from("| set | cases | top-1 | top-3 | mean p(truth) | mean ln p(truth) | truth < 0.05 |\n");
    out += "|---|---|---|---|---|---|---|\n";
    out += &row("all", &r.overall);
    for (k, s) in &r.by_kind {
        out += &row(&format!("kind: {k}"), s);
    }
    for (k, s) in &r.by_venue {
        out += &row(&format!("venue: {k}"), s);
    }
    out
}

/// Calibrations tried by `prior-eval --calibrate`: sharpness × uniform mix.
pub fn calibration_grid() -> Vec<Calibration> {
    let mut out = Vec::new();
    for sharpness in [0.5, 1.0, 1.5, 2.0, 3.0, 4.0] {
        for uniform_mix in [0.02, 0.05, 0.1, 0.2, 0.3, 0.4] {
            out.push(Calibration { sharpness, uniform_mix });
        }
    }
    out
}

/// Each calibration of `grid` applied to the raw scores of the cases, best mean log-probability
/// of the truth first.
pub fn fit_calibration(cases: &[(ClueCase, Vec<f64>)], grid: &[Calibration]) -> Vec<(Calibration, Summary)> {
    let mut out: Vec<(Calibration, Summary)> = grid
        .iter()
        .map(|c| {
            let answered: Vec<Answered> =
                cases.iter().map(|(case, s)| Answered { case: case.clone(), p: c.apply(s) }).collect();
            (*c, summarise(&answered))
        })
        .collect();
    out.sort_by(|a, b| b.1.mean_log_p_truth.total_cmp(&a.1.mean_log_p_truth));
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn case(expected: &str) -> ClueCase {
        ClueCase {
            venue: "v".into(),
            areas: vec!["a".into(), "b".into(), "c".into(), "d".into()],
            clue: "x".into(),
            expected: expected.into(),
            kind: "role".into(),
        }
    }

    #[test]
    fn ranks_ties_and_the_ruled_out_count_are_measured_against_the_truth() {
        let answered = vec![
            Answered { case: case("a"), p: vec![0.7, 0.1, 0.1, 0.1] },
            Answered { case: case("b"), p: vec![0.4, 0.3, 0.2, 0.1] },
            // A tie with another area is not a win.
            Answered { case: case("c"), p: vec![0.45, 0.0, 0.45, 0.1] },
            Answered { case: case("d"), p: vec![0.5, 0.3, 0.18, 0.02] },
        ];
        assert_eq!(answered.iter().map(Answered::rank).collect::<Vec<_>>(), [1, 2, 2, 4]);
        let s = summarise(&answered);
        assert_eq!(s.cases, 4);
        assert!((s.top1 - 0.25).abs() < 1e-12 && (s.top3 - 0.75).abs() < 1e-12, "{s:?}");
        assert!((s.mean_p_truth - (0.7 + 0.3 + 0.45 + 0.02) / 4.0).abs() < 1e-12);
        assert_eq!(s.truth_below_0_05, 1);
    }

    #[test]
    fn the_fit_prefers_the_calibration_that_gives_the_truth_more_probability() {
        // The true area always scores highest: sharper is better; flat scores then lose.
        let cases: Vec<(ClueCase, Vec<f64>)> = (0..5).map(|_| (case("a"), vec![2.0, 1.0, 1.0, 0.0])).collect();
        let fit = fit_calibration(&cases, &calibration_grid());
        let best = fit[0].0;
        assert_eq!(best.uniform_mix, 0.02);
        assert_eq!(best.sharpness, 4.0);
        assert!(fit[0].1.mean_log_p_truth > fit.last().unwrap().1.mean_log_p_truth);
    }
}
