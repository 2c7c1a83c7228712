//! A demand's text split for matching against object knowledge: what is wanted, its
//! preference, and the phrases it negates.

use super::with_preference;

/// A demand's text prepared for matching against object knowledge: what is wanted, the part
/// of it that states the preference, and what is explicitly not wanted ("rather than paper",
/// "not a lamp", "without using the hob").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QueryParts {
    /// The text without its negated phrases.
    pub positive: String,
    /// The preference of the positive text (the whole positive text when it has none).
    pub preference: String,
    /// The negated phrases, without their negation words.
    pub negatives: Vec<String>,
}

/// Words that negate what follows them (up to the next comma, dash or sentence end).
const NEGATIONS: &[&str] = &[
    "rather than",
    "instead of",
    "other than",
    "anything but",
    "anywhere but",
    "apart from",
    "not",
    "no",
    "without",
    "nothing",
    "never",
    "isn't",
    "aren't",
    "don't",
    "doesn't",
    "won't",
    "can't",
];

/// Splits `text` into [`QueryParts`].
pub fn query_parts(text: &str) -> QueryParts {
    // ASCII lowercase keeps byte offsets valid in `text`.
    let lower = text.to_ascii_lowercase();
    let bytes = lower.as_bytes();
    // Negated spans: [start of the negation word, end of the phrase).
    let mut spans: Vec<(usize, usize, usize)> = Vec::new();
    let mut i = 0;
    while i < lower.len() {
        let at_word = i == 0 || !bytes[i - 1].is_ascii_alphanumeric() && bytes[i - 1] != b'\'';
        let found = if at_word {
            NEGATIONS.iter().find(|n| {
                lower[i..].starts_with(**n)
                    && lower[i + n.len()..]
                        .chars()
                        .next()
                        .is_none_or(|c| !c.is_alphanumeric() && c != '\'')
            })
        } else {
            None
        };
        match found {
            Some(n) => {
                let phrase_start = i + n.len();
                let rest = &lower[phrase_start..];
                let end = rest
                    .find([',', ';', '.', '!', '?', '(', ')', '\u{2014}', '\u{2013}'])
                    .map_or(lower.len(), |e| phrase_start + e);
                spans.push((i, phrase_start, end));
                i = end.max(i + 1);
            }
            None => {
                i += lower[i..].chars().next().map_or(1, char::len_utf8);
            }
        }
    }
    let mut positive = String::new();
    let mut last = 0;
    let mut negatives = Vec::new();
    for (start, phrase, end) in &spans {
        positive.push_str(&text[last..*start]);
        positive.push(' ');
        let neg = text[*phrase..*end]
            .trim()
            .trim_matches(|c: char| !c.is_alphanumeric());
        if neg.chars().any(char::is_alphanumeric) {
            negatives.push(neg.to_string());
        }
        last = *end;
    }
    positive.push_str(&text[last..]);
    let positive: String = positive
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace(" ,", ",")
        .trim_matches(|c: char| c == ',' || c == ' ' || c == '-')
        .to_string();
    let positive = if positive.chars().any(char::is_alphanumeric) {
        positive
    } else {
        text.trim().to_string()
    };
    let clause = with_preference(positive.clone());
    let preference = if clause.preference.is_empty() {
        positive.clone()
    } else {
        clause.preference
    };
    QueryParts {
        positive,
        preference,
        negatives,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negated_phrases_are_set_apart() {
        let q = query_parts("wipe up the spilled juice with a rag I can wash, rather than paper");
        assert_eq!(
            q.positive,
            "wipe up the spilled juice with a rag I can wash"
        );
        assert_eq!(q.preference, "with a rag I can wash");
        assert_eq!(q.negatives, vec!["paper"]);
        let q =
            query_parts("fill an empty corner with a tall piece standing on the floor, not a lamp");
        assert_eq!(q.negatives, vec!["a lamp"]);
        let q = query_parts("get some light from something that doesn't need electricity");
        assert_eq!(q.positive, "get some light from something that");
        assert_eq!(q.negatives, vec!["need electricity"]);
        let q = query_parts("read a novel");
        assert_eq!(q.positive, "read a novel");
        assert_eq!(q.preference, "read a novel");
        assert!(q.negatives.is_empty());
        // "know" is not "no"; a text that is all negation keeps its words.
        assert!(query_parts("I know the way").negatives.is_empty());
        assert_eq!(query_parts("not now").positive, "not now");
    }
}
