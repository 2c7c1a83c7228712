//! The embedded BreakLLM's parser: an instruction split into its clauses, each clause split
//! into a basic requirement and a task preference.
//!
//! Sentences end at `.`, `;`, `!`, `?` and new lines; a colon introducing a list drops what
//! comes before it ("Here is what I need: ..."). Inside a sentence, the pieces between commas
//! and the connectives `and`, `then`, `also`, `plus` open a new clause when they start with a
//! discourse marker (`after that`, `to finish`, `while you are at it`...), after `then`,
//! `also` or `plus`, or — after a comma — with an imperative verb or a speaker (`I`, `we`...).
//! Other pieces continue the clause (a list such as "seating, lamps and a rug"). Short
//! verbless lead-ins ("Right away,") are dropped, "Before A, B" is put in the order it asks
//! for, and "Get the home ready by doing A, then doing B" loses its preamble. The preference
//! is the part of a clause from the first of `with`, `using`, `by`, `that`, `which`,
//! `preferably`, `ideally`, `featuring`, `including`, `where`, `while`.
//!
//! The word lists are in `words`; a demand's negated phrases are set apart in `query`.

mod query;
mod words;

pub use query::{QueryParts, query_parts};
use words::{
    FILLER, MODALS, ORDERING, PREFERENCE_MARKERS, SUBJECTS, SUBORDINATORS, VERBS, WEAK_MARKERS,
};

/// One clause of an instruction.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Clause {
    /// The clause, trimmed, without leading ordering words.
    pub text: String,
    /// The basic requirement (the clause up to the preference marker).
    pub requirement: String,
    /// The task preference (from the marker on); empty when the clause has none.
    pub preference: String,
}

/// The clauses of `instruction`, in the order they are to be done; empty for a blank one.
pub fn split_instruction(instruction: &str) -> Vec<Clause> {
    let mut out = Vec::new();
    for sentence in sentences(instruction) {
        let sentence = after_colon(&sentence);
        for part in ordered(sentence) {
            let clauses = drop_lead_ins(clauses_of(&part));
            for clause in strip_gerund_preamble(clauses) {
                let text = tidy(&clause);
                if text.chars().any(char::is_alphanumeric) {
                    out.push(with_preference(text));
                }
            }
        }
    }
    out
}

/// `instruction` cut at sentence ends (not at a decimal point).
fn sentences(instruction: &str) -> Vec<String> {
    let chars: Vec<char> = instruction.chars().collect();
    let mut out = Vec::new();
    let mut cur = String::new();
    for (i, &c) in chars.iter().enumerate() {
        let decimal = c == '.'
            && i > 0
            && chars[i - 1].is_ascii_digit()
            && chars.get(i + 1).is_some_and(char::is_ascii_digit);
        if matches!(c, '.' | ';' | '!' | '?' | '\n') && !decimal {
            out.push(std::mem::take(&mut cur));
        } else {
            cur.push(c);
        }
    }
    out.push(cur);
    out.into_iter()
        .map(|s| s.split_whitespace().collect::<Vec<_>>().join(" "))
        .filter(|s| !s.is_empty())
        .collect()
}

/// The part after a colon that introduces a list ("Here is what I need: ..."), or `sentence`.
fn after_colon(sentence: &str) -> &str {
    match sentence.split_once(':') {
        Some((_, rest)) if rest.chars().any(char::is_alphanumeric) => rest.trim(),
        _ => sentence,
    }
}

/// "Before A, B" becomes [B, A]; "After A, B" stays [A, B] without its "after" — when A is an
/// action ("before you go to sleep", "after cooking dinner"), not a marker ("after that").
fn ordered(sentence: &str) -> Vec<String> {
    let lower = sentence.to_ascii_lowercase();
    for (word, swap) in [("before ", true), ("after ", false)] {
        if lower.starts_with(word)
            && let Some(comma) = sentence.find(',')
        {
            let first = strip_leading(sentence[word.len()..comma].trim(), &["you ", "i ", "we "]);
            if !starts_with_action(&first) {
                continue;
            }
            let second = sentence[comma + 1..].trim().to_string();
            return if swap {
                vec![second, first]
            } else {
                vec![first, second]
            };
        }
    }
    vec![sentence.to_string()]
}

/// Removes one of `prefixes` (lowercase) from the start of `s`, ASCII case-insensitively.
fn strip_leading(s: &str, prefixes: &[&str]) -> String {
    let lower = s.to_ascii_lowercase();
    for p in prefixes {
        if lower.starts_with(p) {
            return s[p.len()..].trim_start().to_string();
        }
    }
    s.to_string()
}

