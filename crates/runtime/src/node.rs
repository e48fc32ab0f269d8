//! Typed Zenoh endpoints that apply the codec and metadata attachment, so that no service
//! touches bytes: [`Node::publisher`], [`Node::subscriber`], [`Node::latest`],
//! [`Node::queryable`], [`Node::query`], liveliness and health.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{
    decode, encode, DecodeError, HealthState, Keys, Message, Meta, Qos, Rpc, Service, ServiceHealth, Topic,
};
use tokio::sync::{mpsc, watch};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::telemetry::current_traceparent;
use crate::RuntimeError;

/// How often [`Node::wait_for`] asks for a token outright, besides following liveliness.
pub const ALIVE_POLL: Duration = Duration::from_secs(1);

fn zerr(what: &str) -> impl FnOnce(zenoh::Error) -> RuntimeError + '_ {
    move |e| RuntimeError::Zenoh(format!("{what}: {e}"))
}

/// One service's handle on the Zenoh network.
#[derive(Debug, Clone)]
pub struct Node {
    session: zenoh::Session,
    keys: Keys,
    service: Service,
    source_id: String,
    rejected: Arc<AtomicU64>,
    query_seq: Arc<AtomicU64>,
}

/// A decoded message with its metadata and key.
#[derive(Debug, Clone)]
pub struct Received<M> {
    pub msg: M,
    pub meta: Meta,
    pub key: String,
}

impl<M> Received<M> {
    /// Makes `span` a child of the sender's span.
    pub fn follow(&self, span: &tracing::Span) {
        crate::telemetry::follow_traceparent(span, self.meta.traceparent.as_deref());
    }
}

impl Node {
    /// A node for `service` on `session`, using `keys`.
    pub fn new(session: zenoh::Session, keys: Keys, service: Service) -> Self {
        let source_id = format!("{}/{}", service.name(), session.zid());
        Self {
            session,
            keys,
            service,
            source_id,
            rejected: Arc::new(AtomicU64::new(0)),
            query_seq: Arc::new(AtomicU64::new(0)),
        }
    }

