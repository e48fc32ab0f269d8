//! Who answers "is this the person?".
//!
//! The search asks on the operator query key ([`Keys::svc_operator`]); whoever declares that
//! queryable answers: the console (a person at a browser), `socrates operator --cli` (a person
//! at a terminal), or, for benchmarks only, [`SimOperator`], which answers from the
//! simulator's ground truth and says so in every answer (`operator: "sim"`).

use socrates_map::AnnotatedMap;
use socrates_proto::keys::Service;
use socrates_proto::{Keys, OperatorAnswer, OperatorQuestion};
use socrates_runtime::{CancellationToken, Node, RuntimeError};

/// A candidate is "the person" when the nearest scenario person to its estimated position is
/// the target and within this distance, metres.
pub const SIM_MATCH_RADIUS_M: f64 = 1.5;

/// Where everyone is now: (id, map position). The simulator's people walk, so the simulated
/// operator asks this at every question rather than reading the scenario's start poses.
pub type WhereEveryoneIs = std::sync::Arc<dyn Fn() -> Vec<(String, (f64, f64))> + Send + Sync>;

/// The simulated operator: knows where everyone in the scenario is.
#[derive(Clone)]
pub struct SimOperator {
    /// (id, position, appearance) of every scenario person, positions as in the scenario.
    people: Vec<(String, (f64, f64), String)>,
    /// The person being looked for; when `None`, any scenario target whose appearance text is
    /// the question's.
    target: Option<String>,
    /// Where they are now, when someone (the simulator) knows; else the scenario's poses.
    live: Option<WhereEveryoneIs>,
}

impl std::fmt::Debug for SimOperator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimOperator")
            .field("people", &self.people)
            .field("target", &self.target)
            .field("live", &self.live.is_some())
            .finish()
    }
}

impl SimOperator {
    pub fn new(map: &AnnotatedMap, target: Option<String>) -> Self {
        let people = map
            .scenario
            .everyone()
            .map(|p| {
                let pose = p.pose();
                (p.id.clone(), (pose.x, pose.y), p.appearance.trim().to_lowercase())
            })
            .collect();
        Self { people, target, live: None }
    }

    /// Answers from where everyone is at the time of the question (people who walk).
    pub fn live(mut self, now: WhereEveryoneIs) -> Self {
        self.live = Some(now);
        self
    }

    pub fn answer(&self, q: &OperatorQuestion) -> OperatorAnswer {
        match &self.live {
            Some(now) => self.answer_among(q, &now()),
            None => {
                let start: Vec<(String, (f64, f64))> = self.people.iter().map(|(id, p, _)| (id.clone(), *p)).collect();
                self.answer_among(q, &start)
            }
        }
    }

    /// The answer with everyone at `now` (id, map position); ids not in the scenario are
    /// nobody the operator knows.
    pub fn answer_among(&self, q: &OperatorQuestion, now: &[(String, (f64, f64))]) -> OperatorAnswer {
        let is_target = q.candidate_pose.is_some_and(|c| {
            let nearest = now
                .iter()
                .filter_map(|(id, p)| {
                    let appearance = &self.people.iter().find(|(known, ..)| known == id)?.2;
                    Some((id, appearance, (p.0 - c.x).hypot(p.1 - c.y)))
                })
                .min_by(|a, b| a.2.total_cmp(&b.2));
            match nearest {
                Some((id, appearance, d)) if d <= SIM_MATCH_RADIUS_M => match &self.target {
                    Some(t) => id == t,
                    None => !appearance.is_empty() && *appearance == q.appearance.trim().to_lowercase(),
                },
                _ => false,
            }
        });
        OperatorAnswer { question_id: q.question_id.clone(), is_target, operator: "sim".into() }
    }
}

/// Something that answers operator questions (blocking is fine: it runs off the workers).
pub trait Answerer: Send + Sync + 'static {
    fn answer(&self, q: &OperatorQuestion) -> Option<OperatorAnswer>;
}

impl Answerer for SimOperator {
    fn answer(&self, q: &OperatorQuestion) -> Option<OperatorAnswer> {
        Some(SimOperator::answer(self, q))
    }
}

/// A person at the terminal: prints the question and reads y/n from stdin.
#[derive(Debug, Default)]
pub struct TerminalOperator;

impl Answerer for TerminalOperator {
    fn answer(&self, q: &OperatorQuestion) -> Option<OperatorAnswer> {
        let is_target = ask(q, &mut std::io::stdin().lock(), &mut std::io::stdout().lock())?;
        Some(OperatorAnswer { question_id: q.question_id.clone(), is_target, operator: "cli".into() })
    }
}

