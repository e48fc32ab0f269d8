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
        socrates_runtime::install_crypto_provider();
        reqwest::Client::new()
    }

    pub async fn spawn_console(
        session: &zenoh::Session,
        keys: &Keys,
        hash: &str,
        stop: &CancellationToken,
    ) -> (String, tokio::task::JoinHandle<Result<(), socrates_console::ConsoleError>>) {
        spawn_console_with(session, keys, hash, stop, |_| {}).await
    }

    /// As [`spawn_console`], with `change` applied to its configuration.
    pub async fn spawn_console_with(
        session: &zenoh::Session,
        keys: &Keys,
        hash: &str,
        stop: &CancellationToken,
        change: impl FnOnce(&mut ConsoleConfig),
    ) -> (String, tokio::task::JoinHandle<Result<(), socrates_console::ConsoleError>>) {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let mut cfg = ConsoleConfig::new(hash.to_owned(), crate::maps());
        cfg.default_map = Some("house".into());
        cfg.demos_out = std::env::temp_dir().join(format!("socrates-console-demos-{}.json", std::process::id()));
        change(&mut cfg);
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

/// The house's mom as a mission: the one most tests look for.
pub fn mom_request(id: &str) -> socrates_proto::MissionRequest {
    socrates_proto::MissionRequest {
        mission_id: id.into(),
        appearance: "wearing a blue shirt with white hair".into(),
        clue: "mom and cooking for dinner".into(),
        map: "house".into(),
        search: socrates_proto::SearchMethod::Socrates,
        approach: socrates_proto::ApproachMethod::Baseline,
    }
}

/// The approach's learned reward (KDMRL) from the shipped demonstrations, as
/// `socrates approach serve` learns it.
pub fn shipped_learned_reward() -> socrates_approach::kdmrl::LearnedReward {
    let demos = socrates_approach::DemoSet::load(&maps().join("../data/approach/demonstrations.json"))
        .expect("the shipped demonstrations load");
    socrates_approach::kdmrl::learn(
        &demos,
        &socrates_approach::StateGrid::paper(),
        &socrates_approach::KdmrlParams::default(),
    )
    .expect("KDMRL learns from the shipped demonstrations")
}

/// The sim oracle without misreads: for tests about the services or the network, not
/// perception noise (a misread would send a real-time mission on a long tour of the house).
pub fn exact_oracle() -> socrates_sim::SimOracle {
    socrates_sim::SimOracle { noise: socrates_sim::OracleNoise { confusion: 0.0, ..Default::default() } }
}

/// The shipped maps.
pub fn maps() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../maps")
}

/// A TCP link a test can cut or slow: forwards `127.0.0.1:port` to `127.0.0.1:target`. While
/// cut, it stops moving bytes both ways and keeps the sockets open, as a partition does (the
/// peers notice only when their lease expires); healed, bytes flow again and new connections go
/// through. With a delay set, every chunk is held `mean ± jitter` (uniform) before it is
/// written, in order, as a slow link delivers a TCP stream.
#[derive(Debug)]
pub struct ChaosLink {
    pub port: u16,
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// (mean, jitter) in microseconds.
    delay: std::sync::Arc<std::sync::Mutex<(u64, u64)>>,
    task: tokio::task::JoinHandle<()>,
}