    pub fn keys(&self) -> &Keys {
        &self.keys
    }
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }
    pub fn service(&self) -> Service {
        self.service
    }
    /// `"<service>/<zenoh id>"`, as written in [`Meta::source_id`].
    pub fn source_id(&self) -> &str {
        &self.source_id
    }
    /// Messages this node refused to decode so far.
    pub fn rejected_count(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }

    /// A typed publisher on `topic`, with the topic's [`Qos`].
    pub async fn publisher<M: Message>(&self, topic: Topic<M>) -> Result<Publisher<M>, RuntimeError> {
        let builder = self.session.declare_publisher(topic.key().to_owned());
        let builder = match topic.qos() {
            Qos::Reliable => builder.congestion_control(CongestionControl::Block),
            Qos::Sensor => builder.congestion_control(CongestionControl::Drop).priority(Priority::DataLow),
            Qos::Command => {
                builder.congestion_control(CongestionControl::Block).priority(Priority::InteractiveHigh).express(true)
            }
            Qos::Safety => {
                builder.congestion_control(CongestionControl::Block).priority(Priority::RealTime).express(true)
            }
        };
        let inner = builder.await.map_err(zerr("declaring a publisher"))?;
        Ok(Publisher { inner, source_id: self.source_id.clone(), seq: AtomicU64::new(0), _m: PhantomData })
    }

    /// A typed subscriber on `topic` that queues up to `capacity` messages (older ones are kept,
    /// newer ones dropped and counted when the queue is full). Invalid messages are rejected,
    /// logged and counted, never delivered.
    pub async fn subscriber<M: Message + Send + 'static>(
        &self,
        topic: Topic<M>,
        capacity: usize,
    ) -> Result<Subscriber<M>, RuntimeError> {
        let (tx, rx) = mpsc::channel(capacity.max(1));
        let rejected = self.rejected.clone();
        let inner = self
            .session
            .declare_subscriber(topic.key().to_owned())
            .callback(move |sample| {
                if let Some(r) = decode_sample::<M>(&sample, &rejected) {
                    if tx.try_send(r).is_err() {
                        tracing::debug!(kind = M::KIND, "subscriber queue full, message dropped");
                    }
                }
            })
            .await
            .map_err(zerr("declaring a subscriber"))?;
        Ok(Subscriber { rx, _inner: inner })
    }

    /// A subscriber that keeps only the latest message (camera frames, robot state).
    pub async fn latest<M: Message + Send + Sync + 'static>(&self, topic: Topic<M>) -> Result<Latest<M>, RuntimeError> {
        let (tx, rx) = watch::channel(None);
        let rejected = self.rejected.clone();
        let inner = self
            .session
            .declare_subscriber(topic.key().to_owned())
            .callback(move |sample| {
                if let Some(r) = decode_sample::<M>(&sample, &rejected) {
                    tx.send_replace(Some(Arc::new(r)));
                }
            })
            .await
            .map_err(zerr("declaring a subscriber"))?;
        Ok(Latest { rx, _inner: inner })
    }

    /// A typed queryable: requests of kind `Req`, replies of kind `Rep`. Malformed requests are
    /// answered with an error reply (and counted) and never delivered.
    pub async fn queryable<Req, Rep>(
        &self,
        rpc: Rpc<Req, Rep>,
        capacity: usize,
    ) -> Result<Queryable<Req, Rep>, RuntimeError>
    where
        Req: Message + Send + 'static,
        Rep: Message + 'static,
    {
        let (tx, rx) = mpsc::channel(capacity.max(1));
        let rejected = self.rejected.clone();
        let source_id = self.source_id.clone();
        let inner = self
            .session
            .declare_queryable(rpc.key().to_owned())
            .callback(move |mut query| {
                let payload = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let attachment = query.attachment().map(|a| a.to_bytes().into_owned());
                // The decoded request is what the service keeps; a request held until it is
                // answered (an operator question, minutes) must not also hold its wire bytes.
                if let Some(p) = query.payload_mut() {
                    *p = zenoh::bytes::ZBytes::default();
                }
                match decode::<Req>(&payload, attachment.as_deref()) {
                    Ok((msg, meta)) => {
                        let incoming =
                            IncomingQuery { msg, meta, query, source_id: source_id.clone(), _rep: PhantomData };
                        if let Err(mpsc::error::TrySendError::Full(q) | mpsc::error::TrySendError::Closed(q)) =
                            tx.try_send(incoming)
                        {
                            let _ = q.query.reply_err("service busy: request queue full").wait();
                        }
                    }
                    Err(e) => {
                        count_rejection(&rejected, Req::KIND, query.key_expr().as_str(), &e);
                        let _ = query.reply_err(format!("rejected: {e}")).wait();
                    }
                }
            })
            .await
            .map_err(zerr("declaring a queryable"))?;
        Ok(Queryable { rx, _inner: inner })
    }

    /// Sends `req` to the queryable(s) of `rpc` and returns the first valid reply.
    pub async fn query<Req: Message, Rep: Message>(
        &self,
        rpc: Rpc<Req, Rep>,
        req: &Req,
        timeout: Duration,
    ) -> Result<Received<Rep>, QueryError> {
        self.query_with_target(rpc, req, timeout, QueryTarget::BestMatching).await
    }

    /// As [`Node::query`], sending to every matching queryable (operator questions go to every
    /// console; the first answer counts).
    pub async fn query_with_target<Req: Message, Rep: Message>(
        &self,
        rpc: Rpc<Req, Rep>,
        req: &Req,
        timeout: Duration,
        target: QueryTarget,
    ) -> Result<Received<Rep>, QueryError> {
        let seq = self.query_seq.fetch_add(1, Ordering::Relaxed);
        let meta = Meta::new::<Req>(self.source_id.clone(), seq).with_traceparent(current_traceparent());
        let wire = encode(req, &meta).map_err(|e| QueryError::Encode(e.to_string()))?;
        let replies = self
            .session
            .get(rpc.key().to_owned())
            .payload(wire.payload)
            .attachment(wire.attachment)
            .target(target)
            // Deliver each reply as it arrives: the default (latest-value consolidation) holds
            // them until every queryable has answered, so the first console's answer would
            // wait for a second console that never answers.
            .consolidation(ConsolidationMode::None)
            .timeout(timeout)
            .await
            .map_err(|e| QueryError::Zenoh(e.to_string()))?;
        let mut last_error = None;
        while let Ok(reply) = replies.recv_async().await {
            match reply.result() {
                Ok(sample) => match decode_sample::<Rep>(sample, &self.rejected) {
                    Some(r) => return Ok(r),
                    None => last_error = Some(QueryError::BadReply(Rep::KIND)),
                },
                Err(err) => {
                    last_error =
                        Some(QueryError::Remote(String::from_utf8_lossy(&err.payload().to_bytes()).into_owned()))
                }
            }
        }
        Err(last_error.unwrap_or(QueryError::NoReply))
    }

    /// Declares this service's liveliness token. Dropping the token (or the session dying)
    /// tells every watcher the service is gone.
    pub async fn declare_alive(&self) -> Result<zenoh::liveliness::LivelinessToken, RuntimeError> {
        self.session
            .liveliness()
            .declare_token(self.keys.alive(self.service))
            .await
            .map_err(zerr("declaring the liveliness token"))
    }

    /// Whether `service`'s liveliness token is visible now.
    pub async fn is_alive(&self, service: Service, timeout: Duration) -> bool {
        match self.session.liveliness().get(self.keys.alive(service)).timeout(timeout).await {
            Ok(replies) => replies.recv_async().await.map(|r| r.result().is_ok()).unwrap_or(false),
            Err(_) => false,
        }
    }

    /// Waits until `service` is alive, up to `timeout`.
    ///
    /// Follows the liveliness subscriber and, every [`ALIVE_POLL`], also asks for the token
    /// outright: a token declared on another session at the very moment the subscriber is
    /// declared can miss both its history and its live samples (seen once in CI as a mission
    /// that never noticed perception come back), and a wait must not hang on that.
    pub async fn wait_for(&self, service: Service, timeout: Duration) -> Result<(), RuntimeError> {
        let watcher = self.watch_alive().await?;
        let deadline = tokio::time::Instant::now() + timeout;
        let mut rx = watcher.changes();
        let mut poll = tokio::time::interval_at(tokio::time::Instant::now() + ALIVE_POLL, ALIVE_POLL);
        poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            if rx.borrow_and_update().contains(&service) {
                return Ok(());
            }
            tokio::select! {
                changed = rx.changed() => {
                    if changed.is_err() {
                        return Err(RuntimeError::Timeout(format!("waiting for {service}: watcher closed")));
                    }
                }
                _ = poll.tick() => {
                    let left = deadline.saturating_duration_since(tokio::time::Instant::now());
                    if self.is_alive(service, left.min(ALIVE_POLL)).await {
                        return Ok(());
                    }
                }
                _ = tokio::time::sleep_until(deadline) => {
                    return Err(RuntimeError::Timeout(format!("waiting for {service}")));
                }
            }
        }
    }

    /// Follows the liveliness tokens of every service of this robot.
    pub async fn watch_alive(&self) -> Result<AliveWatcher, RuntimeError> {
        let (tx, rx) = watch::channel(Vec::<Service>::new());
        let keys = self.keys.clone();
        let inner = self
            .session
            .liveliness()
            .declare_subscriber(self.keys.alive_all())
            .history(true)
            .callback(move |sample| {
                let Some(service) = keys.service_of_alive_key(sample.key_expr().as_str()) else {
                    return;
                };
                tx.send_modify(|alive| match sample.kind() {
                    SampleKind::Put if !alive.contains(&service) => alive.push(service),
                    SampleKind::Delete => alive.retain(|s| *s != service),
                    _ => {}
                });
            })
            .await
            .map_err(zerr("watching liveliness"))?;
        Ok(AliveWatcher { rx, _inner: inner })
    }

    /// Starts a service the one way every service starts: its health is published at once as
    /// `Starting` (then every [`HEALTH_PERIOD`] and on every change), and its liveliness token
    /// is declared only by [`ServiceLifecycle::ready`], once it serves: a peer that sees the
    /// token can use the service.
    pub async fn start_service(
        &self,
        shutdown: tokio_util::sync::CancellationToken,
    ) -> Result<ServiceLifecycle, RuntimeError> {
        let health = self.spawn_health(HEALTH_PERIOD, shutdown).await?;
        Ok(ServiceLifecycle { node: self.clone(), health, alive: None })
    }

    /// Publishes this service's health every `period` and whenever it changes.
    pub async fn spawn_health(
        &self,
        period: Duration,
        shutdown: tokio_util::sync::CancellationToken,
    ) -> Result<HealthReporter, RuntimeError> {
        let publisher = self.publisher::<ServiceHealth>(self.keys.health(self.service)).await?;
        let (tx, mut rx) = watch::channel((HealthState::Starting, String::new()));
        let node = self.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(period);
            loop {
                let (state, detail) = rx.borrow_and_update().clone();
                let health = ServiceHealth {
                    service: node.service.name().to_owned(),
                    instance: node.source_id.clone(),
                    state,
                    detail,
                    rejected_messages: node.rejected_count(),
                    stamp_ns: socrates_proto::now_ns(),
                };
                if let Err(e) = publisher.put(&health).await {
                    tracing::warn!("health publish failed: {e}");
                }
                tokio::select! {
                    _ = shutdown.cancelled() => break,
                    _ = tick.tick() => {}
                    r = rx.changed() => if r.is_err() { break },
                }
            }
        });
        Ok(HealthReporter { tx })
    }
}

