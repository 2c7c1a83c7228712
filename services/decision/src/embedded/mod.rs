//! The embedded backend, the offline default: all-MiniLM-L6-v2 sentence embeddings (candle)
//! over the project's object knowledge, plus rules.
//!
//! * **BreakLLM**: the instruction's clauses ([`crate::clauses`]); each subtask's candidate
//!   types are the knowledge types closest to its text.
//! * **LocateLLM**: for each pending subtask, the object-memory entries whose type fits its
//!   text (in the top `fit_top_k` of the 109 types and scoring at least `min_fit_score`, or
//!   among the subtask's candidate types), minus the excluded ones and those already reached
//!   for that subtask without completing it; the best fit wins (a little nearer is a little
//!   better), and a subtask for which an object of its candidate types was already reached
//!   (StatusMLLM did not confirm it there, but it may be satisfied) comes after the others
//!   ([`EmbeddedConfig::reached_penalty`]). When nothing fits: explore towards the
//!   least-visited direction around the agent (fewest target-memory points, seen objects and
//!   exclusions per sector).
//! * **StatusMLLM**: a detection in the frame within the success distance (from the depth at
//!   its pixels) whose type fits a pending subtask completes it.
//!
//! It never reads the dataset or its ground truth: only the instruction, the episode's memory
//! and the frame.
//!
//! One file a role (`break_llm`, `locate`, `status`) and one for the type scoring they share
//! (`scoring`); the settings, the backend and its call log are here.

mod break_llm;
mod locate;
mod scoring;
mod status;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use tpmddn_core::decision::{
    CallLog, DecisionRole, EMBEDDED_BACKEND, EpisodeContext, Exclusion, N_TOLERANCE, ReasonerCall,
    ReasonerUsage, Subtask,
};
use tpmddn_core::{CoreError, Frame};

use crate::embed::SentenceEmbedder;
use crate::error::DecisionError;
use crate::knowledge::{
    KnowledgeIndex, ObjectKnowledge, QueryWeights, ScoreWeights, TypeScore, builtin_knowledge,
};
use crate::model::ModelFiles;
use crate::oracle::TypeOracle;
use crate::store::now_ms;

pub use locate::EmbeddedChoice;
pub use status::EmbeddedJudgement;

/// The model the backend runs.
pub const MODEL_NAME: &str = "all-MiniLM-L6-v2";

/// The method version recorded with every call.
const METHOD_VERSION: &str = "embedded.v1";

/// [`EmbeddedConfig::reached_penalty`]'s default.
const REACHED_PENALTY: f32 = 1.0;

/// The embedded backend's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddedConfig {
    /// The model directory ([`crate::model::default_model_dir`] by default).
    pub model_dir: PathBuf,
    /// Keep the knowledge embeddings in `<model_dir>/cache/` so later starts skip the encoder.
    pub cache_knowledge: bool,
    /// Candidate types BreakLLM lists per subtask.
    pub candidates: usize,
    /// LocateLLM: a remembered object fits a subtask when its type ranks in the top this many.
    pub fit_top_k: usize,
    /// ... and scores at least this.
    pub min_fit_score: f32,
    /// StatusMLLM: a detection completes a subtask only when its type ranks in the top this
    /// many for the subtask's text. The default, 1, is strict: on the val split with the
    /// earlier rule (any of BreakLLM's candidates, or the top 3, or the target's type in the
    /// top 5) SR was 36.0, with the top 2 37.0, with the top 1 39.0.
    pub status_top_k: usize,
    /// StatusMLLM: the success distance, metres (the benchmark's 1.5 m).
    pub success_distance_m: f64,
    /// LocateLLM: a pending subtask for which the agent already reached an object of one of
    /// its candidate types (StatusMLLM did not confirm it, but it may well be satisfied) comes
    /// after the other pending subtasks: its objects score this much less, and exploration is
    /// for the first pending subtask not so reached. 0 turns it off. The default, 1.0, puts
    /// such a subtask after every other (type scores are cosine similarities, below 1): with
    /// it `awm` went from SR 44.5 to 45.0 on the val split (0.1 gave 45.5) and from 41.5 to
    /// 42.75 on the first 400 train episodes, and from 32.5 to 32.0 on test (checked last):
    /// 325 of those 800 episodes succeed instead of 320.
    pub reached_penalty: f32,
    /// StatusMLLM: detections covering less of the image than this are ignored. The default,
    /// 0.0005 (45 pixels of 300 × 300), keeps an apple or a remote control 1.5 m away (about
    /// 60 to 80 pixels); 0.002 dropped them, and StatusMLLM rejected correct arrivals at small
    /// objects (on the val split SR 29.5 -> 31.5 with the lower floor).
    pub min_area_fraction: f64,
    /// LocateLLM: sectors the surroundings are split into to choose an exploration direction.
    pub explore_sectors: u32,
    /// `n_tolerance` for the loop-avoidance rule.
    pub n_tolerance: u32,
    /// How type scores are made from the knowledge sentences.
    pub weights: ScoreWeights,
    /// How a demand's positive text, preference and negated phrases combine.
    pub query: QueryWeights,
}

