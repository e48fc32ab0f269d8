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

/// The simulated operator: knows where everyone in the scenario stands.
#[derive(Debug, Clone)]
pub struct SimOperator {
    /// (id, position, appearance) of every scenario person.
    people: Vec<(String, (f64, f64), String)>,
    /// The person being looked for; when `None`, any scenario target whose appearance text is
    /// the question's.
    target: Option<String>,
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
        Self { people, target }
    }

    pub fn answer(&self, q: &OperatorQuestion) -> OperatorAnswer {
        let is_target = q.candidate_pose.is_some_and(|c| {
            let nearest = self
                .people
                .iter()
                .map(|(id, p, a)| (id, a, (p.0 - c.x).hypot(p.1 - c.y)))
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
        use std::io::{BufRead, Write};
        let evidence: Vec<String> =
            q.evidence.iter().map(|e| format!("{} {} ({:.2})", e.attribute, e.measured, e.score)).collect();
        let at = q.candidate_pose.map(|p| format!(" at ({:.1}, {:.1})", p.x, p.y)).unwrap_or_default();
        let mut out = std::io::stdout().lock();
        let _ = writeln!(
            out,
            "\nIs this the person \"{}\"?{at} score {:.2}; {}",
            q.appearance,
            q.score,
            evidence.join(", ")
        );
        let _ = write!(out, "[y/n] ");
        let _ = out.flush();
        let mut line = String::new();
        std::io::stdin().lock().read_line(&mut line).ok()?;
        let is_target = match line.trim().to_lowercase().as_str() {
            "y" | "yes" => true,
            "n" | "no" => false,
            _ => return None,
        };
        Some(OperatorAnswer { question_id: q.question_id.clone(), is_target, operator: "cli".into() })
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
