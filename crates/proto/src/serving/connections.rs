//! A cap on the connections a server holds open: each accepted connection takes a permit of a
//! semaphore for as long as it lives; a connection accepted while none is left is closed at
//! once (the caller sees the connection reset and may retry), so a flood of idle connections
//! cannot exhaust the process's file descriptors or memory.

use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio_stream::wrappers::TcpListenerStream;
use tokio_stream::{Stream, StreamExt};
use tonic::transport::server::{Connected, TcpConnectInfo};

/// An accepted connection holding its permit of the cap; the permit is given back when the
/// connection is dropped.
#[derive(Debug)]
pub struct CappedStream {
    stream: TcpStream,
    _permit: OwnedSemaphorePermit,
}

impl CappedStream {
    /// The peer's address.
    pub fn peer_addr(&self) -> io::Result<SocketAddr> {
        self.stream.peer_addr()
    }
}

/// The connection cap of one server: how many are allowed, and the permits left.
#[derive(Debug, Clone)]
pub struct ConnectionCap {
    permits: Arc<Semaphore>,
    max: usize,
}

impl ConnectionCap {
    /// A cap of `max` connections (at least 1).
    pub fn new(max: usize) -> Self {
        let max = max.max(1);
        ConnectionCap {
            permits: Arc::new(Semaphore::new(max)),
            max,
        }
    }

    /// `stream` with a permit, or `None` (and the stream closed) when the cap is reached.
    pub fn admit(&self, stream: TcpStream) -> Option<CappedStream> {
        match Arc::clone(&self.permits).try_acquire_owned() {
            Ok(permit) => Some(CappedStream {
                stream,
                _permit: permit,
            }),
            Err(_) => {
                tracing::warn!(
                    max = self.max,
                    "connection refused: the connection cap is reached"
                );
                None
            }
        }
    }

    /// The connections accepted from `listener`, with TCP_NODELAY, each holding a permit (those
    /// over the cap are closed and left out): what tonic's `serve_with_incoming_shutdown` and
    /// the REST accept loop serve. A failed accept (out of file descriptors, say) is logged
    /// and passed on after a short pause, so that it neither ends the stream nor spins.
    pub fn incoming(self, listener: TcpListener) -> impl Stream<Item = io::Result<CappedStream>> {
        TcpListenerStream::new(listener)
            .then(|accepted| async move {
                if let Err(e) = &accepted {
                    tracing::warn!(error = %e, "accepting a connection failed");
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                }
                accepted
            })
            .filter_map(move |accepted| match accepted {
                Ok(stream) => {
                    let _ = stream.set_nodelay(true);
                    self.admit(stream).map(Ok)
                }
                Err(e) => Some(Err(e)),
            })
    }
}

impl Connected for CappedStream {
    type ConnectInfo = TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.stream.connect_info()
    }
}

impl AsyncRead for CappedStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_read(cx, buf)
    }
}

impl AsyncWrite for CappedStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }
}