/// The first word of `text`, lowercase, without surrounding punctuation.
fn first_word(text: &str) -> String {
    text.split_whitespace()
        .next()
        .unwrap_or("")
        .replace('\u{2019}', "'")
        .to_lowercase()
        .trim_matches(|c: char| !c.is_alphanumeric() && c != '\'')
        .to_string()
}

/// Whether `word` is an imperative verb of [`VERBS`].
fn is_verb(word: &str) -> bool {
    VERBS.contains(&word)
}

/// Whether `word` is the -ing form of a verb of [`VERBS`] (`catching`, `making`, `sitting`).
fn is_gerund(word: &str) -> bool {
    let Some(stem) = word.strip_suffix("ing") else {
        return false;
    };
    if stem.len() < 2 {
        return false;
    }
    let b = stem.as_bytes();
    let doubled = b.len() >= 2 && b[b.len() - 1] == b[b.len() - 2];
    is_verb(stem) || is_verb(&format!("{stem}e")) || (doubled && is_verb(&stem[..stem.len() - 1]))
}

/// Whether `text` starts with an action: a verb, its -ing form, or a speaker.
fn starts_with_action(text: &str) -> bool {
    let w = first_word(text);
    is_verb(&w) || is_gerund(&w) || SUBJECTS.contains(&w.as_str())
}

/// The pieces of a sentence between commas and the connectives `and`, `then`, `also`,
/// `plus`, each with the separator before it (`""` for the first).
fn pieces(sentence: &str) -> Vec<(String, String)> {
    let mut pieces: Vec<(String, String)> = vec![(String::new(), String::new())];
    for w in sentence.split(' ').filter(|w| !w.is_empty()) {
        let (core, comma) = match w.strip_suffix(',') {
            Some(c) => (c, true),
            None => (w, false),
        };
        let lw = core.to_ascii_lowercase();
        let connective = matches!(lw.as_str(), "and" | "then" | "also" | "plus");
        // "something I can also check": after a modal, `also`/`then` are adverbs.
        let after_modal = pieces.last().is_some_and(|(_, text)| {
            let last = text.rsplit(' ').next().unwrap_or("").to_ascii_lowercase();
            MODALS.contains(&last.as_str())
        });
        let connective = connective && !(lw != "and" && after_modal);
        if let Some((_, text)) = pieces.last_mut() {
            if connective && !text.is_empty() {
                pieces.push((lw, String::new()));
            } else {
                if !text.is_empty() {
                    text.push(' ');
                }
                text.push_str(core);
            }
        }
        if comma {
            pieces.push((",".to_string(), String::new()));
        }
    }
    pieces
        .into_iter()
        .map(|(sep, text)| (sep, text.trim().to_string()))
        .filter(|(_, text)| !text.is_empty())
        .collect()
}

/// The clauses of one sentence: a piece opens a new clause after `then`, `also`, `plus` or a
/// discourse marker; after a comma also when it starts with a verb or a speaker; after a bare
/// `and` only with a marker ("and finally"). Other pieces continue the clause before them.
fn clauses_of(sentence: &str) -> Vec<String> {
    let mut clauses: Vec<String> = Vec::new();
    for (sep, text) in pieces(sentence) {
        let (marker, rest) = first_words(&text);
        // "clean the floor, spraying it first and then wiping it": a weak marker before an -ing
        // verb continues a clause that does not itself start with one.
        let weak = matches!(sep.as_str(), "then" | "also" | "plus")
            || WEAK_MARKERS
                .iter()
                .any(|m| strip_word(&text.to_ascii_lowercase(), m).is_some());
        let gerund_chain = clauses.last().is_some_and(|c| gerund_led(c));
        let participle = weak && is_gerund(&first_word(&rest)) && !gerund_chain;
        let strong = (matches!(sep.as_str(), "then" | "also" | "plus") || marker) && !participle;
        let opens = clauses.is_empty()
            || strong
            || (sep == "," && {
                let w = first_word(&rest);
                is_verb(&w) || SUBJECTS.contains(&w.as_str())
            });
        if opens {
            clauses.push(text);
        } else if let Some(last) = clauses.last_mut() {
            if sep == "," {
                last.push_str(", ");
            } else {
                last.push(' ');
                last.push_str(&sep);
                last.push(' ');
            }
            last.push_str(&text);
        }
    }
    clauses
}