/// Writes `q` to `out` and reads lines from `input` until one says yes or no; anything else
/// asks again (a typo is not an answer). `None` when the input ends first (nobody is there:
/// the search gets an error reply and asks again later).
pub fn ask(q: &OperatorQuestion, input: &mut impl std::io::BufRead, out: &mut impl std::io::Write) -> Option<bool> {
    let evidence: Vec<String> =
        q.evidence.iter().map(|e| format!("{} {} ({:.2})", e.attribute, e.measured, e.score)).collect();
    let at = q.candidate_pose.map(|p| format!(" at ({:.1}, {:.1})", p.x, p.y)).unwrap_or_default();
    // The terminal going away is not this function's failure: the read below ends the question.
    let _ =
        writeln!(out, "\nIs this the person \"{}\"?{at} score {:.2}; {}", q.appearance, q.score, evidence.join(", "));
    loop {
        let _ = write!(out, "[y/n] ");
        let _ = out.flush();
        let mut line = String::new();
        match input.read_line(&mut line) {
            Ok(0) | Err(_) => return None,
            Ok(_) => {}
        }
        match line.trim().to_lowercase().as_str() {
            "y" | "yes" => return Some(true),
            "n" | "no" => return Some(false),
            other => {
                let _ = writeln!(out, "{other:?} is not an answer: type y (it is the person) or n (it is not)");
            }
        }
    }
}

/// Answers operator questions on Zenoh until `shutdown`.
pub async fn serve(
    session: zenoh::Session,
    keys: Keys,
    answerer: std::sync::Arc<dyn Answerer>,
    shutdown: CancellationToken,
) -> Result<(), RuntimeError> {
    let node = Node::new(session, keys.clone(), Service::Operator);
    let mut q = node.queryable::<OperatorQuestion, OperatorAnswer>(keys.svc_operator(), 8).await?;
    // The search waits for an operator's token before it asks again a question nobody got.
    let _alive = node.declare_alive().await?;
    loop {
        let incoming = tokio::select! {
            _ = shutdown.cancelled() => return Ok(()),
            q = q.recv() => match q { Some(q) => q, None => return Ok(()) },
        };
        let answerer = answerer.clone();
        let question = incoming.msg.clone();
        let span = tracing::info_span!("operator_question", question = %question.question_id);
        incoming.follow(&span);
        let reply = async {
            let answer = tokio::task::spawn_blocking(move || answerer.answer(&question)).await.ok().flatten();
            match answer {
                Some(a) => incoming.reply(&a).await,
                None => incoming.reply_err("no answer").await,
            }
        };
        let r = tracing::Instrument::instrument(reply, span).await;
        if let Err(e) = r {
            tracing::warn!("answering the operator question: {e}");
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use socrates_proto::{Image, ImageEncoding, Pose2D};

    fn question() -> OperatorQuestion {
        OperatorQuestion {
            question_id: "q-1".into(),
            mission_id: "m-1".into(),
            appearance: "wearing a blue shirt with white hair".into(),
            crop: Image { encoding: ImageEncoding::Rgb8, width: 1, height: 1, data: vec![0; 3] },
            score: 0.74,
            evidence: vec![],
            candidate_pose: Some(Pose2D::new(5.0, 4.8, 0.0)),
        }
    }

    fn ask_with(typed: &str) -> (Option<bool>, String) {
        let mut out = Vec::new();
        let answer = ask(&question(), &mut typed.as_bytes(), &mut out);
        (answer, String::from_utf8(out).unwrap())
    }

    #[test]
    fn the_sim_operator_answers_from_where_people_are_now_when_it_knows() {
        let house = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../maps/house");
        let map = AnnotatedMap::load(house).unwrap();
        // The question is about someone at the mom's scenario pose (5.0, 4.8).
        let still = SimOperator::new(&map, Some("mom".into()));
        assert!(still.answer(&question()).is_target);
        // She walked to the hall and the dad stands where she stood: that is the dad.
        let walked: WhereEveryoneIs = std::sync::Arc::new(|| {
            vec![("mom".into(), (9.0, 6.0)), ("dad".into(), (5.1, 4.7)), ("stranger".into(), (5.0, 4.8))]
        });
        let live = SimOperator::new(&map, Some("mom".into())).live(walked);
        assert!(!live.answer(&question()).is_target, "ids not in the scenario are nobody");
        let mut there = question();
        there.candidate_pose = Some(Pose2D::new(9.2, 6.1, 0.0));
        assert!(live.answer(&there).is_target);
        assert!(!still.answer(&there).is_target, "by the scenario's poses nobody is there");
    }

    #[test]
    fn the_terminal_shows_the_candidate_and_takes_yes_or_no() {
        let (answer, shown) = ask_with("y\n");
        assert_eq!(answer, Some(true));
        assert!(
            shown.contains("Is this the person \"wearing a blue shirt with white hair\"? at (5.0, 4.8) score 0.74"),
            "{shown}"
        );
        assert_eq!(ask_with(" No \n").0, Some(false));
        assert_eq!(ask_with("YES\n").0, Some(true));
    }

    #[test]
    fn a_typo_asks_again_and_the_end_of_input_is_no_answer() {
        let (answer, shown) = ask_with("maybe\n\nn\n");
        assert_eq!(answer, Some(false));
        assert_eq!(shown.matches("[y/n] ").count(), 3, "{shown}");
        assert!(shown.contains("\"maybe\" is not an answer"), "{shown}");
        // Nobody typed anything before the terminal closed.
        assert_eq!(ask_with("").0, None);
        assert_eq!(ask_with("perhaps\n").0, None);
    }
}
