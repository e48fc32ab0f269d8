//! Knowledge distillation (paper section IV-D): ask an LLM how to approach, turn its words
//! into short paths around the person, and accumulate them into a reward (Algorithm 1).
//!
//! Interpretation choices (the paper leaves them open; `docs/approach.md` discusses them):
//! - Keywords are whole lower-case tokens: `straight 45 side behind curve curved front` place
//!   the path, `slow slowly` set its speed (0.15 m/s, else 0.6 m/s), `not` negates the next
//!   position keyword of the same sentence.
//! - Algorithm 1 walks the keywords from last to first starting at the person, so the path is
//!   built outward from where the approach ends. A keyword with two options (`45`, `side`,
//!   `curve`) forks the path; each branch carries half the weight.
//! - `straight` runs along the line from the person to the robot (the paper writes the robot's
//!   heading, which points the other way when the robot faces the person); `45` and `curve` go
//!   toward the robot's half (sgn x). A negated keyword subtracts its path and does not move on.
//! - The robot drives the path inward, so the heading stored is the reverse of the piece's
//!   outward direction.

use std::f64::consts::{FRAC_PI_4, PI};

use serde::{Deserialize, Serialize};

use crate::grid::StateGrid;
use crate::kdmrl::KroneckerKernel;

/// Step ℓ of the word-to-trajectory function, metres.
pub const STEP_M: f64 = 0.2;
/// Speeds Algorithm 1 writes, m/s.
pub const SLOW_SPEED: f64 = 0.15;
pub const NORMAL_SPEED: f64 = 0.6;
/// Reward smoothing kernel width k_r.
pub const SMOOTHING_SIGMA: f64 = 1.0;
/// Answers per caption (n).
pub const ANSWERS_PER_CAPTION: usize = 5;
/// Keywords kept per answer; beyond this the branching is not worth following.
const MAX_KEYWORDS: usize = 12;
const POINTS_PER_PIECE: usize = 5;

/// A position keyword of the paper's list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Word {
    Straight,
    FortyFive,
    Side,
    Behind,
    Curve,
    Front,
}

/// What f_k extracts from one answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Keywords {
    /// Position keywords in order, each with its negation flag.
    pub positions: Vec<(Word, bool)>,
    pub slow: bool,
}

/// The paper's prompt for one caption.
pub fn prompt(caption: &str, gaze: bool) -> String {
    let caption = caption.trim().trim_end_matches('.');
    let not = if gaze { "" } else { "not " };
    format!("{caption} and the robot is {not}looking at a person. What is the trajectory for the robots to gently approach a person?")
}

/// f_k: the keywords of one answer.
pub fn keywords(answer: &str) -> Keywords {
    let mut out = Keywords { positions: Vec::new(), slow: false };
    for sentence in answer.split(['.', ';', '!', '?', '\n']) {
        let mut negate = false;
        for token in sentence.split(|c: char| !c.is_ascii_alphanumeric()).filter(|t| !t.is_empty()) {
            let token = token.to_ascii_lowercase();
            let word = match token.as_str() {
                "straight" => Some(Word::Straight),
                "45" => Some(Word::FortyFive),
                "side" => Some(Word::Side),
                "behind" => Some(Word::Behind),
                "curve" | "curved" => Some(Word::Curve),
                "front" => Some(Word::Front),
                "slow" | "slowly" => {
                    out.slow = true;
                    None
                }
                "not" => {
                    negate = true;
                    None
                }
                _ => None,
            };
            if let Some(w) = word {
                out.positions.push((w, negate));
                negate = false;
            }
        }
    }
    out
}

