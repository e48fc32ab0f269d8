//! The perception service: a stateless queryable on `svc/perception`. Each request carries a
//! batch of images; each image gets its own result or typed error, so one bad image never
//! spoils the others and never stops the service.

use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{
    HealthState, Keys, PerceptionError, PerceptionErrorKind, PerceptionReply, PerceptionRequest, Service,
};
use socrates_runtime::{CancellationToken, Node, RuntimeError};

use crate::backend::PerceptionBackend;

/// Most images in one request.
pub const MAX_BATCH: usize = 16;

/// Answers one request (blocking: run it off the async workers).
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
            PerceptionReply::Detect(inputs.iter().map(|i| backend.detect(i)).collect())
        }
        PerceptionRequest::Appearance { inputs, person, appearance } => PerceptionReply::Appearance(
            inputs.iter().map(|i| backend.appearance(i, person.as_ref(), appearance)).collect(),
        ),
        PerceptionRequest::Caption { inputs, person, area } => PerceptionReply::Caption(
            inputs.iter().map(|i| backend.caption(i, person.as_ref(), area.as_deref())).collect(),
        ),
        PerceptionRequest::Gaze { inputs, person } => {
            PerceptionReply::Gaze(inputs.iter().map(|i| backend.gaze(i, person.as_ref())).collect())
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
    let health = node.spawn_health(Duration::from_secs(2), shutdown.clone()).await?;
    let _alive = node.declare_alive().await?;
    health.set(HealthState::Ready, format!("{} backend", backend.name()));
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
