//! Two real Zenoh sessions over loopback TCP: typed pub/sub with metadata and trace context,
//! queries, rejection of malformed traffic, and liveliness loss. Every wait has a timeout.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use socrates_proto::{CommandSource, Keys, Meta, MissionCommand, MissionReply, Service, Twist2D, VelocityCommand};
use socrates_runtime::{Node, QueryError};
use socrates_tests::{eventually, init_tracing, session_pair, within};

const T: Duration = Duration::from_secs(5);

fn keys() -> Keys {
    Keys::new("test").unwrap()
}

fn cmd(vx: f64) -> VelocityCommand {
    VelocityCommand::new(CommandSource::Navigation, Twist2D { vx, vy: 0.0, omega: 0.0 }, 200)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn typed_pub_sub_carries_sequence_source_and_trace_context() {
    init_tracing();
    let (a, b) = session_pair().await;
    let (na, nb) = (Node::new(a, keys(), Service::Search), Node::new(b, keys(), Service::Robot));
    let mut sub = nb.subscriber::<VelocityCommand>(keys().cmd_velocity(), 16).await.unwrap();
    let publisher = na.publisher::<VelocityCommand>(keys().cmd_velocity()).await.unwrap();

    let span = tracing::info_span!("test_send");
    let sent_trace = {
        let _g = span.enter();
        socrates_runtime::telemetry::current_traceparent().expect("a span has a traceparent")
    };
    // Subscriptions take a moment to propagate: publish until the first sample arrives.
    let first = within(T, "first sample", async {
        loop {
            {
                let _g = span.enter();
                publisher.put(&cmd(0.1)).await.unwrap();
            }
            if let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(50), sub.recv()).await {
                break r;
            }
        }
    })
    .await;
    assert_eq!(first.msg, cmd(0.1));
    assert_eq!(first.meta.kind, "VelocityCommand");
    assert!(first.meta.source_id.starts_with("search/"), "{}", first.meta.source_id);
    let trace_id = |tp: &str| tp.split('-').nth(1).unwrap().to_owned();
    assert_eq!(trace_id(first.meta.traceparent.as_deref().unwrap()), trace_id(&sent_trace), "trace id crosses Zenoh");

    for i in 0..5 {
        publisher.put(&cmd(f64::from(i))).await.unwrap();
    }
    let mut last_seq = first.meta.seq;
    for i in 0..5 {
        let r = within(T, "sample", sub.recv()).await.unwrap();
        assert_eq!(r.msg.twist.vx, f64::from(i));
        assert!(r.meta.seq > last_seq, "sequence numbers increase");
        last_seq = r.meta.seq;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_and_wrong_version_samples_are_rejected_and_counted() {
    let (a, b) = session_pair().await;
    let nb = Node::new(b, keys(), Service::Robot);
    let mut sub = nb.subscriber::<VelocityCommand>(keys().cmd_velocity(), 16).await.unwrap();
    let good = socrates_proto::encode(&cmd(0.5), &Meta::new::<VelocityCommand>("raw/1", 0)).unwrap();
    let mut old_version = good.attachment.clone();
    old_version[..2].copy_from_slice(&99u16.to_le_bytes());
    let mut trailing = good.payload.clone();
    trailing.push(0);
    // Until routes are up, puts may go nowhere (CI once saw the valid sample of a later round
    // arrive while no bad one had been counted yet), so repeat the round until both happened.
    within(T, "a valid sample delivered and the bad ones counted", async {
        let mut delivered = false;
        loop {
            a.put(keys().cmd_velocity().key(), vec![0xde, 0xad]).await.unwrap(); // no attachment
            a.put(keys().cmd_velocity().key(), good.payload.clone()).attachment(old_version.clone()).await.unwrap();
            a.put(keys().cmd_velocity().key(), trailing.clone()).attachment(good.attachment.clone()).await.unwrap();
            a.put(keys().cmd_velocity().key(), good.payload.clone()).attachment(good.attachment.clone()).await.unwrap();
            while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(50), sub.recv()).await {
                assert_eq!(r.msg, cmd(0.5), "only the valid sample is delivered");
                delivered = true;
            }
            if delivered && nb.rejected_count() >= 3 {
                break;
            }
        }
    })
    .await;
    assert!(nb.rejected_count() >= 3, "rejected {}", nb.rejected_count());
    assert!(sub.try_recv().is_none_or(|r| r.msg == cmd(0.5)));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn queries_round_trip_and_bad_requests_get_error_replies() {
    let (a, b) = session_pair().await;
    let (na, nb) = (Node::new(a.clone(), keys(), Service::Search), Node::new(b, keys(), Service::Console));
    let mut q = na.queryable::<MissionCommand, MissionReply>(keys().svc_mission(), 8).await.unwrap();
    let server = tokio::spawn(async move {
        while let Some(query) = q.recv().await {
            let reply = match &query.msg {
                MissionCommand::Cancel { mission_id } => MissionReply::Accepted { mission_id: mission_id.clone() },
                _ => MissionReply::Rejected { reason: "only cancel here".into() },
            };
            query.reply(&reply).await.unwrap();
        }
    });
    let _alive = na.declare_alive().await.unwrap();
    within(T, "search liveliness", nb.wait_for(Service::Search, T)).await.unwrap();

    let req = MissionCommand::Cancel { mission_id: "m-1".into() };
    let reply = within(T, "reply", async {
        loop {
            // Right after discovery a query can find no queryable yet (zenoh#2767): retry.
            match nb.query::<MissionCommand, MissionReply>(keys().svc_mission(), &req, Duration::from_secs(1)).await {
                Err(QueryError::NoReply) => tokio::time::sleep(Duration::from_millis(20)).await,
                other => break other,
            }
        }
    })
    .await
    .unwrap();
    assert_eq!(reply.msg, MissionReply::Accepted { mission_id: "m-1".into() });

    // A request that does not decode gets an error reply, and the server keeps serving.
    let replies = nb.session().get(keys().svc_mission().key()).payload(vec![1u8, 2, 3]).timeout(T).await.unwrap();
    let r = within(T, "error reply", replies.recv_async()).await.unwrap();
    let err = r.result().expect_err("garbage must be refused");
    assert!(String::from_utf8_lossy(&err.payload().to_bytes()).contains("rejected"));
    assert_eq!(na.rejected_count(), 1);
    let again = nb.query::<MissionCommand, MissionReply>(keys().svc_mission(), &req, T).await.unwrap();
    assert_eq!(again.msg, MissionReply::Accepted { mission_id: "m-1".into() });
    server.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_query_nobody_answers_returns_no_reply_within_its_timeout() {
    let (_a, b) = session_pair().await;
    let nb = Node::new(b, keys(), Service::Console);
    let started = std::time::Instant::now();
    let r = nb
        .query::<MissionCommand, MissionReply>(
            keys().svc_mission(),
            &MissionCommand::Cancel { mission_id: "x".into() },
            Duration::from_millis(300),
        )
        .await;
    assert_eq!(r.unwrap_err(), QueryError::NoReply);
    assert!(started.elapsed() < Duration::from_secs(3));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn liveliness_disappears_when_the_other_session_closes() {
    let (a, b) = session_pair().await;
    let na = Node::new(a.clone(), keys(), Service::Perception);
    let nb = Node::new(b, keys(), Service::Search);
    let watcher = nb.watch_alive().await.unwrap();
    let token = na.declare_alive().await.unwrap();
    eventually(T, "perception to appear", || watcher.alive().contains(&Service::Perception)).await;
    assert!(nb.is_alive(Service::Perception, T).await);

    // Undeclaring the token is seen...
    token.undeclare().await.unwrap();
    eventually(T, "perception to disappear", || !watcher.alive().contains(&Service::Perception)).await;
    // ...and so is a whole session going away.
    let _token = na.declare_alive().await.unwrap();
    eventually(T, "perception to reappear", || watcher.alive().contains(&Service::Perception)).await;
    let started = std::time::Instant::now();
    a.close().await.unwrap();
    eventually(T, "perception lost with its session", || !watcher.alive().contains(&Service::Perception)).await;
    println!("liveliness loss seen after {:?}", started.elapsed());
    assert!(!nb.is_alive(Service::Perception, Duration::from_millis(300)).await);
}

/// `wait_for` returns once the token shows up on the other session, also when it is declared
/// at the moment the wait starts (the race a mission once lost in CI; the wait also asks for
/// the token outright every `ALIVE_POLL`), and a wait for a service that never comes is a
/// typed timeout, not a hang.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn waiting_for_a_service_sees_a_token_declared_as_the_wait_starts_and_times_out_without_one() {
    let (a, b) = session_pair().await;
    let na = Node::new(a.clone(), keys(), Service::Perception);
    let nb = Node::new(b, keys(), Service::Search);
    let watcher = nb.watch_alive().await.unwrap();
    for round in 0..5 {
        let declare = async {
            tokio::time::sleep(Duration::from_millis(round * 2)).await;
            na.declare_alive().await.unwrap()
        };
        let (waited, token) = tokio::join!(within(T, "perception", nb.wait_for(Service::Perception, T)), declare);
        waited.unwrap();
        token.undeclare().await.unwrap();
        // Gone before the next round, so that round's wait has to see a new token.
        eventually(T, "perception to go", || !watcher.alive().contains(&Service::Perception)).await;
    }
    let started = std::time::Instant::now();
    let r = nb.wait_for(Service::Approach, Duration::from_millis(1500)).await;
    assert!(matches!(r, Err(socrates_runtime::RuntimeError::Timeout(_))), "{r:?}");
    assert!(started.elapsed() < Duration::from_secs(4), "{:?}", started.elapsed());
}

/// Every service starts the same way (`Node::start_service`): health `Starting` at once, no
/// liveliness token until it serves, then the token and `Ready` together; the health repeats
/// every `HEALTH_PERIOD`, and dropping the lifecycle withdraws the token.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_service_reports_starting_then_ready_with_its_token_and_repeats_its_health() {
    use socrates_proto::{HealthState, ServiceHealth};
    let (a, b) = session_pair().await;
    let na = Node::new(a, keys(), Service::Approach);
    let nb = Node::new(b, keys(), Service::Console);
    let mut health = nb.subscriber::<ServiceHealth>(keys().health(Service::Approach), 64).await.unwrap();
    let watcher = nb.watch_alive().await.unwrap();
    let stop = socrates_runtime::CancellationToken::new();
    // The subscriber may still be propagating: start until a Starting health arrives.
    let mut lifecycle = within(T, "a Starting health", async {
        loop {
            let l = na.start_service(stop.clone()).await.unwrap();
            if let Ok(Some(h)) = tokio::time::timeout(Duration::from_millis(500), health.recv()).await {
                assert_eq!(h.msg.state, HealthState::Starting);
                break l;
            }
        }
    })
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(!lifecycle.is_ready() && !watcher.alive().contains(&Service::Approach), "alive before it serves");

    lifecycle.ready("serving").await.unwrap();
    eventually(T, "the token", || watcher.alive().contains(&Service::Approach)).await;
    let ready = within(T, "a Ready health", async {
        loop {
            let h = health.recv().await.unwrap().msg;
            if h.state == HealthState::Ready {
                break h;
            }
        }
    })
    .await;
    assert_eq!(ready.detail, "serving");
    // Nothing changes now: the healths that follow are the periodic repeats, HEALTH_PERIOD
    // apart by their stamps (the first repeat falls on the period's grid, not after Ready).
    let next = within(T, "a repeated health", health.recv()).await.unwrap().msg;
    let after = within(T, "another repeated health", health.recv()).await.unwrap().msg;
    assert_eq!((next.state, after.state), (HealthState::Ready, HealthState::Ready));
    let gap = Duration::from_nanos(after.stamp_ns - next.stamp_ns);
    let period = socrates_runtime::HEALTH_PERIOD;
    assert!(gap > period - Duration::from_millis(300) && gap < period + Duration::from_millis(700), "{gap:?}");

    drop(lifecycle);
    eventually(T, "the token withdrawn", || !watcher.alive().contains(&Service::Approach)).await;
    stop.cancel();
}
