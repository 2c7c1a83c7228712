//! Client-side plumbing shared by every gRPC client of the contract: the endpoint settings,
//! and [`CallPolicy`], the deadline and retries of every call.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use tonic::Extensions;
use tonic::metadata::MetadataMap;
use tonic::transport::Endpoint;
use tonic::{Code, Status};
use tower::ServiceExt;
use tower::retry::backoff::{Backoff, ExponentialBackoff, ExponentialBackoffMaker, MakeBackoff};
use tower::retry::budget::{Budget, TpsBudget};
use tower::retry::{Policy, Retry};
use tower::util::rng::HasherRng;
use tpmddn_core::CoreError;

use crate::{CONNECTION_WINDOW_BYTES, MAX_FRAME_BYTES, STREAM_WINDOW_BYTES};

/// How long a client waits for the TCP connection to a server.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// A tonic endpoint for `endpoint` with this crate's HTTP/2 settings (flow-control windows,
/// [`CONNECT_TIMEOUT`], TCP_NODELAY); a bare `host:port` gets the `http://` scheme. A
/// malformed endpoint is `InvalidArgument`.
pub fn grpc_endpoint(endpoint: &str) -> Result<Endpoint, CoreError> {
    let uri = if endpoint.contains("://") {
        endpoint.to_string()
    } else {
        format!("http://{endpoint}")
    };
    let endpoint = Endpoint::from_shared(uri).map_err(|e| {
        CoreError::invalid_argument(format!("endpoint {endpoint:?} is not a valid URI: {e}"))
    })?;
    Ok(endpoint
        .connect_timeout(CONNECT_TIMEOUT)
        .tcp_nodelay(true)
        .initial_stream_window_size(STREAM_WINDOW_BYTES)
        .initial_connection_window_size(CONNECTION_WINDOW_BYTES)
        .max_frame_size(MAX_FRAME_BYTES))
}

/// Whether a call may be sent again after it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Safety {
    /// Sending it twice does what sending it once does (reads, pure computations, the
    /// decision modules' cached answers): retried whenever the server could not be reached or
    /// the connection broke.
    Idempotent,
    /// It changes state (a step, a session opened, a panorama integrated): retried only when it
    /// cannot have reached a handler (the connection could not be made, or the server shed it
    /// before handling it).
    UnsentOnly,
}

/// How a client's calls are made: a deadline on every attempt (sent as `grpc-timeout`, so the
/// server stops working on an abandoned call too), and retries with exponential backoff,
/// jitter and a budget (tower's retry), following [`Safety`].
#[derive(Debug, Clone)]
pub struct CallPolicy {
    /// Deadline of one attempt (120 s).
    pub deadline: Duration,
    /// Retries after the first attempt (8).
    pub max_retries: u32,
    /// The first wait before a retry (50 ms); each later one doubles it.
    pub backoff_min: Duration,
    /// The longest wait before a retry (2 s): with 8 retries, about 7 s of a server's absence
    /// are bridged.
    pub backoff_max: Duration,
    /// Retries may add at most this fraction to the calls made (0.2), beyond 10 a second;
    /// shared by the clones of one client.
    budget: Arc<TpsBudget>,
}

impl Default for CallPolicy {
    fn default() -> Self {
        CallPolicy {
            deadline: Duration::from_secs(120),
            max_retries: 8,
            backoff_min: Duration::from_millis(50),
            backoff_max: Duration::from_secs(2),
            budget: Arc::new(TpsBudget::new(Duration::from_secs(10), 10, 0.2)),
        }
    }
}

impl CallPolicy {
    /// This policy with `deadline` on every attempt.
    pub fn with_deadline(self, deadline: Duration) -> Self {
        CallPolicy { deadline, ..self }
    }

    /// This policy with `max_retries` retries, waiting `backoff_min` doubling up to
    /// `backoff_max` between them.
    pub fn with_retries(
        self,
        max_retries: u32,
        backoff_min: Duration,
        backoff_max: Duration,
    ) -> Self {
        CallPolicy {
            max_retries,
            backoff_min,
            backoff_max,
            ..self
        }
    }

    /// Calls `rpc` of `client` with `request` (built into a `tonic::Request` with the deadline
    /// for each attempt), retrying as [`Safety`] allows; the last attempt's status on failure.
    pub async fn unary<C, Req, Resp, F, Fut>(
        &self,
        rpc: &'static str,
        safety: Safety,
        client: &C,
        request: Req,
        call: F,
    ) -> Result<tonic::Response<Resp>, Status>
    where
        C: Clone,
        Req: Clone,
        F: FnMut(C, tonic::Request<Req>) -> Fut + Clone,
        Fut: Future<Output = Result<tonic::Response<Resp>, Status>>,
    {
        self.unary_with_metadata(rpc, safety, client, request, MetadataMap::new(), call)
            .await
    }

