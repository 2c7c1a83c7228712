//! [`TypeOracle`]: labelled texts handed to the embedded backend by its caller, for a
//! diagnostic ablation only (how far the agent gets when the reasoner knows which object types
//! satisfy each demand). The backend never builds one itself and the default wiring gives it
//! none; a run that uses one reads the labels' ground truth and must be named as such.

use std::collections::BTreeSet;

use crate::knowledge::TypeScore;

/// Texts (demands) with the object types that satisfy each.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TypeOracle {
    entries: Vec<(BTreeSet<String>, Vec<String>)>,
}

/// The lower-case alphabetic words of `text`.
fn words(text: &str) -> BTreeSet<String> {
    text.split(|c: char| !c.is_alphabetic())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .collect()
}

impl TypeOracle {
    /// A text must share at least this share of a labelled text's words to take its label.
    pub const MIN_OVERLAP: f64 = 0.6;

    /// An oracle over `(text, object types)` labels; labels with no words or no types are
    /// skipped.
    pub fn new<'a>(labels: impl IntoIterator<Item = (&'a str, &'a [String])>) -> Self {
        let entries = labels
            .into_iter()
            .map(|(text, types)| (words(text), types.to_vec()))
            .filter(|(w, t)| !w.is_empty() && !t.is_empty())
            .collect();
        TypeOracle { entries }
    }

    /// How many labels it holds.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it holds no label.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The types of the labelled text that `text` covers best: the share of the labelled
    /// text's words found in `text`, at least [`TypeOracle::MIN_OVERLAP`] (ties: the first
    /// label). `None` when no label is covered that well.
    pub fn types_for(&self, text: &str) -> Option<&[String]> {
        let w = words(text);
        let mut best: Option<(f64, &[String])> = None;
        for (label, types) in &self.entries {
            let covered = label.intersection(&w).count() as f64 / label.len() as f64;
            if covered >= Self::MIN_OVERLAP && best.is_none_or(|(b, _)| covered > b) {
                best = Some((covered, types));
            }
        }
        best.map(|(_, t)| t)
    }

    /// `ranked` (best first) with the labelled types of `text` moved to the front, in their
    /// ranked order, each scored as the best score; the other types keep their order and
    /// scores. Unchanged when `text` has no label.
    pub fn promote(&self, text: &str, ranked: &[TypeScore]) -> Vec<TypeScore> {
        let Some(types) = self.types_for(text) else {
            return ranked.to_vec();
        };
        let top = ranked.first().map_or(0.0, |t| t.score);
        let wanted = |t: &TypeScore| types.iter().any(|g| g.eq_ignore_ascii_case(&t.object_type));
        let mut out: Vec<TypeScore> = ranked
            .iter()
            .filter(|t| wanted(t))
            .map(|t| TypeScore {
                object_type: t.object_type.clone(),
                score: top,
            })
            .collect();
        out.extend(ranked.iter().filter(|t| !wanted(t)).cloned());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(t: &str, s: f32) -> TypeScore {
        TypeScore {
            object_type: t.into(),
            score: s,
        }
    }

    #[test]
    fn the_best_covered_label_promotes_its_types_to_the_front() {
        let coffee = vec!["CoffeeMachine".to_string(), "Mug".to_string()];
        let sleep = vec!["Bed".to_string()];
        let oracle = TypeOracle::new([
            ("I need a hot drink to wake up", coffee.as_slice()),
            ("I am tired and want to lie down", sleep.as_slice()),
        ]);
        assert_eq!(oracle.len(), 2);
        // Preference words around the demand do not hide it.
        let text = "I need a hot drink to wake up, preferably something large";
        assert_eq!(oracle.types_for(text), Some(coffee.as_slice()));
        assert_eq!(oracle.types_for("Find me a book to read"), None);
        let ranked = vec![
            score("Kettle", 0.9),
            score("Mug", 0.5),
            score("CoffeeMachine", 0.7),
        ];
        let promoted = oracle.promote(text, &ranked);
        let names: Vec<&str> = promoted.iter().map(|t| t.object_type.as_str()).collect();
        assert_eq!(names, ["Mug", "CoffeeMachine", "Kettle"]);
        assert!(promoted[..2].iter().all(|t| t.score == 0.9));
        assert_eq!(promoted[2].score, 0.9);
        // No label: unchanged.
        assert_eq!(oracle.promote("Find me a book to read", &ranked), ranked);
    }
}
