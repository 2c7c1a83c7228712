//! The guards of `tpmddn serve`: one set of flags (each with its `TPMDDN_*` variable), given
//! before or after the service's name, that become the [`ServeSettings`] of every server the
//! command starts; and the one [`Shutdown`] signal they all stop on.

use anyhow::Context;
use clap::Args;
use std::time::Duration;

use tpmddn_proto::serving::{ServeSettings, Shutdown, TokenRate};

/// Limits of every server of `tpmddn serve` (gRPC, REST and metrics).
#[derive(Debug, Clone, Args)]
pub struct GuardArgs {
    /// Longest a request may take to its response headers (`250ms`, `30s`, `10m`, or seconds);
    /// a gRPC caller's shorter `grpc-timeout` wins; streams that have started are not cut.
    #[arg(
        long,
        global = true,
        env = "TPMDDN_REQUEST_TIMEOUT",
        default_value = "60s",
        value_parser = crate::serve_cmd::parse_duration
    )]
    request_timeout: Duration,
    /// Longest an HTTP client may take to send a request's headers; also how long an idle
    /// keep-alive connection is kept.
    #[arg(
        long,
        global = true,
        env = "TPMDDN_HEADER_READ_TIMEOUT",
        default_value = "10s",
        value_parser = crate::serve_cmd::parse_duration
    )]
    header_read_timeout: Duration,
    /// Most connections each listener holds open; more are closed when accepted.
    #[arg(
        long,
        global = true,
        env = "TPMDDN_MAX_CONNECTIONS",
        default_value_t = 4096
    )]
    max_connections: usize,
    /// Most requests in flight per server; more are shed at once (gRPC UNAVAILABLE, HTTP 503,
    /// with a retry-after of one second).
    #[arg(
        long,
        global = true,
        env = "TPMDDN_MAX_IN_FLIGHT",
        default_value_t = 512
    )]
    max_in_flight: usize,
    /// Largest request (a gRPC message or a REST body), bytes; over it: RESOURCE_EXHAUSTED /
    /// 413. Unset: 64 MiB for the services that carry frames, 16 MiB for the episodes API and
    /// the leaderboard.
    #[arg(long, global = true, env = "TPMDDN_MAX_REQUEST_BYTES")]
    max_request_bytes: Option<usize>,
    /// Requests a second allowed to each bearer token (`authorization: Bearer TOKEN`); 0: no
    /// limit. Over it: RESOURCE_EXHAUSTED / 429 with a retry-after.
    #[arg(
        long,
        global = true,
        env = "TPMDDN_TOKEN_RATE",
        default_value_t = 1000.0
    )]
    token_rate: f64,
    /// Requests a bearer token may send at once, beyond its rate.
    #[arg(
        long,
        global = true,
        env = "TPMDDN_TOKEN_BURST",
        default_value_t = 2000
    )]
    token_burst: u32,
    /// How long calls and episodes in flight may take to finish after Ctrl-C or SIGTERM.
    #[arg(
        long,
        global = true,
        env = "TPMDDN_SHUTDOWN_GRACE",
        default_value = "30s",
        value_parser = crate::serve_cmd::parse_duration
    )]
    shutdown_grace: Duration,
}

impl GuardArgs {
    /// The settings of a server whose requests are at most `default_request_bytes` unless
    /// `--max-request-bytes` says otherwise; out-of-range values are errors naming the flag.
    pub fn settings(&self, default_request_bytes: usize) -> anyhow::Result<ServeSettings> {
        let token_rate = if self.token_rate == 0.0 {
            None
        } else {
            Some(TokenRate {
                per_second: self.token_rate,
                burst: self.token_burst,
            })
        };
        let settings = ServeSettings {
            request_timeout: self.request_timeout,
            header_read_timeout: self.header_read_timeout,
            max_connections: self.max_connections,
            max_in_flight: self.max_in_flight,
            max_request_bytes: self.max_request_bytes.unwrap_or(default_request_bytes),
            token_rate,
            shutdown_grace: self.shutdown_grace,
        };
        settings.validate().context("the serve limits")?;
        Ok(settings)
    }
}

/// What every server of one `tpmddn serve` shares: its settings and the shutdown signal.
#[derive(Debug, Clone)]
pub struct Serving {
    /// The settings of servers carrying frames (simulator, mapping, planner, decision,
    /// metrics).
    pub settings: ServeSettings,
    /// The settings of the API servers (episodes API, leaderboard).
    pub api_settings: ServeSettings,
    /// Triggered by Ctrl-C or SIGTERM.
    pub shutdown: Shutdown,
}

impl Serving {
    /// The settings of `guards`, and a signal triggered by Ctrl-C or SIGTERM (call on the
    /// runtime that serves).
    pub fn new(guards: &GuardArgs) -> anyhow::Result<Serving> {
        Ok(Serving {
            settings: guards.settings(tpmddn_proto::MAX_MESSAGE_BYTES)?,
            api_settings: guards.settings(tpmddn_proto::serving::API_MAX_REQUEST_BYTES)?,
            shutdown: Shutdown::on_signals(),
        })
    }
}