impl Default for EmbeddedConfig {
    fn default() -> Self {
        EmbeddedConfig {
            model_dir: crate::model::default_model_dir(),
            cache_knowledge: true,
            candidates: 3,
            fit_top_k: 5,
            min_fit_score: 0.2,
            status_top_k: 1,
            success_distance_m: 1.5,
            reached_penalty: REACHED_PENALTY,
            min_area_fraction: 0.0005,
            explore_sectors: 8,
            n_tolerance: N_TOLERANCE,
            weights: ScoreWeights::default(),
            query: QueryWeights::default(),
        }
    }
}

struct Inner {
    embedder: Arc<SentenceEmbedder>,
    index: Arc<KnowledgeIndex>,
    config: EmbeddedConfig,
    /// Labels that override the ranking (diagnostic ablations only; `None` by default).
    oracle: Option<Arc<TypeOracle>>,
    memo: Mutex<HashMap<String, Arc<Vec<TypeScore>>>>,
}

/// The embedded backend; implements the three decision ports. Clones share the model.
#[derive(Clone)]
pub struct EmbeddedBackend {
    inner: Arc<Inner>,
    log: Arc<dyn CallLog>,
}

impl std::fmt::Debug for EmbeddedBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmbeddedBackend")
            .field("config", &self.inner.config)
            .finish_non_exhaustive()
    }
}
impl EmbeddedBackend {
    /// Loads the model from `config.model_dir` and embeds the object knowledge (blocking:
    /// about a second with the knowledge cache, several without).
    /// [`DecisionError::ModelMissing`] when the model is not installed.
    pub fn load(config: EmbeddedConfig, log: Arc<dyn CallLog>) -> Result<Self, DecisionError> {
        Self::with_knowledge(config, builtin_knowledge()?, log)
    }

    /// [`EmbeddedBackend::load`] over other object knowledge than the built-in file.
    pub fn with_knowledge(
        config: EmbeddedConfig,
        knowledge: Vec<ObjectKnowledge>,
        log: Arc<dyn CallLog>,
    ) -> Result<Self, DecisionError> {
        let files = ModelFiles::in_dir(&config.model_dir)?;
        let embedder = SentenceEmbedder::load(&files)?;
        let fingerprint = format!(
            "{}:{}",
            std::fs::metadata(&files.weights)
                .map(|m| m.len())
                .unwrap_or(0),
            std::fs::read_to_string(&files.config).unwrap_or_default()
        );
        let cache_dir = config
            .cache_knowledge
            .then(|| config.model_dir.join("cache"));
        let index =
            KnowledgeIndex::build(&knowledge, &embedder, cache_dir.as_deref(), &fingerprint)?
                .with_weights(config.weights);
        Ok(EmbeddedBackend {
            inner: Arc::new(Inner {
                embedder: Arc::new(embedder),
                index: Arc::new(index),
                config,
                oracle: None,
                memo: Mutex::new(HashMap::new()),
            }),
            log,
        })
    }

