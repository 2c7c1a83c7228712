//! The project's own object knowledge: for each of the 109 AI2-THOR object types, what it is
//! for, what it is like and where it is found (`knowledge/objects.jsonl`, hand-written for
//! this project and compiled into the binary), and its embedding index.
//!
//! This is what the embedded backend matches demands against. It never reads the dataset's
//! demand catalogue or any other ground truth.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use crate::embed::{Embedding, SentenceEmbedder, cosine};
use crate::error::DecisionError;

/// The knowledge file, one JSON object a line.
pub const OBJECTS_JSONL: &str = include_str!("../knowledge/objects.jsonl");

/// Bump when the way sentences are built from the file changes (invalidates embedding caches).
const INDEX_FORMAT: &str = "tpmddn-knowledge-index-v1";

/// What the project knows about one object type.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectKnowledge {
    /// The AI2-THOR object type (`AlarmClock`).
    #[serde(rename = "type")]
    pub object_type: String,
    /// Its everyday name (`alarm clock`).
    pub name: String,
    /// What it is for: the needs it serves.
    pub uses: Vec<String>,
    /// What it is like.
    pub properties: Vec<String>,
    /// Where it is found.
    pub found: Vec<String>,
}

impl ObjectKnowledge {
    /// The sentences embedded for this type: a naming sentence, then its uses, properties and
    /// places.
    pub fn sentences(&self) -> Vec<String> {
        let mut s =
            Vec::with_capacity(1 + self.uses.len() + self.properties.len() + self.found.len());
        s.push(format!("A {}.", self.name));
        s.extend(self.uses.iter().cloned());
        s.extend(self.properties.iter().cloned());
        s.extend(self.found.iter().cloned());
        s
    }

    /// How many of [`ObjectKnowledge::sentences`] are about use (the naming sentence and the
    /// uses), which come first.
    pub fn use_sentences(&self) -> usize {
        1 + self.uses.len()
    }
}

/// Parses the knowledge file: one object a line, every field non-empty, no type twice.
pub fn parse_knowledge(text: &str) -> Result<Vec<ObjectKnowledge>, DecisionError> {
    let mut out: Vec<ObjectKnowledge> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let bad = |message: String| DecisionError::Knowledge {
            line: line_no,
            message,
        };
        let k: ObjectKnowledge = serde_json::from_str(line).map_err(|e| bad(e.to_string()))?;
        if k.object_type.is_empty() || k.name.trim().is_empty() {
            return Err(bad("type and name must not be empty".into()));
        }
        if k.uses.is_empty() || k.found.is_empty() {
            return Err(bad(format!(
                "{}: uses and found must not be empty",
                k.object_type
            )));
        }
        if k.uses
            .iter()
            .chain(&k.properties)
            .chain(&k.found)
            .any(|s| s.trim().is_empty())
        {
            return Err(bad(format!("{}: empty sentence", k.object_type)));
        }
        if out.iter().any(|o| o.object_type == k.object_type) {
            return Err(bad(format!("{} appears twice", k.object_type)));
        }
        out.push(k);
    }
    Ok(out)
}

/// The embedded knowledge file, parsed.
pub fn builtin_knowledge() -> Result<Vec<ObjectKnowledge>, DecisionError> {
    parse_knowledge(OBJECTS_JSONL)
}

/// How a type's score for a query is made from its sentences.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreWeights {
    /// Weight of the best-matching use sentence.
    pub best_use: f32,
    /// Weight of the best-matching sentence of any kind.
    pub best_any: f32,
    /// Weight of the type's centroid (the normalised mean of its sentences).
    pub centroid: f32,
}

impl Default for ScoreWeights {
    fn default() -> Self {
        ScoreWeights {
            best_use: 0.3,
            best_any: 0.3,
            centroid: 0.4,
        }
    }
}

/// How the parts of a query ([`crate::clauses::QueryParts`]) combine into a type's score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueryWeights {
    /// Weight of the preference's score (the positive text's weighs 1).
    pub preference: f32,
    /// Weight of the best-matching negated phrase's score, subtracted (0 by default: leaving
    /// negated phrases out of the query helps; penalising their matches did not, on the
    /// train and val demands).
    pub negation: f32,
}

