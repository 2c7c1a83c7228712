//! The instruction composer: joins L sub-demand clauses into one fluent long-horizon
//! instruction with varied sentence shapes, connectives and ordering words.
//!
//! Every instruction starts with a capital and ends with a period; the clauses appear in the
//! given order, verbatim except that some shapes turn a clause's leading verb into its
//! gerund ("find ..." -> "finding ...") — only when every such verb is a known one.
//!
//! Long by design: the composer's shapes and its verb table are one grammar, kept whole.

use rand::Rng;
use rand::seq::{IndexedRandom, SliceRandom};

use crate::demands::Demand;
use crate::error::BenchError;

/// Fewest sub-demands an instruction joins.
pub const MIN_SUBTASKS: usize = 2;
/// Most sub-demands an instruction joins.
pub const MAX_SUBTASKS: usize = 5;
/// The paper's number of sub-demands an instruction (L).
pub const DEFAULT_SUBTASKS: usize = 3;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    /// The clause as written ("find somewhere to sit").
    Imperative,
    /// The leading verb as a gerund ("finding somewhere to sit").
    Gerund,
}

/// One sentence shape: an opening, joiners for the middle clauses, a joiner for the last one.
struct Shape {
    /// Openings; `{head}` stands for a head phrase ("Get the home ready").
    opens: &'static [&'static str],
    first: Form,
    mids: &'static [&'static str],
    mid: Form,
    lasts: &'static [&'static str],
    last: Form,
}

const SHAPES: &[Shape] = &[
    Shape {
        opens: &["First, ", "To start, ", "First of all, "],
        first: Form::Imperative,
        mids: &["; after that, ", "; next, ", "; then "],
        mid: Form::Imperative,
        lasts: &[
            "; and to finish, ",
            "; and finally, ",
            "; and last of all, ",
        ],
        last: Form::Imperative,
    },
    Shape {
        opens: &["I need you to ", "I'd like you to ", "Please "],
        first: Form::Imperative,
        mids: &["; also ", "; and ", "; on top of that, "],
        mid: Form::Imperative,
        lasts: &["; lastly, ", "; and lastly, ", "; and finally, "],
        last: Form::Imperative,
    },
    Shape {
        opens: &["{head} by "],
        first: Form::Gerund,
        mids: &[", then ", ", after that ", ", next "],
        mid: Form::Gerund,
        lasts: &[" and finally ", ", and finally ", ", and lastly "],
        last: Form::Gerund,
    },
    Shape {
        opens: &["Please ", "", "Go ahead and "],
        first: Form::Imperative,
        mids: &[". Then ", ". After that, ", ". Next, "],
        mid: Form::Imperative,
        lasts: &[". Finally, ", ". To finish, ", ". Last of all, "],
        last: Form::Imperative,
    },
    Shape {
        opens: &["Start by ", "Begin by "],
        first: Form::Gerund,
        mids: &[", then ", "; after that, ", "; next, "],
        mid: Form::Imperative,
        lasts: &[", and wrap up by ", "; finish by ", ", and end by "],
        last: Form::Gerund,
    },
    Shape {
        opens: &[
            "There are a few things to do: ",
            "Here is what I need: ",
            "A few jobs for you: ",
        ],
        first: Form::Imperative,
        mids: &["; ", "; then ", "; next, "],
        mid: Form::Imperative,
        lasts: &["; and ", "; and finally, ", "; and to end, "],
        last: Form::Imperative,
    },
    Shape {
        opens: &["Before anything else, ", "Right away, "],
        first: Form::Imperative,
        mids: &["; once that is done, ", "; next, ", "; after that, "],
        mid: Form::Imperative,
        lasts: &["; and to round it off, ", "; and to wrap things up, "],
        last: Form::Imperative,
    },
    Shape {
        opens: &[""],
        first: Form::Imperative,
        mids: &["; while you are at it, ", "; besides that, ", "; also "],
        mid: Form::Imperative,
        lasts: &[
            "; and when that is done, ",
            "; and once you have done that, ",
        ],
        last: Form::Imperative,
    },
    Shape {
        opens: &["When you get a moment, ", "Whenever you can, "],
        first: Form::Imperative,
        mids: &[", then ", "; after that, ", "; next, "],
        mid: Form::Imperative,
        lasts: &[", and after that ", "; and at the end, ", "; and finally, "],
        last: Form::Imperative,
    },
    Shape {
        opens: &["{head}: "],
        first: Form::Imperative,
        mids: &["; ", "; then ", "; also "],
        mid: Form::Imperative,
        lasts: &["; and ", "; and lastly, ", "; and finally, "],
        last: Form::Imperative,
    },
];