impl ChaosLink {
    pub async fn start(target: u16) -> Self {
        use std::sync::atomic::{AtomicBool, Ordering};
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("bind the link");
        let port = listener.local_addr().expect("link address").port();
        let cut = std::sync::Arc::new(AtomicBool::new(false));
        let delay = std::sync::Arc::new(std::sync::Mutex::new((0u64, 0u64)));
        let (flag, delay_setting) = (cut.clone(), delay.clone());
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
                    let (reader_flag, delay) = (flag.clone(), delay_setting.clone());
                    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(tokio::time::Instant, Vec<u8>)>();
                    // Reader: stamps each chunk with its delivery time (never before the previous
                    // chunk's: a stream stays in order).
                    tokio::spawn(async move {
                        use tokio::io::AsyncReadExt;
                        let mut buf = vec![0u8; 64 * 1024];
                        let mut last = tokio::time::Instant::now();
                        let mut rng = Jitter::seeded(port);
                        loop {
                            while reader_flag.load(Ordering::Relaxed) {
                                tokio::time::sleep(Duration::from_millis(5)).await;
                            }
                            let n = match r.read(&mut buf).await {
                                Ok(0) | Err(_) => return,
                                Ok(n) => n,
                            };
                            let (mean, jitter) = delay.lock().map(|d| *d).unwrap_or_default();
                            let hold = rng.around(mean, jitter);
                            let at = (tokio::time::Instant::now() + Duration::from_micros(hold)).max(last);
                            last = at;
                            if tx.send((at, buf[..n].to_vec())).is_err() {
                                return;
                            }
                        }
                    });
                    let flag = flag.clone();
                    tokio::spawn(async move {
                        use tokio::io::AsyncWriteExt;
                        while let Some((at, bytes)) = rx.recv().await {
                            tokio::time::sleep_until(at).await;
                            // Bytes read just before a cut are held until the heal, as a
                            // network holds (and retransmits) them.
                            while flag.load(Ordering::Relaxed) {
                                tokio::time::sleep(Duration::from_millis(5)).await;
                            }
                            if w.write_all(&bytes).await.is_err() {
                                return;
                            }
                        }
                    });
                }
            }
        });
        Self { port, cut, delay, task }
    }

    pub fn cut(&self) {
        self.cut.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    pub fn heal(&self) {
        self.cut.store(false, std::sync::atomic::Ordering::Relaxed);
    }

    /// Holds every chunk `mean ± jitter` (uniform) from now on, each way.
    pub fn set_delay(&self, mean: Duration, jitter: Duration) {
        if let Ok(mut d) = self.delay.lock() {
            *d = (mean.as_micros() as u64, jitter.as_micros() as u64);
        }
    }
}

impl Drop for ChaosLink {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// A small xorshift generator for link jitter (reproducible per link, no dependency).
#[derive(Debug)]
struct Jitter(u64);

impl Jitter {
    fn seeded(seed: u16) -> Self {
        Self(0x9E37_79B9_7F4A_7C15 ^ u64::from(seed))
    }

