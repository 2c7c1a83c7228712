//! Per-token rate limits: a request carrying `authorization: Bearer TOKEN` is counted against
//! that token's GCRA bucket (the `governor` crate); over its rate it is refused with
//! [`RateLimited`], which the gRPC stack answers as `RESOURCE_EXHAUSTED` with
//! `grpc-retry-pushback-ms` and the REST stack as 429 with `retry-after`. Requests without a
//! token are not counted here (the in-flight cap still applies to them).
//!
//! Tokens are kept hashed, and at most [`MAX_TOKENS`] of them: past that, the buckets not used
//! within their period are dropped; tokens arriving while the table is still full are let
//! through uncounted. Verifying tokens (before this layer) is what stops a caller inventing
//! new ones.

use std::collections::hash_map::RandomState;
use std::future::Future;
use std::hash::BuildHasher;
use std::num::NonZeroU32;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use governor::clock::{Clock, DefaultClock};
use governor::{Quota, RateLimiter};
use tower::{BoxError, Layer, Service};

use super::TokenRate;

/// Most tokens with a bucket at once.
pub const MAX_TOKENS: usize = 100_000;

/// A request refused for its token's rate; retry after `retry_after`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RateLimited {
    /// How long until the token may send again.
    pub retry_after: Duration,
}

impl std::fmt::Display for RateLimited {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "too many requests for this token; retry in {} ms",
            self.retry_after.as_millis().max(1)
        )
    }
}

impl std::error::Error for RateLimited {}

type Limiter = RateLimiter<
    u64,
    governor::state::keyed::HashMapStateStore<u64>,
    DefaultClock,
    governor::middleware::NoOpMiddleware,
>;

/// The layer of per-token rate limits (shared buckets across every connection of a server).
#[derive(Clone)]
pub struct TokenRateLimitLayer {
    /// `None`: no limit.
    limiter: Option<Arc<Limiter>>,
    hasher: RandomState,
}

impl std::fmt::Debug for TokenRateLimitLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TokenRateLimitLayer")
            .finish_non_exhaustive()
    }
}

impl TokenRateLimitLayer {
    /// Buckets of `rate` for every token; `None`: every request passes.
    pub fn new(rate: Option<TokenRate>) -> Self {
        let Some(rate) = rate else {
            return TokenRateLimitLayer {
                limiter: None,
                hasher: RandomState::new(),
            };
        };
        let burst = NonZeroU32::new(rate.burst.max(1)).unwrap_or(NonZeroU32::MIN);
        let period = Duration::from_secs_f64(1.0 / rate.per_second.max(1e-6));
        let quota = Quota::with_period(period)
            .unwrap_or_else(|| Quota::per_second(NonZeroU32::MIN))
            .allow_burst(burst);
        TokenRateLimitLayer {
            limiter: Some(Arc::new(RateLimiter::hashmap(quota))),
            hasher: RandomState::new(),
        }
    }

    /// Counts one request of the request's token; `Err` when over its rate.
    fn admit<B>(&self, request: &http::Request<B>) -> Result<(), RateLimited> {
        let (Some(limiter), Some(token)) = (&self.limiter, bearer_token(request.headers())) else {
            return Ok(());
        };
        let key = self.hasher.hash_one(token);
        if limiter.len() >= MAX_TOKENS {
            limiter.retain_recent();
            if limiter.len() >= MAX_TOKENS {
                return Ok(());
            }
        }
        limiter.check_key(&key).map_err(|not_until| RateLimited {
            retry_after: not_until.wait_time_from(DefaultClock::default().now()),
        })
    }
}

/// The token of an `authorization: Bearer TOKEN` header, if any ([`bearer_token_of`]).
pub fn bearer_token(headers: &http::HeaderMap) -> Option<&str> {
    bearer_token_of(headers.get(http::header::AUTHORIZATION)?.to_str().ok()?)
}

/// The token of an `authorization` value `Bearer TOKEN` (the scheme in any case, spaces
/// around the token ignored); `None` for any other value. Every reader of bearer tokens
/// (rate limits, the simulator's callers, the run queue's submitters) reads them with this.
pub fn bearer_token_of(value: &str) -> Option<&str> {
    let (scheme, token) = value.trim().split_once(' ')?;
    let token = token.trim();
    (scheme.eq_ignore_ascii_case("bearer") && !token.is_empty()).then_some(token)
}

impl<S> Layer<S> for TokenRateLimitLayer {
    type Service = TokenRateLimit<S>;

    fn layer(&self, inner: S) -> Self::Service {
        TokenRateLimit {
            inner,
            layer: self.clone(),
        }
    }
}

/// The service of [`TokenRateLimitLayer`].
#[derive(Clone, Debug)]
pub struct TokenRateLimit<S> {
    inner: S,
    layer: TokenRateLimitLayer,
}

impl<S, B> Service<http::Request<B>> for TokenRateLimit<S>
where
    S: Service<http::Request<B>>,
    S::Response: Send + 'static,
    S::Error: Into<BoxError>,
    S::Future: Send + 'static,
{
    type Response = S::Response;
    type Error = BoxError;
    type Future = Pin<Box<dyn Future<Output = Result<S::Response, BoxError>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx).map_err(Into::into)
    }

    fn call(&mut self, request: http::Request<B>) -> Self::Future {
        if let Err(limited) = self.layer.admit(&request) {
            return Box::pin(std::future::ready(Err(Box::new(limited) as BoxError)));
        }
        let future = self.inner.call(request);
        Box::pin(async move { future.await.map_err(Into::into) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(auth: Option<&str>) -> http::Request<()> {
        let mut r = http::Request::new(());
        if let Some(a) = auth {
            r.headers_mut()
                .insert(http::header::AUTHORIZATION, a.parse().unwrap());
        }
        r
    }

    #[test]
    fn a_token_over_its_burst_is_refused_and_others_are_not() {
        let layer = TokenRateLimitLayer::new(Some(TokenRate {
            per_second: 0.001,
            burst: 3,
        }));
        for _ in 0..3 {
            layer.admit(&request(Some("Bearer alice"))).unwrap();
        }
        let refused = layer.admit(&request(Some("Bearer alice"))).unwrap_err();
        assert!(refused.retry_after > Duration::from_secs(60));
        layer.admit(&request(Some("bearer bob"))).unwrap();
        for _ in 0..10 {
            layer.admit(&request(None)).unwrap();
        }
        let off = TokenRateLimitLayer::new(None);
        for _ in 0..10 {
            off.admit(&request(Some("Bearer alice"))).unwrap();
        }
    }

    #[test]
    fn only_bearer_tokens_are_read() {
        let r = request(Some("Bearer  tok-1 "));
        assert_eq!(bearer_token(r.headers()), Some("tok-1"));
        assert_eq!(bearer_token(request(Some("Basic abc")).headers()), None);
        assert_eq!(bearer_token(request(Some("Bearer ")).headers()), None);
        assert_eq!(bearer_token(request(None).headers()), None);
    }
}
