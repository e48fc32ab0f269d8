//! The HTTP server loop: hyper's HTTP/1 connections with the limits a console on a network
//! needs, which `axum::serve` does not set. A client that sends its headers slowly is cut off
//! after [`HttpLimits::header_timeout`]; a request whose body or handling takes longer than
//! [`HttpLimits::request_timeout`] is answered 408; at most
//! [`HttpLimits::max_connections`] connections are open at once (more are closed on accept,
//! and logged with a running count). Each request carries its peer's address ([`axum::extract::ConnectInfo`]).

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ConnectInfo;
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;

/// Connection limits.
#[derive(Debug, Clone, Copy)]
pub struct HttpLimits {
    /// From a connection's first byte (or the end of its last response) to the end of a
    /// request's headers.
    pub header_timeout: Duration,
    /// From a request's headers to its response's headers (body reading included).
    pub request_timeout: Duration,
    pub max_connections: usize,
}

impl Default for HttpLimits {
    fn default() -> Self {
        Self { header_timeout: Duration::from_secs(10), request_timeout: Duration::from_secs(30), max_connections: 512 }
    }
}

/// Serves `router` on `listener` until `shutdown`; open connections then get 2 s to finish.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: HttpLimits,
    shutdown: CancellationToken,
) -> std::io::Result<()> {
    let router = router.layer(axum::middleware::from_fn(move |req, next: axum::middleware::Next| async move {
        match tokio::time::timeout(limits.request_timeout, next.run(req)).await {
            Ok(res) => res,
            Err(_) => {
                let body = serde_json::json!({ "error": "the request took too long (its body, or its answer)" });
                axum::response::IntoResponse::into_response((axum::http::StatusCode::REQUEST_TIMEOUT, axum::Json(body)))
            }
        }
    }));
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let mut connections = tokio::task::JoinSet::new();
    let mut refused: u64 = 0;
    loop {
        let (stream, peer) = tokio::select! {
            _ = shutdown.cancelled() => break,
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                // Out of file descriptors and the like: wait a little rather than spin.
                Err(e) => {
                    tracing::warn!("accepting a console connection: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
        };
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            refused += 1;
            tracing::warn!(%peer, refused, "console connection refused: {} open", limits.max_connections);
            drop(stream);
            continue;
        };
        let router = router.clone();
        let stop = shutdown.clone();
        connections.spawn(async move {
            let service = hyper::service::service_fn(move |mut req: hyper::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(ConnectInfo(peer));
                let mut router = router.clone();
                async move { tower_service::Service::call(&mut router, req.map(axum::body::Body::new)).await }
            });
            let conn = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(limits.header_timeout)
                .serve_connection(TokioIo::new(stream), service)
                .with_upgrades();
            tokio::pin!(conn);
            let finished = tokio::select! {
                r = conn.as_mut() => Some(r),
                _ = stop.cancelled() => None,
            };
            if finished.is_none() {
                conn.as_mut().graceful_shutdown();
                let _ = tokio::time::timeout(Duration::from_secs(2), conn.as_mut()).await;
            }
            drop(slot);
        });
        // Reap finished connections as we go.
        while connections.try_join_next().is_some() {}
    }
    while connections.join_next().await.is_some() {}
    Ok(())
}
