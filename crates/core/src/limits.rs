//! The bounds every request field is checked against, and the checks that name the field.
//!
//! Each service's adapters (gRPC `TryFrom`, REST bodies) check the fields they take against
//! these maxima before any work is done, so that no single request can make a service
//! allocate without bound. Lengths of text are in bytes of UTF-8; list bounds count items.
//! Service-specific bounds (image size, panorama views, frames in one call) live beside the
//! service's own validation and are documented there; the ones shared by several APIs are here.
//!
//! A failed check is [`ErrorKind::InvalidArgument`](crate::ErrorKind::InvalidArgument) with a
//! message that starts with the field's path (`label: at most 256 bytes, got 60000000`).

use crate::CoreError;

/// Longest id (session, run, episode, request id, participant), bytes.
pub const MAX_ID_BYTES: usize = 128;

/// Longest name or label (a run's label, a method name, a backend or model name), bytes.
pub const MAX_LABEL_BYTES: usize = 256;

/// Longest natural-language text (an instruction, a subtask, a demand), bytes.
pub const MAX_TEXT_BYTES: usize = 8 * 1024;

/// Longest house JSON, bytes (the largest ProcTHOR houses are about 1 MB).
pub const MAX_HOUSE_JSON_BYTES: usize = 8 * 1024 * 1024;

/// Most episode ids in one request (the largest split has 2,000 episodes).
pub const MAX_EPISODE_IDS: usize = 10_000;

/// Most repeats of each episode in one run.
pub const MAX_REPEATS: u32 = 100;

/// Largest step budget of one episode (Len_max; the paper's is 50, the long split's 150).
pub const MAX_STEPS: u32 = 10_000;

/// Largest page of a listing.
pub const MAX_PAGE_SIZE: u32 = 1_000;

/// Checks that `value` is at most `max` bytes long.
pub fn check_len(field: &str, value: &str, max: usize) -> Result<(), CoreError> {
    if value.len() > max {
        return Err(CoreError::invalid_argument(format!(
            "{field}: at most {max} bytes, got {}",
            value.len()
        )));
    }
    Ok(())
}

/// Checks that a list `field` of `len` items has at most `max`.
pub fn check_items(field: &str, len: usize, max: usize) -> Result<(), CoreError> {
    if len > max {
        return Err(CoreError::invalid_argument(format!(
            "{field}: at most {max} items, got {len}"
        )));
    }
    Ok(())
}

/// Checks that `value` is at most `max`.
pub fn check_at_most(field: &str, value: u64, max: u64) -> Result<(), CoreError> {
    if value > max {
        return Err(CoreError::invalid_argument(format!(
            "{field}: at most {max}, got {value}"
        )));
    }
    Ok(())
}

/// Checks that every string of `values` is at most `max_bytes` long and that there are at most
/// `max_items` (a list of ids or names); an item's message names its index (`episode_ids[3]`).
pub fn check_strings(
    field: &str,
    values: &[String],
    max_items: usize,
    max_bytes: usize,
) -> Result<(), CoreError> {
    check_items(field, values.len(), max_items)?;
    for (i, v) in values.iter().enumerate() {
        check_len(&format!("{field}[{i}]"), v, max_bytes)?;
    }
    Ok(())
}

/// A fresh unguessable id: `prefix`, `-` and 32 hex digits of 128 bits from the operating
/// system's random source (for session ids and session tokens, which grant access to what
/// they name).
pub fn unguessable_id(prefix: &str) -> Result<String, CoreError> {
    let mut bytes = [0u8; 16];
    getrandom::fill(&mut bytes)
        .map_err(|e| CoreError::internal(format!("the random source failed: {e}")))?;
    Ok(format!("{prefix}-{}", hex(&bytes)))
}

/// `bytes` as lower-case hex digits, two a byte.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_check_names_its_field_and_the_bound() {
        let e = check_len("label", &"x".repeat(300), MAX_LABEL_BYTES).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::InvalidArgument);
        assert_eq!(e.message, "label: at most 256 bytes, got 300");
        assert!(check_len("label", "ok", MAX_LABEL_BYTES).is_ok());
        let e = check_items("dataset.episode_ids", 10_001, MAX_EPISODE_IDS).unwrap_err();
        assert_eq!(
            e.message,
            "dataset.episode_ids: at most 10000 items, got 10001"
        );
        let e = check_at_most("repeats", 4_294_967_295, MAX_REPEATS.into()).unwrap_err();
        assert_eq!(e.message, "repeats: at most 100, got 4294967295");
        let ids = vec!["a".to_string(), "b".repeat(129)];
        let e = check_strings("episode_ids", &ids, 10, MAX_ID_BYTES).unwrap_err();
        assert_eq!(e.message, "episode_ids[1]: at most 128 bytes, got 129");
    }

    #[test]
    fn unguessable_ids_are_128_bits_of_hex_and_differ() {
        let a = unguessable_id("s").unwrap();
        let b = unguessable_id("s").unwrap();
        assert_ne!(a, b);
        assert_eq!(a.len(), 2 + 32);
        assert!(a.starts_with("s-"));
        assert!(a[2..].chars().all(|c| c.is_ascii_hexdigit()));
    }
}
