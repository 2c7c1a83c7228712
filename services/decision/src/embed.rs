//! Sentence embeddings from all-MiniLM-L6-v2, run in Rust with candle's BERT: WordPiece
//! tokens through the 6-layer encoder, mean pooling weighted by the attention mask, L2
//! normalisation — what sentence-transformers computes for this model.

use std::fs;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config as BertConfig, DTYPE};
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

use crate::error::{DecisionError, io_error};
use crate::model::ModelFiles;

/// Word pieces kept per text (the model's `max_seq_length`); longer texts are truncated.
pub const MAX_TOKENS: usize = 256;

/// Texts run through the encoder together (after sorting by length, so padding stays small).
const BATCH: usize = 32;

/// An L2-normalised sentence embedding (384 values for all-MiniLM-L6-v2).
pub type Embedding = Vec<f32>;

/// The cosine similarity of two L2-normalised embeddings (their dot product).
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// all-MiniLM-L6-v2 on the CPU. `Send + Sync`: share it behind an `Arc` and call it from
/// blocking tasks (it is CPU-bound).
pub struct SentenceEmbedder {
    model: BertModel,
    tokenizer: Tokenizer,
    device: Device,
    dim: usize,
}

impl std::fmt::Debug for SentenceEmbedder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SentenceEmbedder")
            .field("dim", &self.dim)
            .finish_non_exhaustive()
    }
}

impl SentenceEmbedder {
    /// Loads the model from `files` (reads the 90 MB weights into memory).
    pub fn load(files: &ModelFiles) -> Result<Self, DecisionError> {
        let load_err = |path: &std::path::Path| {
            let path = path.to_path_buf();
            move |e: String| DecisionError::ModelLoad { path, message: e }
        };
        let config_text =
            fs::read_to_string(&files.config).map_err(io_error("reading", &files.config))?;
        let config: BertConfig = serde_json::from_str(&config_text)
            .map_err(|e| e.to_string())
            .map_err(load_err(&files.config))?;
        let mut tokenizer = Tokenizer::from_file(&files.tokenizer)
            .map_err(|e| e.to_string())
            .map_err(load_err(&files.tokenizer))?;
        // The packaged tokenizer pads every text to 128 and truncates at 128: pad a batch to
        // its longest text instead (the mean is weighted by the attention mask anyway) and
        // truncate where sentence-transformers does.
        tokenizer.with_padding(Some(PaddingParams {
            strategy: PaddingStrategy::BatchLongest,
            ..PaddingParams::default()
        }));
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: MAX_TOKENS,
                ..TruncationParams::default()
            }))
            .map_err(|e| e.to_string())
            .map_err(load_err(&files.tokenizer))?;
        let device = Device::Cpu;
        let weights = fs::read(&files.weights).map_err(io_error("reading", &files.weights))?;
        let vb = VarBuilder::from_buffered_safetensors(weights, DTYPE, &device)
            .map_err(|e| e.to_string())
            .map_err(load_err(&files.weights))?;
        let model = BertModel::load(vb, &config)
            .map_err(|e| e.to_string())
            .map_err(load_err(&files.weights))?;
        Ok(SentenceEmbedder {
            model,
            tokenizer,
            device,
            dim: config.hidden_size,
        })
    }

    /// The embedding dimension (384).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The embedding of one text.
    pub fn embed_one(&self, text: &str) -> Result<Embedding, DecisionError> {
        let mut v = self.embed(&[text])?;
        v.pop()
            .ok_or_else(|| DecisionError::Inference("no embedding returned".into()))
    }

    /// The embeddings of `texts`, in order.
    pub fn embed(&self, texts: &[&str]) -> Result<Vec<Embedding>, DecisionError> {
        if texts.is_empty() {
            return Ok(Vec::new());
        }
        // Sort by length so each batch pads little; put the answers back in order.
        let mut order: Vec<usize> = (0..texts.len()).collect();
        order.sort_by_key(|&i| texts[i].len());
        let mut out: Vec<Embedding> = vec![Vec::new(); texts.len()];
        for chunk in order.chunks(BATCH) {
            let batch: Vec<&str> = chunk.iter().map(|&i| texts[i]).collect();
            let vectors = self.embed_batch(&batch)?;
            for (&i, v) in chunk.iter().zip(vectors) {
                out[i] = v;
            }
        }
        Ok(out)
    }

    /// One encoder pass over `texts` (padded to the longest).
    fn embed_batch(&self, texts: &[&str]) -> Result<Vec<Embedding>, DecisionError> {
        let infer = |e: candle_core::Error| DecisionError::Inference(e.to_string());
        let encodings = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| DecisionError::Inference(format!("tokenizing: {e}")))?;
        let len = encodings.first().map_or(0, |e| e.get_ids().len());
        let mut ids = Vec::with_capacity(texts.len() * len);
        let mut mask = Vec::with_capacity(texts.len() * len);
        for e in &encodings {
            if e.get_ids().len() != len {
                return Err(DecisionError::Inference(
                    "tokenizer did not pad the batch to one length".into(),
                ));
            }
            ids.extend_from_slice(e.get_ids());
            mask.extend_from_slice(e.get_attention_mask());
        }
        let shape = (texts.len(), len);
        let input_ids = Tensor::from_vec(ids, shape, &self.device).map_err(infer)?;
        let attention = Tensor::from_vec(mask, shape, &self.device).map_err(infer)?;
        let token_types = input_ids.zeros_like().map_err(infer)?;
        let hidden = self
            .model
            .forward(&input_ids, &token_types, Some(&attention))
            .map_err(infer)?;
        // Mean over the real tokens: sum(hidden · mask) / sum(mask).
        let mask_f = attention
            .to_dtype(DType::F32)
            .and_then(|m| m.unsqueeze(2))
            .map_err(infer)?;
        let summed = hidden
            .broadcast_mul(&mask_f)
            .and_then(|t| t.sum(1))
            .map_err(infer)?;
        let counts = mask_f
            .sum(1)
            .and_then(|c| c.clamp(1e-9f32, f32::MAX))
            .map_err(infer)?;
        let mean = summed.broadcast_div(&counts).map_err(infer)?;
        let norm = mean
            .sqr()
            .and_then(|t| t.sum_keepdim(1))
            .and_then(|t| t.sqrt())
            .and_then(|t| t.clamp(1e-12f32, f32::MAX))
            .map_err(infer)?;
        let unit = mean.broadcast_div(&norm).map_err(infer)?;
        unit.to_vec2::<f32>().map_err(infer)
    }
}