const GENERIC_HEADS: &[&str] = &[
    "Get the home ready",
    "Help me out around the house",
    "Take care of a few things at home",
    "Get the place sorted",
    "Make the home comfortable",
    "Organize the living space",
];

/// Head phrases for instructions whose sub-demands all share one category.
const CATEGORY_HEADS: &[(&str, &[&str])] = &[
    (
        "cleaning",
        &["Give the place a good clean", "Tidy up the home"],
    ),
    ("cooking", &["Get a meal going", "Prepare for cooking"]),
    (
        "resting",
        &["Set up a restful evening", "Make some time to relax"],
    ),
    (
        "working",
        &["Set up a productive work session", "Get ready to work"],
    ),
    (
        "hygiene",
        &["Get freshened up", "Get ready in the bathroom"],
    ),
    (
        "leisure",
        &["Plan a relaxed afternoon at home", "Set up some free time"],
    ),
    (
        "decorating",
        &["Spruce up the home", "Make the rooms look nicer"],
    ),
    ("pets", &["Look after the pets"]),
    ("laundry", &["Deal with the laundry"]),
    ("safety", &["Make the home safer"]),
];

/// Joins the clauses of `demands` (in order) into one instruction, with the shape, joiners and
/// head phrase drawn from `rng`. `demands` must hold `MIN_SUBTASKS..=MAX_SUBTASKS` demands.
pub fn compose_instruction<R: Rng + ?Sized>(
    demands: &[&Demand],
    rng: &mut R,
) -> Result<String, BenchError> {
    let n = demands.len();
    if !(MIN_SUBTASKS..=MAX_SUBTASKS).contains(&n) {
        return Err(BenchError::Settings(format!(
            "an instruction joins {MIN_SUBTASKS} to {MAX_SUBTASKS} sub-demands, got {n}"
        )));
    }
    let gerunds: Vec<Option<String>> = demands.iter().map(|d| gerund_clause(&d.text)).collect();
    let eligible: Vec<&Shape> = SHAPES
        .iter()
        .filter(|s| (0..n).all(|i| form_of(s, i, n) == Form::Imperative || gerunds[i].is_some()))
        .collect();
    let shape = eligible
        .choose(rng)
        .copied()
        .ok_or_else(|| BenchError::Settings("no sentence shape fits".into()))?;
    let mut out = String::new();
    let open = shape.opens.choose(rng).copied().unwrap_or("");
    if open.contains("{head}") {
        let first = demands[0].category.as_str();
        let heads = if demands.iter().all(|d| d.category == first) {
            CATEGORY_HEADS
                .iter()
                .find(|(c, _)| *c == first)
                .map(|(_, h)| *h)
                .unwrap_or(GENERIC_HEADS)
        } else {
            GENERIC_HEADS
        };
        let head = heads.choose(rng).copied().unwrap_or("Get the home ready");
        out.push_str(&open.replace("{head}", head));
    } else {
        out.push_str(open);
    }
    let mut mids: Vec<&str> = shape.mids.to_vec();
    mids.shuffle(rng);
    for i in 0..n {
        if i > 0 {
            let joiner = if i == n - 1 {
                shape.lasts.choose(rng).copied().unwrap_or("; and ")
            } else {
                mids[(i - 1) % mids.len()]
            };
            out.push_str(joiner);
        }
        let clause = match form_of(shape, i, n) {
            Form::Imperative => demands[i].text.clone(),
            Form::Gerund => gerunds[i]
                .clone()
                .unwrap_or_else(|| demands[i].text.clone()),
        };
        // A clause after a period starts a sentence; after a colon it continues one.
        let starts_sentence = out.is_empty() || out.trim_end().ends_with('.');
        if starts_sentence {
            out.push_str(&capitalise(&clause));
        } else {
            out.push_str(&clause);
        }
    }
    out.push('.');
    Ok(capitalise(&out))
}

fn form_of(shape: &Shape, i: usize, n: usize) -> Form {
    if i == 0 {
        shape.first
    } else if i == n - 1 {
        shape.last
    } else {
        shape.mid
    }
}

