//! A single-goal action server: at most one goal (a mission, an approach) runs at a time; it
//! can be cancelled by id, and it frees the server the moment it says it has ended, before its
//! task has wound down, so a client that saw the end may start the next goal at once.
//!
//! The wire stays each service's own (a queryable of commands); this is the bookkeeping both
//! the search and the approach service need: "busy with X", "no goal X running", cancel, and
//! waiting for the last goal at shutdown.

use std::future::Future;

use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

/// Why a goal command was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GoalError {
    /// Another goal runs: it must end or be cancelled first.
    #[error("busy with {0}: cancel it first")]
    Busy(String),
    /// No goal of that id runs (it ended, or never started).
    #[error("no goal {0} is running")]
    NotRunning(String),
}

/// What a goal's task holds: its cancel signal, and the means to say it has ended.
#[derive(Debug, Clone)]
pub struct GoalHandle {
    cancel: CancellationToken,
    ended: CancellationToken,
}

impl GoalHandle {
    /// Cancelled when the goal is cancelled or the server shuts down.
    pub fn cancel_token(&self) -> &CancellationToken {
        &self.cancel
    }

    /// Frees the server for the next goal (call it just before the final reply or status goes
    /// out). Dropping the task's future has the same effect once the task is finished.
    pub fn end(&self) {
        self.ended.cancel();
    }

    /// The token [`GoalHandle::end`] cancels, for code deep inside the goal that says when it
    /// ends (the search's platform, just before its final status).
    pub fn ended_token(&self) -> CancellationToken {
        self.ended.clone()
    }
}

/// The running goal: its id, and what the service keeps to steer it (`C`: a person-pose
/// channel, a pause switch).
#[derive(Debug)]
pub struct ActiveGoal<C> {
    pub id: String,
    pub control: C,
    handle: GoalHandle,
    task: JoinHandle<()>,
}

impl<C> ActiveGoal<C> {
    fn is_over(&self) -> bool {
        self.task.is_finished() || self.handle.ended.is_cancelled()
    }
}

/// At most one goal at a time.
#[derive(Debug)]
pub struct SingleGoalServer<C> {
    active: Option<ActiveGoal<C>>,
}

impl<C> Default for SingleGoalServer<C> {
    fn default() -> Self {
        Self { active: None }
    }
}

impl<C> SingleGoalServer<C> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets a goal that has ended.
    fn refresh(&mut self) {
        if self.active.as_ref().is_some_and(ActiveGoal::is_over) {
            self.active = None;
        }
    }

    /// The id of the goal that runs, if one does.
    pub fn running(&mut self) -> Option<&str> {
        self.refresh();
        self.active.as_ref().map(|g| g.id.as_str())
    }

    /// `Err(Busy)` when a goal runs: check before doing a start's expensive preparation.
    pub fn check_free(&mut self) -> Result<(), GoalError> {
        match self.running() {
            Some(id) => Err(GoalError::Busy(id.to_owned())),
            None => Ok(()),
        }
    }

    /// Starts goal `id`: `task` gets its [`GoalHandle`] and runs on its own tokio task, in the
    /// current span. Refused while another goal runs.
    pub fn start<F, Fut>(&mut self, id: impl Into<String>, control: C, task: F) -> Result<(), GoalError>
    where
        F: FnOnce(GoalHandle) -> Fut,
        Fut: Future<Output = ()> + Send + 'static,
    {
        self.check_free()?;
        let handle = GoalHandle { cancel: CancellationToken::new(), ended: CancellationToken::new() };
        let task = tokio::spawn(tracing::Instrument::in_current_span(task(handle.clone())));
        self.active = Some(ActiveGoal { id: id.into(), control, handle, task });
        Ok(())
    }

    /// The running goal called `id`.
    pub fn get(&mut self, id: &str) -> Result<&ActiveGoal<C>, GoalError> {
        self.refresh();
        self.active.as_ref().filter(|g| g.id == id).ok_or_else(|| GoalError::NotRunning(id.to_owned()))
    }

    /// Cancels the running goal called `id` (its task ends it and replies as it sees fit).
    pub fn cancel(&mut self, id: &str) -> Result<(), GoalError> {
        self.get(id)?.handle.cancel.cancel();
        Ok(())
    }

    /// Cancels whatever runs and waits for its task to finish.
    pub async fn shutdown(mut self) {
        if let Some(g) = self.active.take() {
            g.handle.cancel.cancel();
            let _ = g.task.await;
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Duration;

    #[tokio::test]
    async fn one_goal_at_a_time_cancel_by_id_and_free_once_ended() {
        let mut server = SingleGoalServer::<u32>::new();
        let (ended_tx, ended_rx) = tokio::sync::oneshot::channel::<()>();
        let saw_cancel = Arc::new(AtomicBool::new(false));
        let saw = saw_cancel.clone();
        server
            .start("m1", 7, move |h| async move {
                h.cancel_token().cancelled().await;
                saw.store(true, Ordering::SeqCst);
                // Ended, but the task still winds down for a while.
                h.end();
                let _ = ended_tx.send(());
                tokio::time::sleep(Duration::from_secs(30)).await;
            })
            .unwrap();
        assert_eq!(server.running(), Some("m1"));
        assert_eq!(server.get("m1").unwrap().control, 7);
        assert_eq!(server.start("m2", 0, |_| async {}), Err(GoalError::Busy("m1".into())));
        assert_eq!(server.cancel("other"), Err(GoalError::NotRunning("other".into())));
        assert!(!saw_cancel.load(Ordering::SeqCst));

        server.cancel("m1").unwrap();
        ended_rx.await.unwrap();
        assert!(saw_cancel.load(Ordering::SeqCst));
        // Free at once, although the first task has not finished.
        assert_eq!(server.running(), None);
        assert_eq!(server.get("m1").map(|g| g.id.clone()), Err(GoalError::NotRunning("m1".into())));
        server.start("m2", 1, |_| async {}).unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
        // A task that returned frees the server too, without calling `end`.
        assert_eq!(server.running(), None);
        assert_eq!(GoalError::Busy("mission m1".into()).to_string(), "busy with mission m1: cancel it first");
    }

    #[tokio::test]
    async fn shutdown_cancels_the_running_goal_and_waits_for_it() {
        let mut server = SingleGoalServer::<()>::new();
        let finished = Arc::new(AtomicBool::new(false));
        let f = finished.clone();
        server
            .start("m1", (), move |h| async move {
                h.cancel_token().cancelled().await;
                tokio::time::sleep(Duration::from_millis(50)).await;
                f.store(true, Ordering::SeqCst);
            })
            .unwrap();
        server.shutdown().await;
        assert!(finished.load(Ordering::SeqCst), "shutdown returned before the goal's task finished");
    }
}
