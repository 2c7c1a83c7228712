//! The largest gRPC request message a server takes, checked as the message's length prefix
//! arrives, before any of it is buffered: a larger message ends the call with
//! `RESOURCE_EXHAUSTED` naming the limit (tonic's own decoder limit answers `OUT_OF_RANGE`,
//! and only after the message is in memory). Each message of a stream is checked on its own,
//! so long streams of small messages are not cut.

use std::pin::Pin;
use std::task::{Context, Poll};

use axum::body::Body;
use bytes::Bytes;
use http_body::{Body as HttpBody, Frame, SizeHint};
use tonic::Status;
use tower::{BoxError, Layer, Service};

/// Bytes of a gRPC message's prefix: a compression flag and a 4-byte big-endian length.
const PREFIX_BYTES: usize = 5;

/// A layer refusing request messages longer than its limit (bytes).
#[derive(Debug, Clone, Copy)]
pub struct MessageLimitLayer {
    max_bytes: usize,
}

impl MessageLimitLayer {
    /// Refuses messages longer than `max_bytes`.
    pub fn new(max_bytes: usize) -> Self {
        MessageLimitLayer { max_bytes }
    }
}

impl<S> Layer<S> for MessageLimitLayer {
    type Service = MessageLimit<S>;

    fn layer(&self, inner: S) -> Self::Service {
        MessageLimit {
            inner,
            max_bytes: self.max_bytes,
        }
    }
}

/// The service of [`MessageLimitLayer`].
#[derive(Debug, Clone)]
pub struct MessageLimit<S> {
    inner: S,
    max_bytes: usize,
}

impl<S> Service<http::Request<Body>> for MessageLimit<S>
where
    S: Service<http::Request<Body>>,
{
    type Response = S::Response;
    type Error = S::Error;
    type Future = S::Future;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<Body>) -> Self::Future {
        let max_bytes = self.max_bytes;
        self.inner.call(request.map(|body| {
            Body::new(LimitedMessages {
                inner: body,
                max_bytes,
                prefix: [0; PREFIX_BYTES],
                prefix_len: 0,
                payload_left: 0,
            })
        }))
    }
}

/// A request body passing its bytes on while reading each message's length prefix.
struct LimitedMessages {
    inner: Body,
    max_bytes: usize,
    prefix: [u8; PREFIX_BYTES],
    prefix_len: usize,
    payload_left: u64,
}

impl LimitedMessages {
    /// Follows the framing through `data`; the error of the first message over the limit.
    fn check(&mut self, mut data: &[u8]) -> Result<(), Status> {
        while !data.is_empty() {
            if self.payload_left > 0 {
                let n = usize::try_from(self.payload_left)
                    .unwrap_or(usize::MAX)
                    .min(data.len());
                self.payload_left -= n as u64;
                data = &data[n..];
                continue;
            }
            let n = (PREFIX_BYTES - self.prefix_len).min(data.len());
            self.prefix[self.prefix_len..self.prefix_len + n].copy_from_slice(&data[..n]);
            self.prefix_len += n;
            data = &data[n..];
            if self.prefix_len == PREFIX_BYTES {
                self.prefix_len = 0;
                let len = u32::from_be_bytes([
                    self.prefix[1],
                    self.prefix[2],
                    self.prefix[3],
                    self.prefix[4],
                ]);
                if len as usize > self.max_bytes {
                    return Err(Status::resource_exhausted(format!(
                        "request message: at most {} bytes, got {len}",
                        self.max_bytes
                    )));
                }
                self.payload_left = u64::from(len);
            }
        }
        Ok(())
    }
}

impl HttpBody for LimitedMessages {
    type Data = Bytes;
    type Error = BoxError;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, BoxError>>> {
        match Pin::new(&mut self.inner).poll_frame(cx) {
            Poll::Ready(Some(Ok(frame))) => {
                if let Some(data) = frame.data_ref()
                    && let Err(status) = self.check(&data.clone())
                {
                    return Poll::Ready(Some(Err(Box::new(status))));
                }
                Poll::Ready(Some(Ok(frame)))
            }
            Poll::Ready(Some(Err(e))) => Poll::Ready(Some(Err(Box::new(e)))),
            Poll::Ready(None) => Poll::Ready(None),
            Poll::Pending => Poll::Pending,
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(max_bytes: usize) -> LimitedMessages {
        LimitedMessages {
            inner: Body::empty(),
            max_bytes,
            prefix: [0; PREFIX_BYTES],
            prefix_len: 0,
            payload_left: 0,
        }
    }

    fn message(len: u32) -> Vec<u8> {
        let mut m = vec![0u8];
        m.extend_from_slice(&len.to_be_bytes());
        m.extend(std::iter::repeat_n(7u8, len as usize));
        m
    }

    #[test]
    fn messages_within_the_limit_pass_in_any_chunking() {
        let mut stream = message(10);
        stream.extend(message(0));
        stream.extend(message(100));
        for chunk in [1, 2, 3, 5, 7, 64, 1000] {
            let mut b = body(100);
            for piece in stream.chunks(chunk) {
                b.check(piece).unwrap();
            }
            assert_eq!((b.prefix_len, b.payload_left), (0, 0), "chunks of {chunk}");
        }
    }

    #[test]
    fn a_message_over_the_limit_is_refused_from_its_prefix_alone() {
        let mut b = body(100);
        b.check(&message(100)).unwrap();
        let prefix = &message(101)[..PREFIX_BYTES];
        let e = b.check(prefix).unwrap_err();
        assert_eq!(e.code(), tonic::Code::ResourceExhausted);
        assert_eq!(e.message(), "request message: at most 100 bytes, got 101");
        // A prefix split across chunks too.
        let mut b = body(100);
        b.check(&prefix[..2]).unwrap();
        assert!(b.check(&prefix[2..]).is_err());
    }
}
