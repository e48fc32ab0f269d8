//! The perception service: a stateless queryable on `svc/perception`. Each request carries a
//! batch of images; each image gets its own result or typed error, so one bad image never
//! spoils the others and never stops the service.

use std::sync::Arc;

use socrates_proto::{Keys, PerceptionError, PerceptionErrorKind, PerceptionReply, PerceptionRequest, Service};
use socrates_runtime::{CancellationToken, Node, RuntimeError};

use crate::backend::PerceptionBackend;

/// Most images in one request.
pub const MAX_BATCH: usize = 16;

/// Images of one batch in flight at once. Two are enough to hide one image's decoding and
/// measuring behind the other's inference (ONNX Runtime already spreads one run over the cores;
/// more images in flight only queue on the models' locks).
pub const PIPELINE_DEPTH: usize = 2;

/// `f` over `items` with up to `depth` items in flight on scoped threads; results in input
/// order. One item runs on the caller's thread.
pub fn map_batch<T: Sync, R: Send>(items: &[T], depth: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let depth = depth.clamp(1, items.len().max(1));
    if depth == 1 {
        return items.iter().map(f).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    // The helpers work inside the request's span, as the caller's thread does.
    let span = tracing::Span::current();
    let work = || {
        let _span = span.enter();
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let Some(item) = items.get(i) else { return done };
            done.push((i, f(item)));
        }
    };
    let mut all: Vec<(usize, R)> = std::thread::scope(|s| {
        let helpers: Vec<_> = (1..depth).map(|_| s.spawn(work)).collect();
        let mut all = work();
        for h in helpers {
            // A panicking item panics the batch, as it would on one thread (the service turns
            // that into a `Backend` refusal).
            all.extend(h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        }
        all
    });
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, r)| r).collect()
}

/// Answers one request (blocking: run it off the async workers). The images of a batch are
/// pipelined ([`PIPELINE_DEPTH`] in flight).
pub fn handle(backend: &dyn PerceptionBackend, request: &PerceptionRequest) -> PerceptionReply {
    let n = match request {
        PerceptionRequest::Detect { inputs }
        | PerceptionRequest::Appearance { inputs, .. }
        | PerceptionRequest::Caption { inputs, .. }
        | PerceptionRequest::Gaze { inputs, .. } => inputs.len(),
    };
    if n > MAX_BATCH {
        return PerceptionReply::Refused(PerceptionError {
            kind: PerceptionErrorKind::ImageSize,
            message: format!("{n} images in one request; at most {MAX_BATCH}"),
        });
    }
    match request {
        PerceptionRequest::Detect { inputs } => {
            PerceptionReply::Detect(map_batch(inputs, PIPELINE_DEPTH, |i| backend.detect(i)))
        }
        PerceptionRequest::Appearance { inputs, person, appearance } => {
            PerceptionReply::Appearance(map_batch(inputs, PIPELINE_DEPTH, |i| {
                backend.appearance(i, person.as_ref(), appearance)
            }))
        }
        PerceptionRequest::Caption { inputs, person, area } => {
            PerceptionReply::Caption(map_batch(inputs, PIPELINE_DEPTH, |i| {
                backend.caption(i, person.as_ref(), area.as_deref())
            }))
        }
        PerceptionRequest::Gaze { inputs, person } => {
            PerceptionReply::Gaze(map_batch(inputs, PIPELINE_DEPTH, |i| backend.gaze(i, person.as_ref())))
        }
    }
}

/// Serves `backend` on `session` until `shutdown`.
pub async fn run(
    session: zenoh::Session,
    keys: Keys,
    backend: Arc<dyn PerceptionBackend>,
    shutdown: CancellationToken,
) -> Result<(), RuntimeError> {
    let node = Node::new(session, keys.clone(), Service::Perception);
    let mut queries = node.queryable::<PerceptionRequest, PerceptionReply>(keys.svc_perception(), 32).await?;
    let mut lifecycle = node.start_service(shutdown.clone()).await?;
    lifecycle.ready(format!("{} backend", backend.name())).await?;
    tracing::info!(backend = backend.name(), "perception ready");
    loop {
        let query = tokio::select! {
            _ = shutdown.cancelled() => break,
            q = queries.recv() => match q { Some(q) => q, None => break },
        };
        let span = tracing::info_span!("perception_request", backend = backend.name());
        query.follow(&span);
        let b = backend.clone();
        let request = query.msg.clone();
        let reply = {
            let span = span.clone();
            tokio::task::spawn_blocking(move || span.in_scope(|| handle(b.as_ref(), &request))).await
        };
        let reply = reply.unwrap_or_else(|e| {
            PerceptionReply::Refused(PerceptionError {
                kind: PerceptionErrorKind::Backend,
                message: format!("backend panicked: {e}"),
            })
        });
        let _g = span.enter();
        if let Err(e) = query.reply(&reply).await {
            tracing::warn!("perception reply failed: {e}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    use super::map_batch;

    #[test]
    fn a_batch_keeps_its_order_and_runs_depth_items_at_once() {
        let (now, most) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let items: Vec<u32> = (0..12).collect();
        let out = map_batch(&items, 2, |&i| {
            let n = now.fetch_add(1, Ordering::SeqCst) + 1;
            most.fetch_max(n, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(20));
            now.fetch_sub(1, Ordering::SeqCst);
            // An error stays in its own slot.
            if i == 5 {
                Err(i)
            } else {
                Ok(i * 10)
            }
        });
        let want: Vec<Result<u32, u32>> = (0..12).map(|i| if i == 5 { Err(5) } else { Ok(i * 10) }).collect();
        assert_eq!(out, want);
        assert_eq!(most.load(Ordering::SeqCst), 2, "two items in flight at once, never more");
        // Depth 1, and batches smaller than the depth, stay on the caller's thread.
        let caller = std::thread::current().id();
        assert!(map_batch(&[1], 2, |_| std::thread::current().id() == caller).into_iter().all(|same| same));
        assert!(map_batch(&items, 1, |_| std::thread::current().id() == caller).into_iter().all(|same| same));
        assert!(map_batch(&Vec::<u32>::new(), 2, |&i| i).is_empty());
    }
}
