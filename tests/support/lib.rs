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

/// A console on a loopback port and logged-in pages of it, over real HTTP.
pub mod console {
    use std::time::Duration;

    use reqwest::{header, StatusCode};
    use serde_json::{json, Value};
    use socrates_console::ConsoleConfig;
    use socrates_proto::Keys;
    use socrates_runtime::CancellationToken;

    use crate::within;

    /// The password of every test console.
    pub const PASSWORD: &str = "correct horse battery staple";

    /// An HTTP client (reqwest is built here without a default TLS provider; the URLs are plain
    /// HTTP, but the client still wants one).
    pub fn http() -> reqwest::Client {
        // The same provider the services install (deprecated only for lacking post-quantum suites).
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
        reqwest::Client::new()
    }

    pub async fn spawn_console(
        session: &zenoh::Session,
        keys: &Keys,
        hash: &str,
        stop: &CancellationToken,
    ) -> (String, tokio::task::JoinHandle<Result<(), socrates_console::ConsoleError>>) {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let mut cfg = ConsoleConfig::new(hash.to_owned(), crate::maps());
        cfg.default_map = Some("house".into());
        cfg.demos_out = std::env::temp_dir().join(format!("socrates-console-demos-{}.json", std::process::id()));
        let task = tokio::spawn(socrates_console::run(listener, session.clone(), keys.clone(), cfg, stop.clone()));
        let client = http();
        within(Duration::from_secs(10), "the console listening", async {
            while client.get(format!("{url}/healthz")).send().await.is_err() {
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        })
        .await;
        (url, task)
    }

    /// A logged-in page: its cookie and CSRF token.
    #[derive(Debug, Clone)]
    pub struct Page {
        pub url: String,
        pub cookie: String,
        pub csrf: String,
        pub http: reqwest::Client,
    }

    pub async fn login(url: &str, user: &str) -> Page {
        let http = http();
        let res = http
            .post(format!("{url}/api/login"))
            .json(&json!({ "password": PASSWORD, "user": user }))
            .send()
            .await
            .unwrap();
        assert_eq!(res.status(), StatusCode::OK);
        let set_cookie = res.headers().get(header::SET_COOKIE).unwrap().to_str().unwrap().to_owned();
        assert!(set_cookie.contains("HttpOnly") && set_cookie.contains("SameSite=Strict"), "{set_cookie}");
        let cookie = set_cookie.split(';').next().unwrap().to_owned();
        let body: Value = res.json().await.unwrap();
        Page { url: url.to_owned(), cookie, csrf: body["csrf"].as_str().unwrap().to_owned(), http }
    }

    impl Page {
        pub async fn get(&self, path: &str) -> reqwest::Response {
            self.http.get(format!("{}{path}", self.url)).header(header::COOKIE, &self.cookie).send().await.unwrap()
        }
        pub async fn post(&self, path: &str, body: Value) -> (StatusCode, Value) {
            let res = self
                .http
                .post(format!("{}{path}", self.url))
                .header(header::COOKIE, &self.cookie)
                .header("x-csrf-token", &self.csrf)
                .json(&body)
                .send()
                .await
                .unwrap();
            let status = res.status();
            (status, res.json().await.unwrap_or(Value::Null))
        }
    }
}

/// The shipped maps.
pub fn maps() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps")
}

/// A TCP link a test can cut: forwards `127.0.0.1:port` to `127.0.0.1:target`. While cut, it
/// stops moving bytes both ways and keeps the sockets open, as a partition does (the peers
/// notice only when their lease expires); healed, bytes flow again and new connections go
/// through.
#[derive(Debug)]
pub struct ChaosLink {
    pub port: u16,
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    task: tokio::task::JoinHandle<()>,
}

impl ChaosLink {
    pub async fn start(target: u16) -> Self {
        use std::sync::atomic::{AtomicBool, Ordering};
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("bind the link");
        let port = listener.local_addr().expect("link address").port();
        let cut = std::sync::Arc::new(AtomicBool::new(false));
        let flag = cut.clone();
        let task = tokio::spawn(async move {
            while let Ok((inbound, _)) = listener.accept().await {
                let Ok(outbound) = tokio::net::TcpStream::connect(("127.0.0.1", target)).await else { continue };
                let _ = (inbound.set_nodelay(true), outbound.set_nodelay(true));
                let (ri, wi) = inbound.into_split();
                let (ro, wo) = outbound.into_split();
                for (mut r, mut w) in [(ri, wo), (ro, wi)].map(|(r, w)| {
                    (
                        Box::new(r) as Box<dyn tokio::io::AsyncRead + Send + Unpin>,
                        Box::new(w) as Box<dyn tokio::io::AsyncWrite + Send + Unpin>,
                    )
                }) {
                    let flag = flag.clone();
                    tokio::spawn(async move {
                        use tokio::io::{AsyncReadExt, AsyncWriteExt};
                        let mut buf = vec![0u8; 64 * 1024];
                        loop {
                            while flag.load(Ordering::Relaxed) {
                                tokio::time::sleep(Duration::from_millis(5)).await;
                            }
                            let n = match r.read(&mut buf).await {
                                Ok(0) | Err(_) => return,
                                Ok(n) => n,
                            };
                            // Bytes read just before a cut are held until the heal, as a
                            // network holds (and retransmits) them.
                            while flag.load(Ordering::Relaxed) {
                                tokio::time::sleep(Duration::from_millis(5)).await;
                            }
                            if w.write_all(&buf[..n]).await.is_err() {
                                return;
                            }
                        }
                    });
                }
            }
        });
        Self { port, cut, task }
    }

    pub fn cut(&self) {
        self.cut.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    pub fn heal(&self) {
        self.cut.store(false, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Drop for ChaosLink {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// Zenoh settings for links that must notice a partition quickly: a 3 s lease and a reconnect
/// retry capped at 500 ms (set as one object: the keys inside cannot be set one by one).
pub fn fast_failure_detection(args: &mut CommonArgs) {
    args.cfg.push("transport/link/tx/lease:3000".into());
    args.cfg.push(r#"connect/retry:{"period_init_ms":250,"period_max_ms":500}"#.into());
}