impl Default for QueryWeights {
    fn default() -> Self {
        QueryWeights {
            preference: 0.5,
            negation: 0.0,
        }
    }
}

/// `positive + w.preference * preference - w.negation * max(negatives)`, type by type (the
/// slices are [`KnowledgeIndex::scores`] of each part).
pub fn combine_scores(
    positive: &[f32],
    preference: &[f32],
    negatives: &[Vec<f32>],
    w: QueryWeights,
) -> Vec<f32> {
    positive
        .iter()
        .zip(preference)
        .enumerate()
        .map(|(i, (p, q))| {
            let neg = negatives
                .iter()
                .filter_map(|n| n.get(i).copied())
                .fold(f32::NEG_INFINITY, f32::max);
            let neg = if neg.is_finite() { neg.max(0.0) } else { 0.0 };
            p + w.preference * q - w.negation * neg
        })
        .collect()
}

/// `types` with `scores`, best first (ties by type name).
pub fn ranked(types: &[String], scores: &[f32]) -> Vec<TypeScore> {
    let mut r: Vec<TypeScore> = types
        .iter()
        .zip(scores)
        .map(|(t, s)| TypeScore {
            object_type: t.clone(),
            score: *s,
        })
        .collect();
    r.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then_with(|| a.object_type.cmp(&b.object_type))
    });
    r
}

/// One type's score for a query.
#[derive(Debug, Clone, PartialEq)]
pub struct TypeScore {
    /// The object type.
    pub object_type: String,
    /// The score (a weighted mix of cosine similarities, about in [-1, 1]).
    pub score: f32,
}

/// The knowledge embedded: every type's sentence embeddings and centroid.
#[derive(Debug, Clone)]
pub struct KnowledgeIndex {
    types: Vec<String>,
    /// Per type: (use-sentence count, sentence embeddings).
    sentences: Vec<(usize, Vec<Embedding>)>,
    centroids: Vec<Embedding>,
    weights: ScoreWeights,
}

impl KnowledgeIndex {
    /// Embeds `knowledge` with `embedder`. With `cache_dir`, the sentence embeddings are read
    /// from (or written to) a file there named by a hash of the knowledge and the model, so
    /// later starts skip the encoder; a cache that cannot be written is only logged.
    pub fn build(
        knowledge: &[ObjectKnowledge],
        embedder: &SentenceEmbedder,
        cache_dir: Option<&Path>,
        model_fingerprint: &str,
    ) -> Result<Self, DecisionError> {
        let per_type: Vec<Vec<String>> = knowledge.iter().map(|k| k.sentences()).collect();
        let flat: Vec<&str> = per_type.iter().flatten().map(String::as_str).collect();
        let dim = embedder.dim();
        let cache_file = cache_dir.map(|d| cache_path(d, &flat, model_fingerprint));
        let cached = cache_file
            .as_deref()
            .and_then(|p| read_cache(p, flat.len(), dim));
        let embeddings = match cached {
            Some(e) => e,
            None => {
                let e = embedder.embed(&flat)?;
                if let Some(p) = &cache_file
                    && let Err(err) = write_cache(p, &e)
                {
                    tracing::warn!(path = %p.display(), error = %err, "cannot write the knowledge embedding cache");
                }
                e
            }
        };
        let mut it = embeddings.into_iter();
        let mut sentences = Vec::with_capacity(knowledge.len());
        let mut centroids = Vec::with_capacity(knowledge.len());
        for (k, texts) in knowledge.iter().zip(&per_type) {
            let embs: Vec<Embedding> = it.by_ref().take(texts.len()).collect();
            centroids.push(normalised_mean(&embs, dim));
            sentences.push((k.use_sentences(), embs));
        }
        Ok(KnowledgeIndex {
            types: knowledge.iter().map(|k| k.object_type.clone()).collect(),
            sentences,
            centroids,
            weights: ScoreWeights::default(),
        })
    }

    /// Replaces the score weights.
    pub fn with_weights(mut self, weights: ScoreWeights) -> Self {
        self.weights = weights;
        self
    }

    /// The object types known, in file order.
    pub fn types(&self) -> &[String] {
        &self.types
    }