/// Whether clause `c` is led by an -ing verb, directly ("making toast") or after a preamble
/// ("Sort the house out by making toast").
fn gerund_led(c: &str) -> bool {
    let rest = first_words(c).1;
    is_gerund(&first_word(&rest))
        || rest
            .find(" by ")
            .is_some_and(|pos| is_gerund(&first_word(&rest[pos + 4..])))
}

/// Drops lead-ins followed by another clause: a clause of at most four words without a verb
/// ("Right away"), or a short condition ("When you get a moment", "If you can").
fn drop_lead_ins(clauses: Vec<String>) -> Vec<String> {
    let n = clauses.len();
    clauses
        .into_iter()
        .enumerate()
        .filter(|(i, c)| {
            if i + 1 >= n {
                return true;
            }
            let (_, rest) = first_words(c);
            let words: Vec<String> = rest.split_whitespace().map(first_word).collect();
            let verbless = words.len() <= 4
                && !words
                    .iter()
                    .any(|w| is_verb(w) || is_gerund(w) || SUBJECTS.contains(&w.as_str()));
            let condition = words.len() <= 6
                && words
                    .first()
                    .is_some_and(|w| SUBORDINATORS.contains(&w.as_str()));
            !(verbless || condition)
        })
        .map(|(_, c)| c)
        .collect()
}

/// "Get the home ready by catching A, then sleeping B and finally finding C": when later
/// clauses start with an -ing verb, the first clause's "... by" is a preamble and goes.
fn strip_gerund_preamble(mut clauses: Vec<String>) -> Vec<String> {
    let later_gerund = clauses
        .iter()
        .skip(1)
        .any(|c| is_gerund(&first_word(&first_words(c).1)));
    if !later_gerund {
        return clauses;
    }
    if let Some(first) = clauses.first_mut() {
        let lower = first.to_ascii_lowercase();
        if let Some(pos) = lower.find(" by ") {
            let after = &first[pos + 4..];
            if is_gerund(&first_word(after)) {
                *first = after.to_string();
            }
        }
    }
    clauses
}

/// Whether `text` starts with an ordering marker, and the rest of it (lowercase) after every
/// leading marker and filler.
fn first_words(text: &str) -> (bool, String) {
    let mut rest = text.trim().replace('\u{2019}', "'").to_lowercase();
    let mut ordering = false;
    loop {
        let before = rest.clone();
        for o in ORDERING {
            if let Some(r) = strip_word(&rest, o) {
                rest = r;
                ordering = true;
            }
        }
        for f in FILLER {
            if let Some(r) = strip_word(&rest, f) {
                rest = r;
            }
        }
        if rest == before {
            break;
        }
    }
    (ordering, rest)
}

/// `s` without the whole word(s) `w` at its start (and a comma after them).
fn strip_word(s: &str, w: &str) -> Option<String> {
    let r = s.strip_prefix(w)?;
    if r.is_empty() || r.starts_with(' ') || r.starts_with(',') {
        Some(r.trim_start_matches([',', ' ']).to_string())
    } else {
        None
    }
}

/// `clause` without leading ordering words and filler, first letter kept as written; empty
/// when nothing else is left.
fn tidy(clause: &str) -> String {
    let trimmed = clause.trim().trim_matches(|c: char| c == ',' || c == ' ');
    let (_, rest_lower) = first_words(trimmed);
    // Keep the original casing of what remains (lowercasing keeps ASCII lengths; fall back to
    // the lowercase text when the lengths differ).
    let cut = trimmed.len().saturating_sub(rest_lower.len());
    let rest = match trimmed.get(cut..) {
        Some(r) if r.to_lowercase().replace('\u{2019}', "'") == rest_lower => r,
        _ => rest_lower.as_str(),
    };
    rest.trim().trim_end_matches([',', ' ']).to_string()
}