    /// Uniform in [mean - jitter, mean + jitter] (not below zero).
    fn around(&mut self, mean: u64, jitter: u64) -> u64 {
        if jitter == 0 {
            return mean;
        }
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        let offset = self.0 % (2 * jitter + 1);
        (mean + offset).saturating_sub(jitter)
    }
}

/// Random packet loss on one TCP port of the loopback interface, by an nftables rule (real
/// drops: the kernel retransmits, as on a lossy radio link). Needs root and `nft`; removed on
/// drop. The kernels here have no `netem` qdisc, so delay comes from [`ChaosLink`] instead.
#[derive(Debug)]
pub struct PacketLoss {
    table: String,
}

impl PacketLoss {
    /// Drops `percent` % of the packets to and from `port`, each way.
    pub fn on_port(port: u16, percent: u32) -> Result<Self, String> {
        let table = format!("socrates_chaos_{port}");
        let nft = |args: &[&str]| -> Result<(), String> {
            let out = std::process::Command::new("nft").args(args).output().map_err(|e| format!("nft: {e}"))?;
            if out.status.success() {
                Ok(())
            } else {
                Err(format!("nft {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
            }
        };
        nft(&["add", "table", "inet", &table])?;
        let loss = Self { table: table.clone() };
        nft(&["add", "chain", "inet", &table, "out", "{ type filter hook output priority 0; policy accept; }"])?;
        let (p, pct) = (port.to_string(), percent.to_string());
        for dir in ["dport", "sport"] {
            nft(&[
                "add", "rule", "inet", &table, "out", "tcp", dir, &p, "numgen", "random", "mod", "100", "lt", &pct,
                "drop",
            ])?;
        }
        Ok(loss)
    }
}

impl Drop for PacketLoss {
    fn drop(&mut self) {
        let _ = std::process::Command::new("nft").args(["delete", "table", "inet", &self.table]).output();
    }
}

/// Zenoh settings for links that must notice a partition quickly: a 3 s lease and a reconnect
/// retry capped at 500 ms (set as one object: the keys inside cannot be set one by one).
pub fn fast_failure_detection(args: &mut CommonArgs) {
    args.cfg.push("transport/link/tx/lease:3000".into());
    args.cfg.push(r#"connect/retry:{"period_init_ms":250,"period_max_ms":500}"#.into());
}

/// A small OTLP/HTTP trace receiver (protobuf `POST /v1/traces`), standing in for a
/// collector: no collector package exists on this machine.
pub mod otlp {
    use std::sync::{Arc, Mutex};

    use axum::body::Bytes;
    use axum::extract::State;
    use axum::http::{header, StatusCode};
    use axum::response::IntoResponse;
    use axum::routing::post;
    use opentelemetry_proto::tonic::collector::trace::v1::{ExportTraceServiceRequest, ExportTraceServiceResponse};
    use opentelemetry_proto::tonic::common::v1::any_value::Value;
    use prost::Message;

    /// One received span, flattened.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub struct Span {
        /// `service.name` of the exporting process.
        pub service: String,
        pub name: String,
        pub trace_id: String,
        pub span_id: String,
        /// Empty for a root span.
        pub parent_span_id: String,
    }

    /// The spans received so far.
    #[derive(Debug, Clone, Default)]
    pub struct Received(Arc<Mutex<Vec<Span>>>);

    impl Received {
        pub fn spans(&self) -> Vec<Span> {
            self.0.lock().map(|v| v.clone()).unwrap_or_default()
        }
    }

    /// Serves on `127.0.0.1:0`; returns the endpoint to give `--otlp-endpoint` and the spans.
    pub async fn start() -> (String, Received) {
        let received = Received::default();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let app = axum::Router::new().route("/v1/traces", post(export)).with_state(received.clone());
        tokio::spawn(async move { axum::serve(listener, app).await });
        (url, received)
    }

    async fn export(State(received): State<Received>, body: Bytes) -> impl IntoResponse {
        let Ok(req) = ExportTraceServiceRequest::decode(body) else {
            return (StatusCode::BAD_REQUEST, [(header::CONTENT_TYPE, "text/plain")], Vec::new());
        };
        let mut spans = Vec::new();
        for rs in req.resource_spans {
            let service = rs
                .resource
                .iter()
                .flat_map(|r| r.attributes.iter())
                .find(|kv| kv.key == "service.name")
                .and_then(|kv| kv.value.as_ref()?.value.as_ref())
                .map(|v| match v {
                    Value::StringValue(s) => s.clone(),
                    other => format!("{other:?}"),
                })
                .unwrap_or_default();
            for ss in rs.scope_spans {
                for s in ss.spans {
                    spans.push(Span {
                        service: service.clone(),
                        name: s.name,
                        trace_id: hex(&s.trace_id),
                        span_id: hex(&s.span_id),
                        parent_span_id: hex(&s.parent_span_id),
                    });
                }
            }
        }
        if let Ok(mut all) = received.0.lock() {
            all.extend(spans);
        }
        (
            StatusCode::OK,
            [(header::CONTENT_TYPE, "application/x-protobuf")],
            ExportTraceServiceResponse::default().encode_to_vec(),
        )
    }

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// An OpenAI-compatible chat endpoint standing in for the cloud LLM (which cannot run here): it
/// speaks the real protocol the services' client speaks, answering every
/// `POST /v1/chat/completions` with `n` choices of one text, or with an HTTP error.
pub mod llm {
    use std::sync::{Arc, Mutex};

    use axum::body::Bytes;
    use axum::extract::State;
    use axum::http::{header, StatusCode};
    use axum::response::IntoResponse;
    use axum::routing::post;
    use serde_json::{json, Value};

    #[derive(Debug, Clone)]
    struct Reply {
        status: StatusCode,
        text: String,
        requests: Arc<Mutex<Vec<Value>>>,
    }

    /// A running stand-in: its base URL (`…/v1`) and the request bodies it received.
    #[derive(Debug, Clone)]
    pub struct StandIn {
        pub url: String,
        requests: Arc<Mutex<Vec<Value>>>,
    }

    impl StandIn {
        pub fn requests(&self) -> Vec<Value> {
            self.requests.lock().map(|r| r.clone()).unwrap_or_default()
        }

        /// A client for it: one attempt of `timeout_s`, no cache.
        pub fn client(&self, timeout_s: u64) -> socrates_llm::ChatClient {
            let mut cfg = socrates_llm::LlmConfig::new(self.url.clone(), "test-model");
            cfg.timeout = std::time::Duration::from_secs(timeout_s);
            cfg.retries = 0;
            cfg.cache_dir = None;
            socrates_llm::ChatClient::new(cfg).expect("an LLM client")
        }
    }

    /// Answers every request with `status` (200: `n` choices of `text`; else `text` as the error).
    pub async fn start(status: u16, text: &str) -> StandIn {
        let requests = Arc::new(Mutex::new(Vec::new()));
        let reply = Reply {
            status: StatusCode::from_u16(status).expect("an HTTP status"),
            text: text.to_owned(),
            requests: requests.clone(),
        };
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("bind 127.0.0.1:0");
        let url = format!("http://{}/v1", listener.local_addr().expect("local addr"));
        let app = axum::Router::new().route("/v1/chat/completions", post(complete)).with_state(reply);
        tokio::spawn(async move { axum::serve(listener, app).await });
        StandIn { url, requests }
    }

    async fn complete(State(reply): State<Reply>, body: Bytes) -> impl IntoResponse {
        let Ok(request) = serde_json::from_slice::<Value>(&body) else {
            return (StatusCode::BAD_REQUEST, [(header::CONTENT_TYPE, "text/plain")], "not JSON".to_owned());
        };
        let n = request["n"].as_u64().unwrap_or(1).clamp(1, 64) as usize;
        if let Ok(mut all) = reply.requests.lock() {
            all.push(request);
        }
        if reply.status != StatusCode::OK {
            let body = json!({ "error": { "message": reply.text } }).to_string();
            return (reply.status, [(header::CONTENT_TYPE, "application/json")], body);
        }
        let choice = |i: usize| json!({ "index": i, "message": { "role": "assistant", "content": reply.text } });
        let body = json!({ "choices": (0..n).map(choice).collect::<Vec<_>>() }).to_string();
        (StatusCode::OK, [(header::CONTENT_TYPE, "application/json")], body)
    }
}

/// The independent ROS 2 reader (`tests/ros2/check.py`: rosbags, eclipse-zenoh, mcap), which
/// shares no code with socrates.
pub mod ros2 {
    use std::path::Path;

    /// The Python that has the reader's packages (`SOCRATES_ROS_PYTHON`, set by `.ci/run`), or
    /// `None` with the reason printed; with `SOCRATES_REQUIRE_ROS_PYTHON=1` its absence fails.
    pub fn python() -> Option<String> {
        match std::env::var("SOCRATES_ROS_PYTHON") {
            Ok(p) if !p.is_empty() => Some(p),
            _ => {
                assert!(
                    std::env::var_os("SOCRATES_REQUIRE_ROS_PYTHON").is_none(),
                    "SOCRATES_REQUIRE_ROS_PYTHON is set but SOCRATES_ROS_PYTHON is not (see .ci/run)"
                );
                eprintln!("SOCRATES_ROS_PYTHON not set: the independent ROS 2 reader cannot run; skipped");
                None
            }
        }
    }

    /// Runs `check.py ARGS` and returns the JSON it prints last.
    pub fn check(python: &str, args: &[&str]) -> serde_json::Value {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("ros2/check.py");
        let out = std::process::Command::new(python).arg(script).args(args).output().expect("the ROS 2 reader runs");
        assert!(
            out.status.success(),
            "check.py {args:?} failed:\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(stdout.lines().last().unwrap_or("")).expect("check.py prints JSON last")
    }
}