    /// Whether `object_type` is known (ASCII case-insensitive); its index.
    pub fn position(&self, object_type: &str) -> Option<usize> {
        self.types
            .iter()
            .position(|t| t.eq_ignore_ascii_case(object_type))
    }

    /// The score of every type for the query embedding `query`, in [`KnowledgeIndex::types`]
    /// order.
    pub fn scores(&self, query: &[f32]) -> Vec<f32> {
        let w = self.weights;
        self.sentences
            .iter()
            .zip(&self.centroids)
            .map(|((n_use, embs), centroid)| {
                let sims: Vec<f32> = embs.iter().map(|e| cosine(query, e)).collect();
                let best_use = sims[..(*n_use).min(sims.len())]
                    .iter()
                    .copied()
                    .fold(f32::MIN, f32::max);
                let best_any = sims.iter().copied().fold(f32::MIN, f32::max);
                w.best_use * best_use + w.best_any * best_any + w.centroid * cosine(query, centroid)
            })
            .collect()
    }

    /// Every type ranked for `query`, best first (ties by type name).
    pub fn rank(&self, query: &[f32]) -> Vec<TypeScore> {
        ranked(&self.types, &self.scores(query))
    }
}

fn normalised_mean(embs: &[Embedding], dim: usize) -> Embedding {
    let mut m = vec![0f32; dim];
    for e in embs {
        for (a, b) in m.iter_mut().zip(e) {
            *a += b;
        }
    }
    let norm = m.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    m.iter_mut().for_each(|x| *x /= norm);
    m
}

/// The cache file for these sentences and this model.
fn cache_path(dir: &Path, sentences: &[&str], model_fingerprint: &str) -> PathBuf {
    let mut h = Sha256::new();
    h.update(INDEX_FORMAT.as_bytes());
    h.update(model_fingerprint.as_bytes());
    for s in sentences {
        h.update((s.len() as u64).to_le_bytes());
        h.update(s.as_bytes());
    }
    let digest = h.finalize();
    let hex: String = digest.iter().take(12).map(|b| format!("{b:02x}")).collect();
    dir.join(format!("knowledge-{hex}.f32"))
}

/// The magic at the start of a cache file.
const CACHE_MAGIC: &[u8; 8] = b"TPKNOW01";

fn read_cache(path: &Path, n: usize, dim: usize) -> Option<Vec<Embedding>> {
    let bytes = std::fs::read(path).ok()?;
    let header = 8 + 8;
    if bytes.len() != header + n * dim * 4 || &bytes[..8] != CACHE_MAGIC {
        return None;
    }
    let count = u32::from_le_bytes(bytes[8..12].try_into().ok()?) as usize;
    let d = u32::from_le_bytes(bytes[12..16].try_into().ok()?) as usize;
    if count != n || d != dim {
        return None;
    }
    let values: Vec<f32> = bytes[header..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(values.chunks_exact(dim).map(<[f32]>::to_vec).collect())
}

fn write_cache(path: &Path, embeddings: &[Embedding]) -> std::io::Result<()> {
    let dim = embeddings.first().map_or(0, Vec::len);
    let mut bytes = Vec::with_capacity(16 + embeddings.len() * dim * 4);
    bytes.extend_from_slice(CACHE_MAGIC);
    bytes.extend_from_slice(&(embeddings.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&(dim as u32).to_le_bytes());
    for e in embeddings {
        for v in e {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_knowledge_covers_the_109_types_once() {
        let k = builtin_knowledge().unwrap();
        assert_eq!(k.len(), 109);
        for entry in &k {
            let n = entry.sentences().len();
            assert!(n >= 4, "{} has only {n} sentences", entry.object_type);
        }
        assert!(k.iter().any(|e| e.object_type == "Television"));
    }

    #[test]
    fn malformed_lines_are_named() {
        let err = parse_knowledge("{\"type\":\"Sofa\"}\n").unwrap_err();
        assert!(err.to_string().contains("line 1"), "{err}");
        let line = r#"{"type":"Sofa","name":"sofa","uses":["sit"],"properties":[],"found":["living room"]}"#;
        let err = parse_knowledge(&format!("{line}\n{line}\n")).unwrap_err();
        assert!(err.to_string().contains("twice"), "{err}");
    }
}
