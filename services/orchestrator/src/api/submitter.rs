//! Who submitted a run, as the run scheduler tells submitters apart (round robin across
//! them): the caller's bearer token when it sends one (`authorization: Bearer TOKEN`, as an
//! HTTP header or gRPC metadata), else its peer IP address, else `anonymous`.
//!
//! A token is never kept: the key is `token:` and the first 128 bits of its SHA-256, in hex.
//! The key is stored with the run (so a resumed run keeps its place) and never shown to
//! callers.

use std::fmt;
use std::net::IpAddr;

use sha2::{Digest, Sha256};
use tpmddn_proto::serving::rate_limit::bearer_token_of;

/// A submitter's key: `token:<32 hex digits>`, `ip:<address>` or `anonymous` (at most 64
/// bytes).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Submitter(String);

/// The key of a caller that sent no token and whose address is not known.
pub const ANONYMOUS: &str = "anonymous";

impl Submitter {
    /// The submitter of a request with `authorization` (the header's or metadata's value, if
    /// any) from `peer` (if known): a bearer token's hash first, then the peer's IP address
    /// (IPv4-mapped IPv6 addresses as IPv4), then `anonymous`. An `authorization` value that is
    /// not `Bearer TOKEN` (scheme case-insensitive, non-empty token) is ignored.
    pub fn of(authorization: Option<&[u8]>, peer: Option<IpAddr>) -> Submitter {
        let token = authorization
            .and_then(|value| std::str::from_utf8(value).ok())
            .and_then(bearer_token_of);
        if let Some(token) = token {
            let digest = Sha256::digest(token);
            let hex: String = digest[..16].iter().map(|b| format!("{b:02x}")).collect();
            return Submitter(format!("token:{hex}"));
        }
        match peer {
            Some(ip) => Submitter(format!("ip:{}", ip.to_canonical())),
            None => Submitter::anonymous(),
        }
    }

    /// The submitter that sent no token from an unknown address.
    pub fn anonymous() -> Submitter {
        Submitter(ANONYMOUS.to_string())
    }

    /// A key as stored with a run; empty (runs stored before submitters were kept):
    /// `anonymous`.
    pub fn from_stored(key: &str) -> Submitter {
        if key.is_empty() {
            Submitter::anonymous()
        } else {
            Submitter(key.to_string())
        }
    }

    /// The key.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for Submitter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_is_hashed_an_address_kept_and_nothing_is_anonymous() {
        let a = Submitter::of(Some(b"Bearer secret-token"), None);
        assert!(a.as_str().starts_with("token:"));
        assert_eq!(a.as_str().len(), "token:".len() + 32);
        assert!(!a.as_str().contains("secret"));
        // The same token from anywhere is the same submitter; another token is another.
        let peer: IpAddr = "10.0.0.7".parse().unwrap();
        assert_eq!(Submitter::of(Some(b"bearer  secret-token "), Some(peer)), a);
        assert_ne!(Submitter::of(Some(b"Bearer other"), None), a);
        // No token (or not a bearer one): the address, IPv4-mapped as IPv4.
        let mapped: IpAddr = "::ffff:10.0.0.7".parse().unwrap();
        assert_eq!(Submitter::of(None, Some(mapped)).as_str(), "ip:10.0.0.7");
        assert_eq!(
            Submitter::of(Some(b"Basic dXNlcg=="), Some(peer)).as_str(),
            "ip:10.0.0.7"
        );
        assert_eq!(
            Submitter::of(Some(b"Bearer "), None),
            Submitter::anonymous()
        );
        assert_eq!(Submitter::of(None, None).as_str(), "anonymous");
        assert_eq!(Submitter::from_stored(""), Submitter::anonymous());
        assert_eq!(Submitter::from_stored(a.as_str()), a);
    }
}
