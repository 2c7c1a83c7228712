//! [`Shutdown`]: one signal that every part of a process waits on (its gRPC, REST and metrics
//! servers and its background workers), so that Ctrl-C or SIGTERM stops them all together.

use std::future::Future;
use std::sync::Arc;

use tokio::sync::watch;

/// A shutdown signal: cheap to clone, triggered once, awaited by any number of tasks.
#[derive(Debug, Clone)]
pub struct Shutdown {
    tx: Arc<watch::Sender<bool>>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Shutdown::new()
    }
}

impl Shutdown {
    /// A signal not yet triggered.
    pub fn new() -> Self {
        Shutdown {
            tx: Arc::new(watch::channel(false).0),
        }
    }

    /// A signal triggered by Ctrl-C or SIGTERM (a task on the current runtime waits for them).
    pub fn on_signals() -> Self {
        let shutdown = Shutdown::new();
        let trigger = shutdown.clone();
        tokio::spawn(async move {
            signal().await;
            tracing::info!("shutdown signal received");
            trigger.trigger();
        });
        shutdown
    }

    /// Triggers the signal (again: no effect).
    pub fn trigger(&self) {
        self.tx.send_replace(true);
    }

    /// Whether it has been triggered.
    pub fn is_triggered(&self) -> bool {
        *self.tx.borrow()
    }

    /// Resolves once the signal is triggered (at once if it has been).
    pub fn wait(&self) -> impl Future<Output = ()> + Send + 'static {
        let mut rx = self.tx.subscribe();
        // The future keeps the sender alive, so it resolves only when triggered.
        let sender = Arc::clone(&self.tx);
        async move {
            let _ = rx.wait_for(|triggered| *triggered).await;
            drop(sender);
        }
    }
}

/// Resolves on Ctrl-C or SIGTERM.
async fn signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn every_waiter_wakes_when_triggered_and_late_ones_at_once() {
        let shutdown = Shutdown::new();
        let waiters: Vec<_> = (0..3).map(|_| tokio::spawn(shutdown.wait())).collect();
        assert!(!shutdown.is_triggered());
        shutdown.clone().trigger();
        for w in waiters {
            w.await.unwrap();
        }
        shutdown.wait().await;
        assert!(shutdown.is_triggered());
    }
}
