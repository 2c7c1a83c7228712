//! The Prometheus metrics of `tpmddn serve --metrics-listen`: every gRPC call counted by
//! service, method and code, with its latency, and the `GET /metrics` page that shows them.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use tonic::service::Routes;

/// The `GET /metrics` page of `metrics`.
pub(crate) fn metrics_app(metrics: &Arc<Metrics>) -> axum::Router {
    axum::Router::new()
        .route("/metrics", axum::routing::get(metrics_page))
        .with_state(Arc::clone(metrics))
}

/// `routes` with each of their calls counted in `metrics`.
pub(crate) fn counted(routes: Routes, metrics: Arc<Metrics>) -> Routes {
    Routes::from(
        routes
            .into_axum_router()
            .layer(axum::middleware::from_fn_with_state(metrics, track)),
    )
}

/// A call's labels: (service, method, gRPC code).
type CallKey = (String, String, String);

/// Request counts and latency sums (seconds) per [`CallKey`].
#[derive(Debug, Default)]
pub(crate) struct Metrics {
    calls: Mutex<BTreeMap<CallKey, (u64, f64)>>,
}

impl Metrics {
    /// Records one call of `path` (`/package.Service/Method`) that ended with `code`.
    fn record(&self, path: &str, code: &str, seconds: f64) {
        let mut parts = path.trim_start_matches('/').splitn(2, '/');
        let service = parts.next().unwrap_or_default().to_string();
        let method = parts.next().unwrap_or_default().to_string();
        if let Ok(mut calls) = self.calls.lock() {
            let entry = calls
                .entry((service, method, code.to_string()))
                .or_insert((0, 0.0));
            entry.0 += 1;
            entry.1 += seconds;
        }
    }

    /// The Prometheus text exposition of the counters.
    fn render(&self) -> String {
        let calls = self.calls.lock().map(|c| c.clone()).unwrap_or_default();
        let mut out = String::new();
        out.push_str(
            "# HELP tpmddn_grpc_requests_total gRPC requests handled, by service, method and code.\n",
        );
        out.push_str("# TYPE tpmddn_grpc_requests_total counter\n");
        for ((service, method, code), (n, _)) in &calls {
            out.push_str(&format!(
                "tpmddn_grpc_requests_total{{service=\"{service}\",method=\"{method}\",code=\"{code}\"}} {n}\n"
            ));
        }
        out.push_str(
            "# HELP tpmddn_grpc_request_seconds_total Time to the response headers, summed, by service, method and code.\n",
        );
        out.push_str("# TYPE tpmddn_grpc_request_seconds_total counter\n");
        for ((service, method, code), (_, seconds)) in &calls {
            out.push_str(&format!(
                "tpmddn_grpc_request_seconds_total{{service=\"{service}\",method=\"{method}\",code=\"{code}\"}} {seconds}\n"
            ));
        }
        out
    }
}

/// `GET /metrics`.
async fn metrics_page(
    axum::extract::State(metrics): axum::extract::State<Arc<Metrics>>,
) -> impl axum::response::IntoResponse {
    (
        [(
            axum::http::header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        metrics.render(),
    )
}

/// The layer counting each gRPC call. The code is the response header's `grpc-status` (a
/// handler's error arrives trailers-only, in the headers), else OK (a stream that fails after
/// its headers counts as OK).
async fn track(
    axum::extract::State(metrics): axum::extract::State<Arc<Metrics>>,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    let path = request.uri().path().to_string();
    let started = Instant::now();
    let response = next.run(request).await;
    let code = response
        .headers()
        .get("grpc-status")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<i32>().ok())
        .unwrap_or(0);
    metrics.record(
        &path,
        &format!("{:?}", tonic::Code::from(code)),
        started.elapsed().as_secs_f64(),
    );
    response
}