fn count_rejection(rejected: &AtomicU64, kind: &str, key: &str, e: &DecodeError) {
    let n = rejected.fetch_add(1, Ordering::Relaxed) + 1;
    tracing::warn!(kind, key, cause = e.label(), rejected_total = n, "rejected message: {e}");
}

fn decode_sample<M: Message>(sample: &zenoh::sample::Sample, rejected: &AtomicU64) -> Option<Received<M>> {
    let payload = sample.payload().to_bytes();
    let attachment = sample.attachment().map(|a| a.to_bytes());
    match decode::<M>(&payload, attachment.as_deref()) {
        Ok((msg, meta)) => Some(Received { msg, meta, key: sample.key_expr().as_str().to_owned() }),
        Err(e) => {
            count_rejection(rejected, M::KIND, sample.key_expr().as_str(), &e);
            None
        }
    }
}

/// Why a query got no usable answer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum QueryError {
    /// Nobody answered in time (no queryable, or it died: Zenoh reports no error then).
    #[error("no reply")]
    NoReply,
    /// The queryable answered with an error.
    #[error("remote error: {0}")]
    Remote(String),
    /// A reply arrived but could not be decoded.
    #[error("malformed {0} reply")]
    BadReply(&'static str),
    /// The request could not be encoded.
    #[error("could not encode the request: {0}")]
    Encode(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
}

/// A typed publisher; stamps every message with a sequence number and the current trace context.
#[derive(Debug)]
pub struct Publisher<M> {
    inner: zenoh::pubsub::Publisher<'static>,
    source_id: String,
    seq: AtomicU64,
    _m: PhantomData<fn(M)>,
}

impl<M: Message> Publisher<M> {
    /// Encodes and publishes `msg`.
    pub async fn put(&self, msg: &M) -> Result<(), RuntimeError> {
        let seq = self.seq.fetch_add(1, Ordering::Relaxed);
        let meta = Meta::new::<M>(self.source_id.clone(), seq).with_traceparent(current_traceparent());
        let wire = encode(msg, &meta).map_err(|e| RuntimeError::Encode(e.to_string()))?;
        self.inner.put(wire.payload).attachment(wire.attachment).await.map_err(zerr("publishing"))
    }

    pub fn key(&self) -> &str {
        self.inner.key_expr().as_str()
    }
}

/// A typed subscriber queue.
#[derive(Debug)]
pub struct Subscriber<M> {
    rx: mpsc::Receiver<Received<M>>,
    _inner: zenoh::pubsub::Subscriber<()>,
}

impl<M> Subscriber<M> {
    /// The next message, or `None` once the subscriber is closed.
    pub async fn recv(&mut self) -> Option<Received<M>> {
        self.rx.recv().await
    }
    /// The next message if one is queued.
    pub fn try_recv(&mut self) -> Option<Received<M>> {
        self.rx.try_recv().ok()
    }
}

/// A subscriber that keeps only the latest message.
#[derive(Debug)]
pub struct Latest<M> {
    rx: watch::Receiver<Option<Arc<Received<M>>>>,
    _inner: zenoh::pubsub::Subscriber<()>,
}

impl<M> Latest<M> {
    /// The latest message, if any arrived.
    pub fn get(&self) -> Option<Arc<Received<M>>> {
        self.rx.borrow().clone()
    }
    /// Waits for a message newer than the last one seen through this method.
    pub async fn next(&mut self) -> Option<Arc<Received<M>>> {
        self.rx.changed().await.ok()?;
        self.rx.borrow_and_update().clone()
    }
}

/// A typed queryable queue.
#[derive(Debug)]
pub struct Queryable<Req, Rep> {
    rx: mpsc::Receiver<IncomingQuery<Req, Rep>>,
    _inner: zenoh::query::Queryable<()>,
}

impl<Req, Rep> Queryable<Req, Rep> {
    /// The next decoded request.
    pub async fn recv(&mut self) -> Option<IncomingQuery<Req, Rep>> {
        self.rx.recv().await
    }
}

/// A decoded request waiting for its reply.
#[derive(Debug)]
pub struct IncomingQuery<Req, Rep> {
    pub msg: Req,
    pub meta: Meta,
    query: zenoh::query::Query,
    source_id: String,
    _rep: PhantomData<fn(Rep)>,
}

impl<Req, Rep: Message> IncomingQuery<Req, Rep> {
    /// Makes `span` a child of the asker's span.
    pub fn follow(&self, span: &tracing::Span) {
        crate::telemetry::follow_traceparent(span, self.meta.traceparent.as_deref());
    }

    /// Replies with `rep`. The reply's sequence number echoes the request's, so an asker can
    /// match them in logs.
    pub async fn reply(self, rep: &Rep) -> Result<(), RuntimeError> {
        let meta = Meta::new::<Rep>(self.source_id.clone(), self.meta.seq).with_traceparent(current_traceparent());
        let wire = encode(rep, &meta).map_err(|e| RuntimeError::Encode(e.to_string()))?;
        self.query
            .reply(self.query.key_expr().clone(), wire.payload)
            .attachment(wire.attachment)
            .await
            .map_err(zerr("replying"))
    }

    /// Replies with an error text.
    pub async fn reply_err(self, message: &str) -> Result<(), RuntimeError> {
        self.query.reply_err(message.to_owned()).await.map_err(zerr("replying"))
    }
}

/// The set of services of this robot whose liveliness tokens are visible.
#[derive(Debug)]
pub struct AliveWatcher {
    rx: watch::Receiver<Vec<Service>>,
    _inner: zenoh::pubsub::Subscriber<()>,
}

impl AliveWatcher {
    /// Services alive now.
    pub fn alive(&self) -> Vec<Service> {
        self.rx.borrow().clone()
    }
    /// A receiver that changes whenever a service appears or disappears.
    pub fn changes(&self) -> watch::Receiver<Vec<Service>> {
        self.rx.clone()
    }
}

/// How often every service repeats its health (it also publishes on every change).
pub const HEALTH_PERIOD: Duration = Duration::from_secs(2);

/// A running service's health and liveliness, from [`Node::start_service`]; dropping it
/// withdraws the liveliness token.
#[derive(Debug)]
pub struct ServiceLifecycle {
    node: Node,
    health: HealthReporter,
    alive: Option<zenoh::liveliness::LivelinessToken>,
}

impl ServiceLifecycle {
    /// The service serves: declares its liveliness token (once) and reports `Ready` with `detail`.
    pub async fn ready(&mut self, detail: impl Into<String>) -> Result<(), RuntimeError> {
        if self.alive.is_none() {
            self.alive = Some(self.node.declare_alive().await?);
        }
        self.health.set(HealthState::Ready, detail);
        Ok(())
    }

    /// The health reporter, for the state changes that follow (degraded, busy, ready again).
    pub fn health(&self) -> &HealthReporter {
        &self.health
    }

    /// Whether the liveliness token is declared.
    pub fn is_ready(&self) -> bool {
        self.alive.is_some()
    }
}

/// Sets the state a service reports in its [`ServiceHealth`].
#[derive(Debug, Clone)]
pub struct HealthReporter {
    tx: watch::Sender<(HealthState, String)>,
}

impl HealthReporter {
    pub fn set(&self, state: HealthState, detail: impl Into<String>) {
        let detail = detail.into();
        self.tx.send_if_modified(|cur| {
            let changed = cur.0 != state || cur.1 != detail;
            *cur = (state, detail);
            changed
        });
    }
}