/// f_d: the options for one keyword, each a list of offsets from the piece's start (the start
/// itself excluded). `robot` is the robot's position in the person's frame.
pub fn word_to_paths(word: Word, robot: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let l = STEP_M;
    let sgn = if robot.0 >= 0.0 { 1.0 } else { -1.0 };
    let line = |angle: f64| -> Vec<(f64, f64)> {
        (1..=POINTS_PER_PIECE)
            .map(|j| {
                let t = l * j as f64 / POINTS_PER_PIECE as f64;
                (t * angle.cos(), t * angle.sin())
            })
            .collect()
    };
    let semicircle = |side: f64| -> Vec<(f64, f64)> {
        (1..=POINTS_PER_PIECE)
            .map(|j| {
                let a = PI * j as f64 / POINTS_PER_PIECE as f64;
                (sgn * l / 2.0 * (1.0 - a.cos()), side * l / 2.0 * a.sin())
            })
            .collect()
    };
    let toward_robot = if sgn > 0.0 { 0.0 } else { PI };
    match word {
        Word::Straight => vec![line(robot.1.atan2(robot.0))],
        Word::FortyFive => vec![line(toward_robot + sgn * FRAC_PI_4), line(toward_robot - sgn * FRAC_PI_4)],
        Word::Side => vec![line(PI / 2.0), line(-PI / 2.0)],
        Word::Curve => vec![semicircle(1.0), semicircle(-1.0)],
        Word::Front => vec![line(0.0)],
        Word::Behind => vec![line(PI)],
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KdError {
    #[error("no answer had a trajectory keyword (straight, 45, side, behind, curve, front)")]
    NoKeywords,
    #[error("no answers to distil")]
    NoAnswers,
}

/// The distilled reward for one gaze value, before and after smoothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Distilled {
    /// Algorithm 1's counts, divided by the number of answers.
    pub raw: Vec<f64>,
    /// `K_r · raw`.
    pub smoothed: Vec<f64>,
    /// Answers that had at least one position keyword.
    pub used_answers: usize,
    pub keywords: Vec<Keywords>,
}

/// Adds `amount` at a continuous position, shared between the four surrounding grid cells by
/// bilinear weights (a 0.2 m piece on a 0.5 m grid would otherwise land in one cell and lose
/// its direction); heading and speed go to their nearest grid values ([θ]_d, [v]_d).
fn splat(grid: &StateGrid, reward: &mut [f64], (x, y): (f64, f64), theta: f64, v: f64, amount: f64) {
    if !grid.covers(x, y) {
        return;
    }
    let (i0, i1, wx) = grid.axes[0].bracket(x);
    let (j0, j1, wy) = grid.axes[1].bracket(y);
    let (t, s) = (grid.axes[2].nearest(theta), grid.axes[3].nearest(v));
    for (i, a) in [(i0, 1.0 - wx), (i1, wx)] {
        for (j, b) in [(j0, 1.0 - wy), (j1, wy)] {
            reward[grid.index([i, j, t, s])] += amount * a * b;
        }
    }
}

/// Algorithm 1 over `answers`, then the RBF smoothing. `robot` is the robot's position in the
/// person's frame when the advice was asked for.
pub fn distil(grid: &StateGrid, answers: &[String], robot: (f64, f64)) -> Result<Distilled, KdError> {
    if answers.is_empty() {
        return Err(KdError::NoAnswers);
    }
    let mut reward = vec![0.0; grid.len()];
    let mut used = 0;
    let mut extracted = Vec::new();
    for answer in answers {
        let k = keywords(answer);
        extracted.push(k.clone());
        if k.positions.is_empty() {
            continue;
        }
        used += 1;
        let v = if k.slow { SLOW_SPEED } else { NORMAL_SPEED };
        // Branches: (position, weight).
        let mut branches = vec![((0.0, 0.0), 1.0)];
        let n = k.positions.len();
        for &(word, negated) in k.positions[n.saturating_sub(MAX_KEYWORDS)..].iter().rev() {
            let options = word_to_paths(word, robot);
            let mut next = Vec::with_capacity(branches.len() * options.len());
            for &((bx, by), w) in &branches {
                let share = w / options.len() as f64;
                for option in &options {
                    let Some(&(ex, ey)) = option.last() else { continue };
                    // The robot drives the piece inward.
                    let theta = (-ey).atan2(-ex);
                    for &(dx, dy) in option {
                        splat(grid, &mut reward, (bx + dx, by + dy), theta, v, if negated { -share } else { share });
                    }
                    if !negated {
                        next.push(((bx + ex, by + ey), share));
                    }
                }
                if negated {
                    next.push(((bx, by), w));
                }
            }
            branches = next;
        }
    }
    if used == 0 {
        return Err(KdError::NoKeywords);
    }
    let scale = answers.len() as f64;
    reward.iter_mut().for_each(|r| *r /= scale);
    let kernel = KroneckerKernel::new(grid, SMOOTHING_SIGMA);
    let smoothed = kernel.apply_spectral(&reward, |mu| mu);
    Ok(Distilled { raw: reward, smoothed, used_answers: used, keywords: extracted })
}

/// Offline stand-in for the LLM's advice: answers in the style GPT-3 gave the paper, chosen by
/// gaze and varied by `seed`. It is a simulator of a language model, not one: the `kd` and
/// `hybrid` numbers of an offline evaluation say so.
pub fn synthetic_answers(caption: &str, gaze: bool, n: usize, seed: u64) -> Vec<String> {
    const LOOKING: [&str; 5] = [
        "The robot should approach the person slowly from the front, moving straight toward them so they can see it coming.",
        "Approach from the front in a straight line and slow down as it gets closer.",
        "Move slowly and straight toward the person from the front. Do not come from behind.",
        "Since the person is looking at the robot, approach from the front, slowly, and stop at a comfortable distance.",
        "A gentle approach: come straight from the front at a slow speed.",
    ];
    const NOT_LOOKING: [&str; 5] = [
        "The robot should not approach from behind; it should take a curved path to the side of the person and approach slowly.",
        "Approach slowly from the side so the person notices the robot, not from behind.",
        "The robot should curve around to the person's side and then approach slowly.",
        "Since the person is not looking, do not come from behind. Move in a curve to their side and slowly approach from the side.",
        "Take a curved trajectory to the side of the person, moving slowly.",
    ];
    let pool = if gaze { &LOOKING } else { &NOT_LOOKING };
    let sitting = caption.to_ascii_lowercase().contains("sitting");
    (0..n)
        .map(|i| {
            let mut answer = pool[(seed as usize + i) % pool.len()].to_owned();
            if sitting && i % 2 == 0 {
                answer.push_str(" The person is sitting, so keep the speed slow.");
            }
            answer
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::grid::State;

    #[test]
    fn the_prompt_follows_the_paper() {
        assert_eq!(
            prompt("a person sitting at a desk.", false),
            "a person sitting at a desk and the robot is not looking at a person. What is the trajectory for the robots to gently approach a person?"
        );
        assert!(prompt("a man", true).contains("the robot is looking at a person"));
    }

    #[test]
    fn keywords_negation_and_speed_are_extracted_in_order() {
        let k = keywords("Do not approach from behind; take a curved path to the side, slowly. 45-degree is fine.");
        assert_eq!(
            k.positions,
            vec![(Word::Behind, true), (Word::Curve, false), (Word::Side, false), (Word::FortyFive, false)]
        );
        assert!(k.slow);
        let k = keywords("Not now. Go to the front!");
        assert_eq!(k.positions, vec![(Word::Front, false)], "not ends with its sentence");
        assert!(!k.slow);
        assert!(keywords("Bananas are yellow.").positions.is_empty());
        assert!(keywords("").positions.is_empty());
    }

    #[test]
    fn the_word_paths_have_the_step_length_and_directions() {
        for word in [Word::Straight, Word::FortyFive, Word::Side, Word::Behind, Word::Curve, Word::Front] {
            for path in word_to_paths(word, (3.0, 1.0)) {
                let end = path.last().unwrap();
                assert!((end.0.hypot(end.1) - STEP_M).abs() < 1e-9, "{word:?} ends {end:?}");
            }
        }
        let front = word_to_paths(Word::Front, (3.0, 0.0));
        assert!(front[0].last().unwrap().0 > 0.19);
        let straight = word_to_paths(Word::Straight, (0.0, -4.0));
        assert!(straight[0].last().unwrap().1 < -0.19, "straight points at the robot");
        let sides: Vec<f64> = word_to_paths(Word::Side, (3.0, 0.0)).iter().map(|p| p.last().unwrap().1).collect();
        assert!(sides[0] > 0.19 && sides[1] < -0.19);
    }

    #[test]
    fn front_advice_rewards_the_front_facing_the_person_and_side_advice_the_sides() {
        let grid = StateGrid::paper();
        let front = distil(&grid, &["Approach slowly from the front, straight.".to_owned()], (4.0, 0.0)).unwrap();
        let at = |r: &[f64], x: f64, y: f64, theta: f64, v: f64| r[grid.nearest(&State { x, y, theta, v })];
        let r = &front.smoothed;
        assert!(at(r, 1.0, 0.0, PI, 0.15) > at(r, -1.0, 0.0, PI, 0.15), "front beats back");
        assert!(at(r, 1.0, 0.0, PI, 0.15) > at(r, 1.0, 0.0, 0.0, 0.15), "facing the person beats facing away");
        assert!(at(r, 1.0, 0.0, PI, 0.15) > at(r, 1.0, 0.0, PI, 0.65), "slow beats fast");
        let side =
            distil(&grid, &["Do not come from behind. Approach from the side.".to_owned()], (-4.0, 0.0)).unwrap();
        let r = &side.smoothed;
        assert!(at(r, 0.0, 1.0, -PI / 2.0, 0.65) > at(r, 1.0, 0.0, PI, 0.65));
        assert!(at(r, 0.0, -1.0, PI / 2.0, 0.65) > at(r, -1.0, 0.0, 0.0, 0.65), "behind is penalised");
        assert!(at(&side.raw, -0.1, 0.0, 0.0, 0.65) < 0.0);
    }

    #[test]
    fn answers_without_keywords_are_a_typed_error() {
        let grid = StateGrid::paper();
        assert_eq!(distil(&grid, &["I cannot help with that.".to_owned()], (3.0, 0.0)), Err(KdError::NoKeywords));
        assert_eq!(distil(&grid, &[], (3.0, 0.0)), Err(KdError::NoAnswers));
        let mixed = distil(&grid, &["Hello.".to_owned(), "From the front.".to_owned()], (3.0, 0.0)).unwrap();
        assert_eq!(mixed.used_answers, 1);
    }

    #[test]
    fn synthetic_advice_carries_the_keywords_for_its_gaze() {
        for a in synthetic_answers("a person standing", true, 5, 0) {
            assert!(keywords(&a).positions.iter().any(|&(w, n)| w == Word::Front && !n), "{a}");
        }
        for a in synthetic_answers("a person sitting", false, 5, 3) {
            assert!(keywords(&a).positions.iter().any(|&(w, n)| w == Word::Side && !n), "{a}");
        }
    }
}
