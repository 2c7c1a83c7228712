//! The shared scoring: every known type ranked for a text (memoised), and a type's rank and
//! score in such a ranking.

use std::sync::Arc;

use crate::clauses::query_parts;
use crate::error::DecisionError;
use crate::knowledge::{TypeScore, combine_scores, ranked};

use super::Inner;

/// Texts whose type ranking is kept (then the memo is cleared).
const RANK_MEMO: usize = 4096;

/// `(rank, score)` of `object_type` in `ranks` (case-insensitive).
pub(super) fn rank_of(ranks: &[TypeScore], object_type: &str) -> Option<(usize, f32)> {
    ranks
        .iter()
        .position(|t| t.object_type.eq_ignore_ascii_case(object_type))
        .map(|i| (i, ranks[i].score))
}

impl Inner {
    pub(super) fn rank(&self, text: &str) -> Result<Arc<Vec<TypeScore>>, DecisionError> {
        let key = text.trim().to_lowercase();
        if let Ok(memo) = self.memo.lock()
            && let Some(r) = memo.get(&key)
        {
            return Ok(Arc::clone(r));
        }
        // What is wanted, its preference, and what is not wanted, embedded together.
        let parts = query_parts(text.trim());
        let mut texts: Vec<&str> = vec![&parts.positive, &parts.preference];
        if self.config.query.negation != 0.0 {
            texts.extend(parts.negatives.iter().map(String::as_str));
        }
        let embeddings = self.embedder.embed(&texts)?;
        let scores: Vec<Vec<f32>> = embeddings.iter().map(|e| self.index.scores(e)).collect();
        let combined = combine_scores(&scores[0], &scores[1], &scores[2..], self.config.query);
        let mut ranked = ranked(self.index.types(), &combined);
        if let Some(oracle) = &self.oracle {
            ranked = oracle.promote(text, &ranked);
        }
        let ranked = Arc::new(ranked);
        if let Ok(mut memo) = self.memo.lock() {
            if memo.len() >= RANK_MEMO {
                memo.clear();
            }
            memo.insert(key, Arc::clone(&ranked));
        }
        Ok(ranked)
    }
}
