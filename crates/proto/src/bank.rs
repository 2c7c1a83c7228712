//! `tpmddn.v1.MemoryBankInfo`: which memory bank a service works on. [`bank_info_service`]
//! serves a bank's identity; [`bank_identity_of`] asks a server for it, and
//! [`check_same_bank`] refuses a service that works on another bank than the caller's.

use tonic::{Request, Response, Status};
use tpmddn_core::CoreError;

use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::status::error_from_status;
use crate::v1 as pb;
use crate::v1::memory_bank_info_server::{MemoryBankInfo, MemoryBankInfoServer};

/// Fully-qualified gRPC name of the service (`tpmddn.v1.MemoryBankInfo`).
pub const BANK_INFO_SERVICE_NAME: &str = pb::memory_bank_info_server::SERVICE_NAME;

/// A memory bank's identity as served.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BankIdentity {
    /// The bank's id (`bank-` and 32 hex digits).
    pub bank_id: String,
    /// `sqlite` or `postgres`.
    pub dialect: String,
}

#[derive(Debug, Clone)]
struct BankInfoGrpc(BankIdentity);

#[tonic::async_trait]
impl MemoryBankInfo for BankInfoGrpc {
    async fn get_bank_identity(
        &self,
        _: Request<pb::GetBankIdentityRequest>,
    ) -> Result<Response<pb::GetBankIdentityResponse>, Status> {
        Ok(Response::new(pb::GetBankIdentityResponse {
            bank_id: self.0.bank_id.clone(),
            dialect: self.0.dialect.clone(),
        }))
    }
}

/// The tonic service answering `identity`.
pub fn bank_info_service(identity: BankIdentity) -> MemoryBankInfoServer<impl MemoryBankInfo> {
    MemoryBankInfoServer::new(BankInfoGrpc(identity))
}

/// The identity of the bank of the server at `endpoint`; `Unavailable` when it cannot be
/// reached, `FailedPrecondition` when it serves no `MemoryBankInfo` (an older server, or one
/// without a bank).
pub async fn bank_identity_of(endpoint: &str) -> Result<BankIdentity, CoreError> {
    let channel = grpc_endpoint(endpoint)?.connect_lazy();
    let client = pb::memory_bank_info_client::MemoryBankInfoClient::new(channel);
    let answer = CallPolicy::default()
        .unary(
            "MemoryBankInfo/GetBankIdentity",
            Safety::Idempotent,
            &client,
            pb::GetBankIdentityRequest {},
            |mut c, r| async move { c.get_bank_identity(r).await },
        )
        .await
        .map_err(|s| {
            if s.code() == tonic::Code::Unimplemented {
                CoreError::new(
                    tpmddn_core::ErrorKind::FailedPrecondition,
                    format!("{endpoint} does not say which memory bank it uses"),
                )
            } else {
                error_from_status(&s)
            }
        })?
        .into_inner();
    Ok(BankIdentity {
        bank_id: answer.bank_id,
        dialect: answer.dialect,
    })
}

/// Checks that the `what` service at `endpoint` works on the bank `mine`; else
/// `FailedPrecondition` naming both banks.
pub async fn check_same_bank(what: &str, endpoint: &str, mine: &str) -> Result<(), CoreError> {
    let theirs = bank_identity_of(endpoint).await?;
    if theirs.bank_id != mine {
        return Err(CoreError::new(
            tpmddn_core::ErrorKind::FailedPrecondition,
            format!(
                "the {what} service at {endpoint} works on memory bank {} ({}), this one on {mine}: \
                 an episode's state would be split between them; give both the same --database-url",
                theirs.bank_id, theirs.dialect
            ),
        ));
    }
    Ok(())
}
