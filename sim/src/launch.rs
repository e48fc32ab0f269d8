//! Services in one process on one Zenoh session (a launch file, in ROS terms): `socrates run`,
//! `socrates tour` and the cross-service tests start the system the same way, and stop it the
//! same way: cancel every service, wait for each, report the first that failed.

use std::future::Future;
use std::sync::Arc;

use socrates_perception::PerceptionBackend;
use socrates_proto::{Keys, Service};
use socrates_robot::RobotConfig;
use socrates_runtime::CancellationToken;
use socrates_search::operator::Answerer;
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use tokio::task::JoinHandle;

/// A service of a [`Launch`] that failed or panicked.
#[derive(Debug, thiserror::Error)]
#[error("the {service} service {what}")]
pub struct LaunchError {
    pub service: Service,
    pub what: String,
}

/// The services started so far, and the token that stops them.
#[derive(Debug)]
pub struct Launch {
    session: zenoh::Session,
    keys: Keys,
    stop: CancellationToken,
    tasks: Vec<(Service, JoinHandle<Result<(), String>>)>,
}

impl Launch {
    /// Services on `session` for robot `keys`; none runs yet.
    pub fn new(session: zenoh::Session, keys: Keys) -> Self {
        Self { session, keys, stop: CancellationToken::new(), tasks: Vec::new() }
    }

    /// Runs `service` from `run(session, keys, stop)`; any service function fits.
    pub fn spawn<F, Fut, E>(&mut self, service: Service, run: F) -> &mut Self
    where
        F: FnOnce(zenoh::Session, Keys, CancellationToken) -> Fut,
        Fut: Future<Output = Result<(), E>> + Send + 'static,
        E: std::fmt::Display,
    {
        let fut = run(self.session.clone(), self.keys.clone(), self.stop.clone());
        let task = tokio::spawn(async move { fut.await.map_err(|e| e.to_string()) });
        self.tasks.push((service, task));
        self
    }

    /// The robot service on the simulator.
    pub fn robot<B: socrates_robot::RobotBackend>(&mut self, backend: B, config: RobotConfig) -> &mut Self {
        self.spawn(Service::Robot, move |s, k, stop| socrates_robot::run(s, k, backend, config, stop))
    }

    /// The perception service on `backend`.
    pub fn perception(&mut self, backend: Arc<dyn PerceptionBackend>) -> &mut Self {
        self.spawn(Service::Perception, move |s, k, stop| socrates_perception::service::run(s, k, backend, stop))
    }

    /// The search service.
    pub fn search(&mut self, config: SearchServiceConfig, priors: PriorEngine) -> &mut Self {
        self.spawn(Service::Search, move |s, k, stop| socrates_search::service::run(s, k, config, priors, stop))
    }

    /// An operator that answers with `answerer`.
    pub fn operator(&mut self, answerer: Arc<dyn Answerer>) -> &mut Self {
        self.spawn(Service::Operator, move |s, k, stop| socrates_search::operator::serve(s, k, answerer, stop))
    }

    /// Stops every service and waits for each; the first failure (an error or a panic) is
    /// the result, after all have ended.
    pub async fn shutdown(self) -> Result<(), LaunchError> {
        self.stop.cancel();
        let mut first = None;
        for (service, task) in self.tasks {
            let failed = match task.await {
                Ok(Ok(())) => None,
                Ok(Err(e)) => Some(format!("failed: {e}")),
                Err(e) => Some(format!("panicked: {e}")),
            };
            if let (Some(what), None) = (failed, &first) {
                first = Some(LaunchError { service, what });
            }
        }
        first.map_or(Ok(()), Err)
    }
}