    /// This backend (sharing its model and knowledge) with `oracle`'s labels overriding the
    /// ranking: a text's labelled types rank first ([`TypeOracle::promote`]) in BreakLLM's
    /// candidates, LocateLLM's fit and StatusMLLM's check alike. For a diagnostic ablation
    /// that reads the labels' ground truth, never for a result.
    pub fn with_type_oracle(&self, oracle: Arc<TypeOracle>) -> Self {
        EmbeddedBackend {
            inner: Arc::new(Inner {
                embedder: Arc::clone(&self.inner.embedder),
                index: Arc::clone(&self.inner.index),
                config: self.inner.config.clone(),
                oracle: Some(oracle),
                memo: Mutex::new(HashMap::new()),
            }),
            log: Arc::clone(&self.log),
        }
    }

    /// The sentence embedder.
    pub fn embedder(&self) -> &SentenceEmbedder {
        &self.inner.embedder
    }

    /// The knowledge index.
    pub fn index(&self) -> &KnowledgeIndex {
        &self.inner.index
    }

    /// The settings.
    pub fn config(&self) -> &EmbeddedConfig {
        &self.inner.config
    }

    /// Every known type ranked for `text`, best first (blocking; memoised).
    pub fn rank_types(&self, text: &str) -> Result<Arc<Vec<TypeScore>>, DecisionError> {
        self.inner.rank(text)
    }

    /// BreakLLM without the port's wrapping (blocking).
    pub fn decompose_text(&self, instruction: &str) -> Result<Vec<Subtask>, CoreError> {
        self.inner.decompose(instruction)
    }

    /// LocateLLM on a prepared context and exclusions (blocking).
    pub fn choose(
        &self,
        context: &EpisodeContext,
        exclusions: &[Exclusion],
    ) -> Result<EmbeddedChoice, CoreError> {
        self.inner.locate(context, exclusions)
    }

    /// StatusMLLM on a prepared context (blocking): the pending subtasks a detection in
    /// `frame` within `reach_m` (ε_dis, metres; `None`: [`EmbeddedConfig::success_distance_m`])
    /// confirms.
    pub fn judge(
        &self,
        context: &EpisodeContext,
        frame: &Frame,
        reach_m: Option<f64>,
    ) -> Result<EmbeddedJudgement, CoreError> {
        self.inner.judge(context, frame, reach_m)
    }

    async fn run<T: Send + 'static>(
        &self,
        f: impl FnOnce(&Inner) -> Result<T, CoreError> + Send + 'static,
    ) -> Result<(T, f64), CoreError> {
        let inner = Arc::clone(&self.inner);
        tokio::task::spawn_blocking(move || {
            let started = Instant::now();
            f(&inner).map(|v| (v, started.elapsed().as_secs_f64()))
        })
        .await
        .map_err(|e| CoreError::internal(format!("embedded reasoner task failed: {e}")))?
    }

    async fn record(
        &self,
        role: DecisionRole,
        episode_id: &str,
        step: u32,
        request: serde_json::Value,
        answer: Result<serde_json::Value, &CoreError>,
        latency_s: f64,
    ) {
        let (answer, error, error_kind) = match answer {
            Ok(a) => (Some(a.to_string()), None, None),
            Err(e) => (None, Some(e.message.clone()), Some(e.kind.to_string())),
        };
        let call = ReasonerCall {
            episode_id: episode_id.to_string(),
            step,
            role,
            backend: EMBEDDED_BACKEND.to_string(),
            model: MODEL_NAME.to_string(),
            prompt_version: format!("{METHOD_VERSION}.{}", role.name()),
            request: request.to_string(),
            answer,
            error,
            error_kind,
            attempt: 1,
            cached: false,
            prompt_tokens: 0,
            completion_tokens: 0,
            latency_s,
            unix_ms: now_ms(),
        };
        if let Err(e) = self.log.record(call).await {
            tracing::warn!(error = %e.message, "cannot record the reasoner call");
        }
    }
}

fn usage(latency_s: f64) -> ReasonerUsage {
    ReasonerUsage {
        backend: EMBEDDED_BACKEND.to_string(),
        model: MODEL_NAME.to_string(),
        calls: 1,
        latency_s,
        ..ReasonerUsage::default()
    }
}
