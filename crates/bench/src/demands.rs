//! The demand catalogue: everyday sub-demands (a basic requirement plus an explicit task
//! preference) with the AI2-THOR object types that satisfy them (the ground truth G of the
//! paper).
//!
//! The catalogue is JSONL, one demand a line:
//!
//! ```json
//! {"id":"rest-sit-soft","category":"resting","requirement":"find somewhere to sit down",
//!  "preference":"preferably something soft and cushioned",
//!  "text":"find somewhere to sit down, preferably something soft and cushioned",
//!  "objects":["ArmChair","Sofa"]}
//! ```
//!
//! `text` is a lowercase clause without a final period, ready to be joined into an instruction.
//! Blank lines are skipped; fields other than these are ignored.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{BenchError, fnv1a64};

/// One sub-demand of the catalogue.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Demand {
    /// A stable identifier: lowercase letters, digits and `-` (`rest-sit-soft`).
    pub id: String,
    /// The kind of situation (`resting`, `cleaning`, `cooking`...).
    pub category: String,
    /// The basic requirement (`find somewhere to sit down`).
    pub requirement: String,
    /// The explicit task preference that narrows the objects (`preferably something soft`).
    pub preference: String,
    /// The whole sub-demand as one lowercase clause without a final period.
    pub text: String,
    /// The AI2-THOR object types any of which satisfies the sub-demand.
    pub objects: Vec<String>,
}

/// A validated demand catalogue.
#[derive(Debug, Clone, PartialEq)]
pub struct DemandCatalogue {
    demands: Vec<Demand>,
    by_id: BTreeMap<String, usize>,
    fingerprint: u64,
}

impl DemandCatalogue {
    /// Reads and validates the catalogue at `path` against `known_types` (the simulator's object
    /// types). Errors name the file and the line.
    pub fn load(path: &Path, known_types: &[String]) -> Result<Self, BenchError> {
        let text = std::fs::read_to_string(path).map_err(|e| BenchError::io(path, e))?;
        Self::parse(&text, &path.display().to_string(), known_types)
    }

    /// Parses and validates catalogue `text`; `source` names it in errors.
    ///
    /// Checks, per line: valid JSON with every field; an id of lowercase letters, digits and
    /// `-`, not used on an earlier line; non-empty category, requirement and preference; a
    /// `text` clause that is trimmed, does not start with a capital and has no final
    /// punctuation; at least one object type, each known and listed once.
    pub fn parse(text: &str, source: &str, known_types: &[String]) -> Result<Self, BenchError> {
        let known: BTreeSet<&str> = known_types.iter().map(String::as_str).collect();
        let mut demands = Vec::new();
        let mut by_id = BTreeMap::new();
        let mut first_line: BTreeMap<String, usize> = BTreeMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            if raw.trim().is_empty() {
                continue;
            }
            let err = |m: String| BenchError::line(source, line, m);
            let mut de = serde_json::Deserializer::from_str(raw);
            let demand: Demand = serde_path_to_error::deserialize(&mut de)
                .map_err(|e| err(format!("not a demand: {e}")))?;
            validate_demand(&demand, &known).map_err(err)?;
            if let Some(prev) = first_line.get(&demand.id) {
                return Err(err(format!(
                    "duplicate demand id {:?} (first on line {prev})",
                    demand.id
                )));
            }
            first_line.insert(demand.id.clone(), line);
            by_id.insert(demand.id.clone(), demands.len());
            demands.push(demand);
        }
        if demands.is_empty() {
            return Err(BenchError::File {
                path: source.to_string(),
                message: "the demand catalogue has no demands".into(),
            });
        }
        Ok(DemandCatalogue {
            demands,
            by_id,
            fingerprint: fnv1a64(text.as_bytes()),
        })
    }

    /// The demands, in file order.
    pub fn demands(&self) -> &[Demand] {
        &self.demands
    }

    /// The demand with `id`.
    pub fn get(&self, id: &str) -> Option<&Demand> {
        self.by_id.get(id).map(|&i| &self.demands[i])
    }

    /// Number of demands.
    pub fn len(&self) -> usize {
        self.demands.len()
    }

    /// Whether the catalogue is empty (never true for a loaded catalogue).
    pub fn is_empty(&self) -> bool {
        self.demands.is_empty()
    }

    /// FNV-1a 64 of the catalogue's text, as 16 hex digits.
    pub fn fingerprint(&self) -> String {
        format!("{:016x}", self.fingerprint)
    }

    /// Every object type some demand is satisfied by.
    pub fn object_types(&self) -> BTreeSet<&str> {
        self.demands
            .iter()
            .flat_map(|d| d.objects.iter().map(String::as_str))
            .collect()
    }

    /// Every category.
    pub fn categories(&self) -> BTreeSet<&str> {
        self.demands.iter().map(|d| d.category.as_str()).collect()
    }
}

fn validate_demand(d: &Demand, known: &BTreeSet<&str>) -> Result<(), String> {
    let id_ok = !d.id.is_empty()
        && d.id
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        && !d.id.starts_with('-');
    if !id_ok {
        return Err(format!(
            "demand id {:?} must be lowercase letters, digits and '-'",
            d.id
        ));
    }
    for (name, value) in [
        ("category", &d.category),
        ("requirement", &d.requirement),
        ("preference", &d.preference),
    ] {
        if value.trim().is_empty() {
            return Err(format!("demand {:?}: {name} is empty", d.id));
        }
    }
    let t = &d.text;
    if t.trim().is_empty() {
        return Err(format!("demand {:?}: text is empty", d.id));
    }
    if t.trim() != t {
        return Err(format!(
            "demand {:?}: text has leading or trailing spaces",
            d.id
        ));
    }
    if t.chars().next().is_some_and(char::is_uppercase) {
        return Err(format!(
            "demand {:?}: text {t:?} must start in lowercase (the composer capitalises)",
            d.id
        ));
    }
    if t.ends_with(['.', '!', '?', ';', ',']) {
        return Err(format!(
            "demand {:?}: text {t:?} must not end with punctuation",
            d.id
        ));
    }
    if d.objects.is_empty() {
        return Err(format!(
            "demand {:?}: objects is empty (nothing would satisfy it)",
            d.id
        ));
    }
    let mut seen = BTreeSet::new();
    for o in &d.objects {
        if !known.contains(o.as_str()) {
            let hint = known
                .iter()
                .find(|k| k.eq_ignore_ascii_case(o))
                .map(|k| format!(" (did you mean {k:?}?)"))
                .unwrap_or_default();
            return Err(format!(
                "demand {:?}: unknown object type {o:?}{hint}",
                d.id
            ));
        }
        if !seen.insert(o.as_str()) {
            return Err(format!(
                "demand {:?}: object type {o:?} is listed twice",
                d.id
            ));
        }
    }
    Ok(())
}