/// A clause with its requirement and preference.
fn with_preference(text: String) -> Clause {
    let lower = text.to_lowercase();
    let mut best: Option<usize> = None;
    for m in PREFERENCE_MARKERS {
        let mut from = 0;
        while let Some(pos) = lower[from..].find(m) {
            let at = from + pos;
            let before_ok = at > 0 && lower[..at].ends_with([' ', ',']);
            let after = lower[at + m.len()..].chars().next();
            let after_ok = after.is_none_or(|c| c == ' ' || c == ',');
            if before_ok && after_ok {
                best = Some(best.map_or(at, |b: usize| b.min(at)));
                break;
            }
            from = at + m.len();
        }
    }
    match best {
        Some(at) => {
            let requirement = text[..at].trim().trim_end_matches(',').trim().to_string();
            let preference = text[at..].trim().to_string();
            if requirement.is_empty() {
                Clause {
                    requirement: text.clone(),
                    preference: String::new(),
                    text,
                }
            } else {
                Clause {
                    text,
                    requirement,
                    preference,
                }
            }
        }
        None => Clause {
            requirement: text.clone(),
            preference: String::new(),
            text,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(s: &str) -> Vec<String> {
        split_instruction(s).into_iter().map(|c| c.text).collect()
    }

    #[test]
    fn the_papers_example() {
        let c = split_instruction(
            "Organize the living space by arranging decorative items, set up a cozy entertainment corner with seating and media devices",
        );
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!(c[0].requirement, "Organize the living space");
        assert_eq!(c[0].preference, "by arranging decorative items");
        assert_eq!(c[1].requirement, "set up a cozy entertainment corner");
        assert_eq!(c[1].preference, "with seating and media devices");
    }

    #[test]
    fn ordering_words_and_connectives() {
        assert_eq!(
            texts(
                "First, make some coffee. Then find a spot to read a book, and finally tidy the bedroom."
            ),
            vec![
                "make some coffee",
                "find a spot to read a book",
                "tidy the bedroom"
            ]
        );
        assert_eq!(
            texts(
                "Prepare a light breakfast with fruit and bread, then I want to watch the news on a big screen"
            ),
            vec![
                "Prepare a light breakfast with fruit and bread",
                "I want to watch the news on a big screen"
            ]
        );
        assert_eq!(
            texts(
                "Set up a reading nook with a lamp, a soft chair, and a blanket; wash up after dinner"
            ),
            vec![
                "Set up a reading nook with a lamp, a soft chair, and a blanket",
                "wash up after dinner"
            ]
        );
    }

    #[test]
    fn before_and_after_clauses_are_ordered() {
        assert_eq!(
            texts("Before you go to sleep, set an alarm for the morning"),
            vec!["set an alarm for the morning", "go to sleep"]
        );
        assert_eq!(
            texts("After cooking dinner, relax on something comfortable"),
            vec!["cooking dinner", "relax on something comfortable"]
        );
    }

    #[test]
    fn decimals_and_blank_input() {
        assert_eq!(
            texts("Find a spot 1.5 m from the door"),
            vec!["Find a spot 1.5 m from the door"]
        );
        assert!(split_instruction("  ").is_empty());
        assert!(split_instruction(" ... ; ").is_empty());
    }

    #[test]
    fn discourse_markers_lead_ins_and_preambles() {
        assert_eq!(
            texts(
                "To begin, boil the kettle for tea; after that, find a soft seat by the window; and to finish, switch on a lamp."
            ),
            vec![
                "boil the kettle for tea",
                "find a soft seat by the window",
                "switch on a lamp"
            ]
        );
        assert_eq!(
            texts(
                "Here is my list: wash the mugs, then hang up the towels; while you are at it, water the fern."
            ),
            vec!["wash the mugs", "hang up the towels", "water the fern"]
        );
        assert_eq!(
            texts("Whenever you can, dust the shelves, and once that is done, make the bed."),
            vec!["dust the shelves", "make the bed"]
        );
        assert_eq!(
            texts("If you have a minute, fetch the post; then feed the cat."),
            vec!["fetch the post", "feed the cat"]
        );
        assert_eq!(
            texts(
                "Sort the house out by putting the toys away, after that making some toast and finally setting the table."
            ),
            vec![
                "putting the toys away",
                "making some toast",
                "setting the table"
            ]
        );
        // A bare "and" before a verb stays inside the clause.
        assert_eq!(
            texts("put the shopping in something I can lift and carry"),
            vec!["put the shopping in something I can lift and carry"]
        );
        // Adverbs and participles are not new clauses.
        assert_eq!(
            texts("set a timer on something I can also read messages on"),
            vec!["set a timer on something I can also read messages on"]
        );
        assert_eq!(
            texts("tidy the hall, sweeping it first and then mopping it; then feed the cat"),
            vec![
                "tidy the hall, sweeping it first and then mopping it",
                "feed the cat"
            ]
        );
        assert_eq!(
            texts("bake a cake, starting with the eggs"),
            vec!["bake a cake, starting with the eggs"]
        );
        assert_eq!(
            texts("After that, open the window."),
            vec!["open the window"]
        );
    }
}