    /// As [`CallPolicy::unary`], every attempt carrying `metadata` (credentials, a session's
    /// token).
    pub async fn unary_with_metadata<C, Req, Resp, F, Fut>(
        &self,
        rpc: &'static str,
        safety: Safety,
        client: &C,
        request: Req,
        metadata: MetadataMap,
        call: F,
    ) -> Result<tonic::Response<Resp>, Status>
    where
        C: Clone,
        Req: Clone,
        F: FnMut(C, tonic::Request<Req>) -> Fut + Clone,
        Fut: Future<Output = Result<tonic::Response<Resp>, Status>>,
    {
        self.budget.deposit();
        let deadline = self.deadline;
        let client = client.clone();
        let service = tower::service_fn(move |request: Req| {
            let mut request =
                tonic::Request::from_parts(metadata.clone(), Extensions::default(), request);
            request.set_timeout(deadline);
            let mut call = call.clone();
            call(client.clone(), request)
        });
        let backoff = ExponentialBackoffMaker::new(
            self.backoff_min,
            self.backoff_max,
            0.5,
            HasherRng::default(),
        )
        .map(|mut maker| maker.make_backoff())
        .map_err(|e| Status::internal(format!("the retry backoff of {rpc}: {e:?}")))?;
        let policy = Attempts {
            rpc,
            safety,
            left: self.max_retries,
            backoff,
            budget: Arc::clone(&self.budget),
        };
        Retry::new(policy, service).oneshot(request).await
    }
}

/// The retry state of one call.
#[derive(Clone)]
struct Attempts {
    rpc: &'static str,
    safety: Safety,
    left: u32,
    backoff: ExponentialBackoff,
    budget: Arc<TpsBudget>,
}

impl<Req: Clone, Res> Policy<Req, Res, Status> for Attempts {
    type Future = tokio::time::Sleep;

    fn retry(&mut self, _: &mut Req, result: &mut Result<Res, Status>) -> Option<Self::Future> {
        let Err(status) = result else {
            return None;
        };
        if self.left == 0 || !may_retry(status, self.safety) {
            return None;
        }
        if !self.budget.withdraw() {
            tracing::warn!(rpc = self.rpc, "retry budget spent: not retrying");
            return None;
        }
        self.left -= 1;
        let wait = self.backoff.next_backoff();
        let pushback = pushback(status).map(|d| tokio::time::Instant::now() + d);
        tracing::debug!(rpc = self.rpc, code = ?status.code(), left = self.left, "retrying");
        Some(match pushback {
            Some(at) if at > wait.deadline() => tokio::time::sleep_until(at),
            _ => wait,
        })
    }

    fn clone_request(&mut self, request: &Req) -> Option<Req> {
        Some(request.clone())
    }
}

/// The server's `grpc-retry-pushback-ms`: it shed the call before handling it.
fn pushback(status: &Status) -> Option<Duration> {
    let ms = status
        .metadata()
        .get("grpc-retry-pushback-ms")?
        .to_str()
        .ok()?
        .parse::<u64>()
        .ok()?;
    Some(Duration::from_millis(ms.min(10_000)))
}

/// Whether `status` comes from a connection that could not be made.
fn never_sent(status: &Status) -> bool {
    let mut source = std::error::Error::source(status);
    while let Some(e) = source {
        if e.is::<tonic::ConnectError>() {
            return true;
        }
        source = e.source();
    }
    false
}

/// Whether a call that ended with `status` may be sent again.
fn may_retry(status: &Status, safety: Safety) -> bool {
    if pushback(status).is_some() && status.code() == Code::Unavailable || never_sent(status) {
        return true;
    }
    safety == Safety::Idempotent
        && match status.code() {
            Code::Unavailable => true,
            // A connection that broke mid-call (the server died) surfaces as these.
            Code::Cancelled | Code::Unknown | Code::Internal => {
                std::error::Error::source(status).is_some()
            }
            _ => false,
        }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_what_cannot_have_been_handled_is_retried_when_not_idempotent() {
        let mut shed = Status::unavailable("busy");
        shed.metadata_mut()
            .insert("grpc-retry-pushback-ms", "1000".parse().unwrap());
        assert!(may_retry(&shed, Safety::UnsentOnly));
        assert_eq!(pushback(&shed), Some(Duration::from_secs(1)));
        let down = Status::unavailable("the bank is down");
        assert!(!may_retry(&down, Safety::UnsentOnly));
        assert!(may_retry(&down, Safety::Idempotent));
        let bad = Status::invalid_argument("no");
        assert!(!may_retry(&bad, Safety::Idempotent));
        // A handler's own CANCELLED (no transport error behind it) is not retried.
        assert!(!may_retry(
            &Status::cancelled("Timeout expired"),
            Safety::Idempotent
        ));
    }
}
