//! What every SOCRATES service shares.
//!
//! - [`CommonArgs`]: one set of arguments for every binary (Zenoh config file, mode,
//!   connect/listen endpoints, `--cfg KEY:VALUE`, robot name, OTLP endpoint).
//! - [`Node`]: typed publishers, subscribers, queryables and queries that apply the codec and
//!   the metadata attachment (trace context included); liveliness and health.
//! - [`telemetry`]: `tracing` set-up with optional OTLP export.
//! - [`SingleGoalServer`]: one goal (a mission, an approach) at a time, cancel by id.
//! - [`shutdown_signal`]: a cancellation token cancelled by Ctrl-C or SIGTERM.
//!
//! A service is a library function `run(session, config, shutdown)`; binaries only parse
//! arguments and call it, so tests and `socrates run` can start services in one process.

mod args;
pub mod goal;
mod node;
pub mod telemetry;

pub use args::{CommonArgs, Mode, Secret};
pub use goal::{GoalError, GoalHandle, SingleGoalServer};
pub use node::{
    AliveWatcher, HealthReporter, IncomingQuery, Latest, Node, Publisher, QueryError, Queryable, Received,
    ServiceLifecycle, Subscriber, HEALTH_PERIOD,
};
pub use socrates_proto::{Qos, Rpc, Topic};
pub use tokio_util::sync::CancellationToken;

/// Failures of the shared runtime.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// Bad configuration (unknown key, unreadable file, bad endpoint).
    #[error("configuration: {0}")]
    Config(String),
    /// Zenoh refused an operation.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A message could not be encoded (invalid values, too large).
    #[error("encode: {0}")]
    Encode(String),
    /// Something did not happen in time.
    #[error("timed out {0}")]
    Timeout(String),
    /// Tracing could not be set up.
    #[error("telemetry: {0}")]
    Telemetry(String),
}

/// Installs ring as the process's rustls crypto provider (once; later calls do nothing).
/// Every HTTP client here (reqwest for the LLM, the VLM, the OTLP exporter) is built without a
/// bundled provider: ring is the one zenoh already has, and needs no C toolchain (rustls
/// prefers aws-lc-rs for post-quantum key exchange, at the cost of a C build). Call it before
/// building a client.
pub fn install_crypto_provider() {
    // Deprecated only for lacking post-quantum suites.
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
}

/// This user's cache folder for socrates (`$XDG_CACHE_HOME/socrates`, else
/// `~/.cache/socrates`, where `deploy/fetch-models.sh` puts the models): the LLM answer cache
/// and the benchmarks' Python environment live under it. `None` without a home.
pub fn cache_dir() -> Option<std::path::PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(std::path::PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| std::path::PathBuf::from(h).join(".cache")))?;
    Some(base.join("socrates"))
}

/// A token that is cancelled on Ctrl-C or SIGTERM. Every service's `run` returns soon after
/// its token is cancelled.
pub fn shutdown_signal() -> CancellationToken {
    let token = CancellationToken::new();
    let t = token.clone();
    tokio::spawn(async move {
        #[cfg(unix)]
        let term = async {
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(mut s) => {
                    s.recv().await;
                }
                Err(_) => std::future::pending::<()>().await,
            }
        };
        #[cfg(not(unix))]
        let term = std::future::pending::<()>();
        tokio::select! {
            _ = tokio::signal::ctrl_c() => tracing::info!("Ctrl-C: shutting down"),
            _ = term => tracing::info!("SIGTERM: shutting down"),
        }
        t.cancel();
    });
    token
}
