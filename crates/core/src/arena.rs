//! The Arena's domain: participants with their bearer tokens, and evaluations of outside agents
//! with every episode's record (and so its actions) kept, so the leaderboard can replay-verify
//! them.
//!
//! A token is shown once, when it is made; the store keeps only its SHA-256. Records and
//! aggregates are JSON text written and read by the Arena service (their types live in the
//! bench crate). Times are milliseconds since the Unix epoch.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::CoreError;
use crate::limits::hex;

/// Longest participant name, in characters.
pub const MAX_PARTICIPANT_NAME_CHARS: usize = 64;

/// Longest bearer token accepted, in bytes (a token made here is 67).
pub const MAX_TOKEN_BYTES: usize = 128;

/// Checks a participant's (or an agent's) name: 1 to [`MAX_PARTICIPANT_NAME_CHARS`]
/// characters, no control characters and no bidirectional overrides or isolates (which could
/// make a name display as another), no leading or trailing space. The error names `field`.
pub fn check_display_name(field: &str, name: &str) -> Result<(), CoreError> {
    let chars = name.chars().count();
    if chars == 0 || chars > MAX_PARTICIPANT_NAME_CHARS {
        return Err(CoreError::invalid_argument(format!(
            "{field}: 1 to {MAX_PARTICIPANT_NAME_CHARS} characters, got {chars}"
        )));
    }
    if name.trim() != name {
        return Err(CoreError::invalid_argument(format!(
            "{field}: no leading or trailing spaces"
        )));
    }
    if let Some(c) = name.chars().find(|&c| c.is_control() || is_bidi_control(c)) {
        return Err(CoreError::invalid_argument(format!(
            "{field}: character U+{:04X} is not allowed (control or bidirectional override)",
            c as u32
        )));
    }
    Ok(())
}

/// Whether `c` is a Unicode bidirectional formatting character (embeddings, overrides,
/// isolates, marks).
fn is_bidi_control(c: char) -> bool {
    matches!(
        c,
        '\u{061C}' | '\u{200E}' | '\u{200F}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}'
    )
}

/// A fresh bearer token: `tp-` and 64 hex digits of 256 bits from the operating system's
/// random source.
pub fn new_token() -> Result<String, CoreError> {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes)
        .map_err(|e| CoreError::internal(format!("the random source failed: {e}")))?;
    Ok(format!("tp-{}", hex(&bytes)))
}

/// The hash a store keeps of `token`: SHA-256, 64 lower-case hex digits.
pub fn token_hash(token: &str) -> String {
    hex(&Sha256::digest(token.as_bytes()))
}

/// A participant as listed (never with its token).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Participant {
    /// The name shown on the leaderboard.
    pub name: String,
    /// When it was added, ms since the Unix epoch.
    pub created_ms: i64,
    /// When its token was revoked, ms since the Unix epoch; `None` while it is valid.
    pub revoked_ms: Option<i64>,
}

/// Where participants and their token hashes are kept.
#[async_trait]
pub trait ParticipantStore: Send + Sync {
    /// Adds participant `name` with the hash of its token; `AlreadyExists` when the name is
    /// taken (revoked names included).
    async fn add_participant(
        &self,
        name: &str,
        token_hash: &str,
        now_ms: i64,
    ) -> Result<Participant, CoreError>;
    /// Revokes `name`'s token; `NotFound` for an unknown name. Revoking twice keeps the first
    /// time.
    async fn revoke_participant(&self, name: &str, now_ms: i64) -> Result<Participant, CoreError>;
    /// Every participant, by name.
    async fn list_participants(&self) -> Result<Vec<Participant>, CoreError>;
    /// The participant whose valid (not revoked) token has `token_hash`; `None` otherwise.
    async fn participant_for_token(&self, token_hash: &str) -> Result<Option<String>, CoreError>;
}

/// An evaluation as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRow {
    /// Its id (`ev-` and 32 hex digits).
    pub evaluation_id: String,
    /// Who started it.
    pub participant: String,
    /// The agent's name.
    pub agent_name: String,
    /// The phase.
    pub phase: String,
    /// The split.
    pub split: String,
    /// The episode ids, in order.
    pub episode_ids: Vec<String>,
    /// When it was started, ms since the Unix epoch.
    pub created_ms: i64,
    /// The aggregate measures (JSON), once every episode was scored.
    pub metrics_json: Option<String>,
    /// When it ended, ms since the Unix epoch.
    pub finished_ms: Option<i64>,
}

/// One scored episode of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationEpisodeRow {
    /// The episode's position in the evaluation, from 0.
    pub index: u32,
    /// The dataset episode id.
    pub episode_id: String,
    /// The scored record with its actions (JSON).
    pub record_json: String,
}

/// Where evaluations and their scored episodes are kept.
#[async_trait]
pub trait EvaluationStore: Send + Sync {
    /// Stores a new evaluation; `AlreadyExists` for a taken id.
    async fn create_evaluation(&self, row: &EvaluationRow) -> Result<(), CoreError>;
    /// Stores episode `index`'s record; `AlreadyExists` when that index was stored already,
    /// `NotFound` for an unknown evaluation.
    async fn record_evaluation_episode(
        &self,
        evaluation_id: &str,
        episode: &EvaluationEpisodeRow,
    ) -> Result<(), CoreError>;
    /// Ends an evaluation with its aggregate; `NotFound` for an unknown evaluation.
    async fn finish_evaluation(
        &self,
        evaluation_id: &str,
        metrics_json: &str,
        now_ms: i64,
    ) -> Result<(), CoreError>;
    /// An evaluation, or `None`.
    async fn evaluation(&self, evaluation_id: &str) -> Result<Option<EvaluationRow>, CoreError>;
    /// An evaluation's scored episodes, by index.
    async fn evaluation_episodes(
        &self,
        evaluation_id: &str,
    ) -> Result<Vec<EvaluationEpisodeRow>, CoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_with_controls_or_overrides_are_refused_and_plain_ones_kept() {
        assert!(check_display_name("name", "AWMSystem (paper authors)").is_ok());
        assert!(check_display_name("name", "Équipe ナビ").is_ok());
        let e = check_display_name("name", "evil\u{202E}rohtua").unwrap_err();
        assert!(e.message.contains("U+202E"), "{}", e.message);
        assert!(check_display_name("name", "a\nb").is_err());
        assert!(check_display_name("name", "").is_err());
        assert!(check_display_name("name", " padded").is_err());
        assert!(check_display_name("name", &"x".repeat(65)).is_err());
        assert!(check_display_name("name", &"x".repeat(64)).is_ok());
    }

    #[test]
    fn tokens_are_fresh_256_bit_and_hashed_to_sha256() {
        let a = new_token().unwrap();
        let b = new_token().unwrap();
        assert_ne!(a, b);
        assert_eq!(a.len(), 67);
        assert!(a.starts_with("tp-"));
        // SHA-256 of "abc", the FIPS 180-2 test vector.
        assert_eq!(
            token_hash("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_ne!(token_hash(&a), token_hash(&b));
    }
}
