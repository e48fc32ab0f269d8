//! Logging and tracing: a `fmt` layer filtered by `RUST_LOG` (default `info`), and an
//! OpenTelemetry layer that always records span context (so trace context can cross Zenoh in
//! attachments) and exports over OTLP/HTTP only when an endpoint is configured.
//!
//! The `RUST_LOG` filter applies to the log layer alone: `RUST_LOG=warn` quietens the terminal
//! without switching off the spans that traces are made of.

use std::collections::HashMap;

use opentelemetry::propagation::TextMapPropagator;
use opentelemetry::trace::TracerProvider as _;
use opentelemetry_sdk::propagation::TraceContextPropagator;
use opentelemetry_sdk::trace::SdkTracerProvider;
use tracing_opentelemetry::OpenTelemetrySpanExt;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

use crate::RuntimeError;

/// Flushes and shuts the trace exporter down when dropped. Keep it alive for the whole program.
#[derive(Debug)]
pub struct TelemetryGuard {
    provider: SdkTracerProvider,
}

impl Drop for TelemetryGuard {
    fn drop(&mut self) {
        // Exporter failures must never break the program: report and move on.
        if let Err(e) = self.provider.shutdown() {
            eprintln!("trace exporter shutdown: {e}");
        }
    }
}

/// Installs the global tracing subscriber for `service`. Call once per process; a second call
/// returns an error (tests may ignore it).
pub fn init_tracing(service: &str, otlp_endpoint: Option<&str>) -> Result<TelemetryGuard, RuntimeError> {
    init_tracing_with_default(service, otlp_endpoint, "info")
}

/// [`init_tracing`] with another log filter when `RUST_LOG` is unset (commands that print
/// their own progress use `warn`, so logs do not repeat it).
pub fn init_tracing_with_default(
    service: &str,
    otlp_endpoint: Option<&str>,
    default_filter: &str,
) -> Result<TelemetryGuard, RuntimeError> {
    let resource = opentelemetry_sdk::Resource::builder().with_service_name(service.to_owned()).build();
    let mut builder = SdkTracerProvider::builder().with_resource(resource);
    let mut exporter_error = None;
    if let Some(endpoint) = otlp_endpoint {
        crate::install_crypto_provider();
        use opentelemetry_otlp::WithExportConfig;
        let endpoint = if endpoint.ends_with("/v1/traces") {
            endpoint.to_owned()
        } else {
            format!("{}/v1/traces", endpoint.trim_end_matches('/'))
        };
        let exporter = opentelemetry_otlp::SpanExporter::builder()
            .with_http()
            .with_endpoint(endpoint.clone())
            .with_timeout(std::time::Duration::from_secs(2))
            .build();
        match exporter {
            // The batch processor exports from its own thread: a slow or dead collector never
            // blocks a service.
            Ok(exporter) => builder = builder.with_batch_exporter(exporter),
            // No exporter is no reason to lose the logs: carry on without it, and say so below.
            Err(e) => exporter_error = Some(format!("no trace export to {endpoint}: {e}")),
        }
    }
    let provider = builder.build();
    let tracer = provider.tracer("socrates");

    let log_filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_filter));
    let fmt_layer = tracing_subscriber::fmt::layer().with_target(true).with_filter(log_filter);
    let otel_layer =
        tracing_opentelemetry::layer().with_tracer(tracer).with_filter(tracing_subscriber::filter::LevelFilter::INFO);
    tracing_subscriber::registry()
        .with(fmt_layer)
        .with(otel_layer)
        .try_init()
        .map_err(|e| RuntimeError::Telemetry(e.to_string()))?;
    if let Some(e) = exporter_error {
        tracing::warn!("{e}");
    }
    Ok(TelemetryGuard { provider })
}

/// The W3C `traceparent` of the current span, if it has an OpenTelemetry context.
pub fn current_traceparent() -> Option<String> {
    let context = tracing::Span::current().context();
    let mut carrier: HashMap<String, String> = HashMap::new();
    TraceContextPropagator::new().inject_context(&context, &mut carrier);
    carrier.remove("traceparent")
}

/// Makes `span` a child of the remote span that `traceparent` names (no-op when absent or
/// malformed).
pub fn follow_traceparent(span: &tracing::Span, traceparent: Option<&str>) {
    let Some(tp) = traceparent else { return };
    let carrier: HashMap<String, String> = HashMap::from([("traceparent".to_owned(), tp.to_owned())]);
    let parent = TraceContextPropagator::new().extract(&carrier);
    let _ = span.set_parent(parent);
}
