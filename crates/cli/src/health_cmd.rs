//! `tpmddn health`: ask a server's gRPC health service (`grpc.health.v1.Health/Check`) whether
//! it is serving, and print which memory bank it works on when it says
//! (`tpmddn.v1.MemoryBankInfo`). Exit status 0 when it is serving: container healthchecks run
//! this.

use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use tonic_health::ServingStatus;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_client::HealthClient;

/// `health` arguments.
#[derive(Debug, Args)]
pub struct HealthArgs {
    /// The server (`host:port` or `http://host:port`).
    #[arg(long, env = "TPMDDN_HEALTH_ADDR", default_value = "127.0.0.1:50051")]
    pub addr: String,
    /// The fully-qualified service to ask about (e.g. `tpmddn.v1.Mapping`); empty: the whole
    /// server.
    #[arg(long, default_value = "")]
    pub service: String,
    /// Give up after this many seconds (connecting and asking).
    #[arg(long, default_value_t = 3.0)]
    pub timeout_s: f64,
}

/// The endpoint URI of `addr` (`http://` added when it has no scheme).
pub(crate) fn endpoint_uri(addr: &str) -> String {
    if addr.contains("://") {
        addr.to_string()
    } else {
        format!("http://{addr}")
    }
}

/// Asks `addr` for the health of `service`; the status it reports.
pub(crate) async fn check(
    addr: &str,
    service: &str,
    timeout: Duration,
) -> anyhow::Result<ServingStatus> {
    let uri = endpoint_uri(addr);
    let endpoint = tonic::transport::Endpoint::from_shared(uri.clone())
        .with_context(|| format!("bad address {addr:?}"))?
        .connect_timeout(timeout)
        .timeout(timeout);
    let channel = endpoint
        .connect()
        .await
        .with_context(|| format!("connecting to {uri}"))?;
    let response = HealthClient::new(channel)
        .check(HealthCheckRequest {
            service: service.to_string(),
        })
        .await
        .map_err(|s| anyhow::anyhow!("{}: {}", s.code(), s.message()))
        .with_context(|| format!("asking {uri} for the health of {service:?}"))?;
    let status = response.into_inner().status;
    Ok(match status {
        1 => ServingStatus::Serving,
        2 => ServingStatus::NotServing,
        _ => ServingStatus::Unknown,
    })
}

/// Runs `tpmddn health`: prints the status; an error unless it is SERVING.
pub fn run(args: HealthArgs) -> anyhow::Result<()> {
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        bail!("--timeout-s must be a positive number of seconds");
    }
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let runtime = crate::current_thread_runtime()?;
    let (status, bank) = runtime.block_on(async {
        let status = tokio::time::timeout(timeout, check(&args.addr, &args.service, timeout))
            .await
            .with_context(|| format!("no answer from {} within {timeout:?}", args.addr))??;
        // Which memory bank it works on, when it has one and says so.
        let uri = endpoint_uri(&args.addr);
        let bank = tokio::time::timeout(timeout, tpmddn_proto::bank::bank_identity_of(&uri))
            .await
            .ok()
            .and_then(Result::ok);
        anyhow::Ok((status, bank))
    })?;
    match status {
        ServingStatus::Serving => {
            println!("SERVING");
            if let Some(bank) = bank {
                println!("memory bank {} ({})", bank.bank_id, bank.dialect);
            }
            Ok(())
        }
        other => bail!("{} reports {other}", args.addr),
    }
}