/// `s` with its first letter in upper case.
fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// Verbs that double their final consonant before "-ing".
const DOUBLING: &[&str] = &[
    "get", "set", "put", "unclog", "clog", "flip", "prop", "bin", "swap", "plop", "pot", "repot",
    "whip", "strip", "quiz", "chit", "skim", "sit", "cut", "run", "stop", "shop", "chop", "mop",
    "scrub", "jot", "plug", "unplug", "wrap", "nap", "trim", "stir", "grab", "dip", "pat", "swim",
    "begin", "drop", "plan", "prep", "hug", "rub", "tap", "pop", "skip", "chat", "pin", "slip",
    "dig", "fit", "hit", "let", "shut", "step", "tip", "zip", "knit", "spin", "snap", "clap",
    "jog", "pet", "sip", "unwrap", "reset", "upset", "mix", "jam", "pad", "bag", "tag", "fan",
    "dab", "blot",
];

/// Verbs a clause may start with for the gerund shapes (imperatives of everyday demands).
const VERBS: &[&str] = &[
    "find",
    "get",
    "grab",
    "bring",
    "fetch",
    "locate",
    "look",
    "go",
    "make",
    "prepare",
    "put",
    "set",
    "sit",
    "lie",
    "rest",
    "take",
    "wash",
    "clean",
    "wipe",
    "dry",
    "cook",
    "heat",
    "warm",
    "cool",
    "chill",
    "boil",
    "brew",
    "store",
    "keep",
    "hang",
    "read",
    "write",
    "watch",
    "play",
    "listen",
    "water",
    "feed",
    "check",
    "turn",
    "switch",
    "charge",
    "fix",
    "tidy",
    "organize",
    "organise",
    "arrange",
    "sort",
    "fold",
    "iron",
    "do",
    "help",
    "give",
    "show",
    "pick",
    "use",
    "slice",
    "cut",
    "chop",
    "peel",
    "pour",
    "serve",
    "eat",
    "drink",
    "have",
    "throw",
    "dispose",
    "toss",
    "empty",
    "fill",
    "refill",
    "decorate",
    "brighten",
    "light",
    "relax",
    "unwind",
    "nap",
    "sleep",
    "work",
    "study",
    "exercise",
    "train",
    "practice",
    "practise",
    "stretch",
    "shower",
    "bathe",
    "brush",
    "shave",
    "freshen",
    "groom",
    "dress",
    "change",
    "pack",
    "unpack",
    "open",
    "close",
    "lock",
    "secure",
    "hide",
    "plug",
    "unplug",
    "vacuum",
    "sweep",
    "mop",
    "scrub",
    "dust",
    "polish",
    "rinse",
    "soak",
    "spray",
    "toast",
    "bake",
    "fry",
    "reheat",
    "mash",
    "mix",
    "stir",
    "measure",
    "jot",
    "note",
    "call",
    "phone",
    "send",
    "pay",
    "print",
    "display",
    "hold",
    "wrap",
    "paint",
    "draw",
    "sketch",
    "build",
    "repair",
    "replace",
    "recycle",
    "plant",
    "grow",
    "trim",
    "air",
    "settle",
    "curl",
    "snuggle",
    "cuddle",
    "entertain",
    "host",
    "greet",
    "celebrate",
    "be",
    "see",
    "tend",
    "care",
    "spend",
    "enjoy",
    "catch",
    "lay",
    "place",
    "leave",
    "stash",
    "tuck",
    "cover",
    "mount",
    "lift",
    "move",
    "carry",
    "shine",
    "deal",
    "handle",
    "stock",
    "restock",
    "collect",
    "gather",
    "scent",
    "wind",
    "tie",
    "dye",
    "clear",
    "declutter",
    "unclog",
    "flush",
    "sanitize",
    "sanitise",
    "disinfect",
    "scour",
    "wring",
    "sip",
    "snack",
    "munch",
    "taste",
    "season",
    "whisk",
    "stir-fry",
    "grill",
    "roast",
    "steam",
    "defrost",
    "thaw",
    "freeze",
    "refrigerate",
    "squeeze",
    "juice",
    "blend",
    "grind",
    "crack",
    "spread",
    "butter",
    "plate",
    "dish",
    "ladle",
    "flip",
    "scoop",
    "weigh",
    "time",
    "track",
    "remember",
    "remind",
    "plan",
    "schedule",
    "review",
    "browse",
    "surf",
    "stream",
    "film",
    "record",
    "photograph",
    "frame",
    "style",
    "cheer",
    "comfort",
    "soothe",
    "calm",
    "treat",
    "pamper",
    "soften",
    "protect",
    "guard",
    "block",
    "prop",
    "lean",
    "stand",
    "kneel",
    "wait",
    "hydrate",
    "moisturize",
    "moisturise",
    "floss",
    "comb",
    "towel",
    "wake",
    "start",
    "begin",
    "finish",
    "stop",
    "try",
    "learn",
    "teach",
    "reach",
    "stow",
    "dump",
    "bin",
    "ditch",
    "swap",
    "pop",
    "plop",
    "perch",
    "lounge",
    "kick",
    "knit",
    "sew",
    "mend",
    "patch",
    "stitch",
    "pet",
    "walk",
    "let",
    "unwrap",
    "gift",
    "tune",
    "pot",
    "repot",
    "prune",
    "mist",
    "spritz",
    "add",
    "follow",
    "revise",
    "hand-wash",
    "save",
    "bag",
    "shake",
    "descale",
    "dice",
    "whip",
    "knead",
    "blot",
    "roll",
    "deglaze",
    "support",
    "elevate",
    "raise",
    "drift",
    "doze",
    "escape",
    "answer",
    "sign",
    "join",
    "mark",
    "research",
    "quiz",
    "blow",
    "lose",
    "knock",
    "potter",
    "binge",
    "share",
    "pause",
    "line",
    "spot-treat",
    "air-dry",
    "strip",
    "ease",
    "smother",
    "darken",
    "create",
    "stay",
    "chit",
    "press",
    "regrow",
    "root",
    "skim",
    "head",
    "splash",
    "seat",
    "hand",
    "liven",
];

