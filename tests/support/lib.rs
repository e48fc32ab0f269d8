//! Helpers for the cross-service tests: real Zenoh sessions over loopback, and waits that can
//! never hang a test.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::future::Future;
use std::time::Duration;

use socrates_runtime::{CommonArgs, Mode};

/// A free TCP port on 127.0.0.1. Zenoh does not report the port it bound for `:0` through a
/// stable API, so the test asks the OS for one and hands it to Zenoh (a small race, harmless on
/// a test machine).
pub fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    listener.local_addr().expect("local addr").port()
}

/// Arguments for a peer listening on `port` (and connecting to `connect`, if given).
pub fn peer_args(listen: Option<u16>, connect: Option<u16>) -> CommonArgs {
    CommonArgs {
        mode: Some(Mode::Peer),
        listen: listen.map(|p| format!("tcp/127.0.0.1:{p}")).into_iter().collect(),
        connect: connect.map(|p| format!("tcp/127.0.0.1:{p}")).into_iter().collect(),
        robot: "test".into(),
        ..Default::default()
    }
}

/// Two peer sessions connected over loopback TCP: (listener, connector).
pub async fn session_pair() -> (zenoh::Session, zenoh::Session) {
    let port = free_port();
    let a = peer_args(Some(port), None).open_session().await.expect("open listener");
    let b = peer_args(None, Some(port)).open_session().await.expect("open connector");
    let zid_a = a.zid();
    within(Duration::from_secs(5), "sessions to connect", async {
        loop {
            if b.info().peers_zid().await.any(|z| z == zid_a) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
    (a, b)
}

/// Awaits `fut`, panicking with `what` if it takes longer than `limit`.
pub async fn within<T>(limit: Duration, what: &str, fut: impl Future<Output = T>) -> T {
    match tokio::time::timeout(limit, fut).await {
        Ok(v) => v,
        Err(_) => panic!("timed out after {limit:?} waiting for {what}"),
    }
}

/// Polls `cond` every 10 ms until it holds, up to `limit`.
pub async fn eventually(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    within(limit, what, async {
        while !cond() {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
}

/// Installs tracing once for a test binary (later calls are no-ops).
pub fn init_tracing() {
    static ONCE: std::sync::OnceLock<Option<socrates_runtime::telemetry::TelemetryGuard>> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| socrates_runtime::telemetry::init_tracing("socrates-tests", None).ok());
}