/// The clause with its leading verb turned into a gerund, when the verb is known.
fn gerund_clause(clause: &str) -> Option<String> {
    let (verb, rest) = match clause.find(' ') {
        Some(i) => (&clause[..i], &clause[i..]),
        None => (clause, ""),
    };
    if !VERBS.contains(&verb) {
        return None;
    }
    // "use the toilet and make sure ..." would need both verbs turned: leave such clauses be.
    let words: Vec<&str> = rest
        .split(|c: char| !c.is_alphanumeric() && c != '-')
        .filter(|w| !w.is_empty())
        .collect();
    if words
        .windows(2)
        .any(|w| matches!(w[0], "and" | "then" | "or") && VERBS.contains(&w[1]))
    {
        return None;
    }
    Some(format!("{}{rest}", gerund(verb)))
}

/// The "-ing" form of a known verb.
fn gerund(verb: &str) -> String {
    match verb {
        "be" => return "being".into(),
        "see" => return "seeing".into(),
        "lie" => return "lying".into(),
        "tie" => return "tying".into(),
        "dye" => return "dyeing".into(),
        "stir-fry" => return "stir-frying".into(),
        _ => {}
    }
    if DOUBLING.contains(&verb) {
        if verb == "mix" {
            return "mixing".into();
        }
        let last = verb.chars().last().unwrap_or('x');
        return format!("{verb}{last}ing");
    }
    if let Some(stem) = verb.strip_suffix('e')
        && !verb.ends_with("ee")
        && !verb.ends_with("ye")
        && !verb.ends_with("oe")
    {
        return format!("{stem}ing");
    }
    format!("{verb}ing")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gerunds_of_common_verbs() {
        for (v, g) in [
            ("find", "finding"),
            ("make", "making"),
            ("sit", "sitting"),
            ("lie", "lying"),
            ("see", "seeing"),
            ("prepare", "preparing"),
            ("water", "watering"),
            ("mop", "mopping"),
            ("mix", "mixing"),
            ("tidy", "tidying"),
            ("stir-fry", "stir-frying"),
            ("quiz", "quizzing"),
            ("air-dry", "air-drying"),
            ("hand-wash", "hand-washing"),
            ("descale", "descaling"),
            ("skim", "skimming"),
            ("flip", "flipping"),
            ("repot", "repotting"),
            ("listen", "listening"),
            ("water", "watering"),
        ] {
            assert_eq!(gerund(v), g);
        }
        assert_eq!(
            gerund_clause("find a seat, preferably soft").as_deref(),
            Some("finding a seat, preferably soft")
        );
        assert_eq!(gerund_clause("somewhere to sit"), None);
        assert_eq!(
            gerund_clause("use the toilet, and make sure it is clean"),
            None
        );
        assert_eq!(gerund("unclog"), "unclogging");
    }
}
