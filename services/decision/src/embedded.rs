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

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use async_trait::async_trait;
use serde_json::json;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, CallLog, DecisionRole, Decomposition, EMBEDDED_BACKEND, EXPLORE_TARGET,
    EpisodeContext, Exclusion, ExploreDirection, LocateAnswer, LocateDecision, LocateLlm,
    LocateRequest, LocateTarget, N_TOLERANCE, ReasonerCall, ReasonerUsage, StatusAnswer,
    StatusMllm, StatusRequest, Subtask,
};
use tpmddn_core::memory::{ObjectMemoryEntry, TargetFeedback};
use tpmddn_core::{CoreError, Frame};

use crate::clauses::{query_parts, split_instruction};
use crate::detections::{Detection, detections};
use crate::embed::SentenceEmbedder;
use crate::error::DecisionError;
use crate::knowledge::{
    KnowledgeIndex, ObjectKnowledge, QueryWeights, ScoreWeights, TypeScore, builtin_knowledge,
    combine_scores, ranked,
};
use crate::model::ModelFiles;
use crate::oracle::TypeOracle;
use crate::roles::{prepare_locate, prepare_status};
use crate::schema::{MAX_SUBTASKS, explore_point};
use crate::store::now_ms;

/// The model the backend runs.
pub const MODEL_NAME: &str = "all-MiniLM-L6-v2";

/// The method version recorded with every call.
const METHOD_VERSION: &str = "embedded.v1";

/// [`EmbeddedConfig::reached_penalty`]'s default.
const REACHED_PENALTY: f32 = 1.0;

/// Texts whose type ranking is kept (then the memo is cleared).
const RANK_MEMO: usize = 4096;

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

/// A decision of the embedded LocateLLM, before usage is attached.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddedChoice {
    /// The pending subtask served.
    pub subtask_index: u32,
    /// Go to an object, or explore.
    pub decision: LocateDecision,
    /// Why.
    pub reason: String,
}

/// A judgement of the embedded StatusMLLM, before usage is attached.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddedJudgement {
    /// The subtask completed, if any.
    pub completed_subtask: Option<u32>,
    /// Why.
    pub reason: String,
    /// The updated status.
    pub status: Vec<bool>,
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

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// `(rank, score)` of `object_type` in `ranks` (case-insensitive).
fn rank_of(ranks: &[TypeScore], object_type: &str) -> Option<(usize, f32)> {
    ranks
        .iter()
        .position(|t| t.object_type.eq_ignore_ascii_case(object_type))
        .map(|i| (i, ranks[i].score))
}

impl Inner {
    fn rank(&self, text: &str) -> Result<Arc<Vec<TypeScore>>, DecisionError> {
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

    fn decompose(&self, instruction: &str) -> Result<Vec<Subtask>, CoreError> {
        let clauses = split_instruction(instruction);
        if clauses.is_empty() {
            return Err(CoreError::invalid_argument(format!(
                "instruction {instruction:?} has no clause to decompose"
            )));
        }
        let mut out = Vec::new();
        for (i, c) in clauses.into_iter().take(MAX_SUBTASKS).enumerate() {
            let ranks = self.rank(&c.text)?;
            out.push(Subtask {
                index: i as u32,
                candidate_types: ranks
                    .iter()
                    .take(self.config.candidates)
                    .map(|t| t.object_type.clone())
                    .collect(),
                text: c.text,
                requirement: c.requirement,
                preference: c.preference,
            });
        }
        Ok(out)
    }

    /// Whether `o` was reached for subtask `k` already (a Success in target memory) while the
    /// subtask is still pending: it did not satisfy it.
    fn tried(context: &EpisodeContext, k: u32, o: &ObjectMemoryEntry) -> bool {
        context.target_memory.iter().any(|t| {
            t.subtask_index == k
                && matches!(t.feedback, TargetFeedback::Success)
                && t.target_object.eq_ignore_ascii_case(&o.object_class)
                && match t.object_id {
                    Some(id) => id == o.object_id,
                    None => dist(t.position_xz, o.center_xz) <= 0.5,
                }
        })
    }

    /// Whether the agent already reached (a Success in target memory) an object of one of
    /// subtask `k`'s candidate types for it: StatusMLLM did not confirm the subtask there,
    /// but the object may well satisfy it.
    fn reached_candidate(context: &EpisodeContext, k: u32) -> bool {
        let Some(subtask) = context.subtasks.get(k as usize) else {
            return false;
        };
        context.target_memory.iter().any(|t| {
            t.subtask_index == k
                && matches!(t.feedback, TargetFeedback::Success)
                && subtask
                    .candidate_types
                    .iter()
                    .any(|c| c.eq_ignore_ascii_case(&t.target_object))
        })
    }

    fn locate(
        &self,
        context: &EpisodeContext,
        exclusions: &[Exclusion],
    ) -> Result<EmbeddedChoice, CoreError> {
        let pending = context.pending();
        let deferred: Vec<bool> = pending
            .iter()
            .map(|&k| self.config.reached_penalty > 0.0 && Self::reached_candidate(context, k))
            .collect();
        // Exploration serves the first pending subtask not deferred (else the first).
        let first = pending
            .iter()
            .zip(&deferred)
            .find(|(_, d)| !**d)
            .map(|(k, _)| *k)
            .or_else(|| pending.first().copied())
            .ok_or_else(|| CoreError::invalid_argument("no pending subtask"))?;
        let agent = context.pose.map(|p| [p.x, p.z]);
        // (adjusted score, subtask, object, rank, score)
        let mut best: Option<(f32, u32, &ObjectMemoryEntry, usize, f32)> = None;
        let mut best_types: Vec<String> = Vec::new();
        for (&k, &is_deferred) in pending.iter().zip(&deferred) {
            let subtask = &context.subtasks[k as usize];
            let ranks = self.rank(&subtask.text)?;
            let penalty = if is_deferred {
                self.config.reached_penalty
            } else {
                0.0
            };
            if k == first {
                best_types = ranks
                    .iter()
                    .take(3)
                    .map(|t| t.object_type.clone())
                    .collect();
            }
            for o in &context.object_memory {
                if exclusions
                    .iter()
                    .any(|e| e.excludes(&o.object_class, Some(o.object_id), o.center_xz))
                    || Self::tried(context, k, o)
                {
                    continue;
                }
                let Some((rank, score)) = rank_of(&ranks, &o.object_class) else {
                    continue;
                };
                let candidate = subtask
                    .candidate_types
                    .iter()
                    .any(|c| c.eq_ignore_ascii_case(&o.object_class));
                let fits = candidate
                    || (rank < self.config.fit_top_k && score >= self.config.min_fit_score);
                if !fits {
                    continue;
                }
                let near = agent.map_or(0.0, |a| (dist(a, o.center_xz) * 0.01).min(0.1)) as f32;
                let adjusted = score + if candidate { 0.05 } else { 0.0 } - near - penalty;
                let better = match &best {
                    None => true,
                    Some((b, bk, bo, _, _)) => {
                        adjusted > *b || (adjusted == *b && (k, o.object_id) < (*bk, bo.object_id))
                    }
                };
                if better {
                    best = Some((adjusted, k, o, rank, score));
                }
            }
        }
        if let Some((_, k, o, rank, score)) = best {
            return Ok(EmbeddedChoice {
                subtask_index: k,
                decision: LocateDecision::Target(LocateTarget {
                    object_class: o.object_class.clone(),
                    object_id: Some(o.object_id),
                    position: o.center_xz,
                }),
                reason: format!(
                    "{} #{} fits subtask {k} \"{}\" (type rank {} of {}, score {score:.2})",
                    o.object_class,
                    o.object_id,
                    context.subtasks[k as usize].text,
                    rank + 1,
                    self.index.types().len()
                ),
            });
        }
        let yaw = self.explore_yaw(context, exclusions);
        Ok(EmbeddedChoice {
            subtask_index: first,
            decision: LocateDecision::Explore(ExploreDirection {
                yaw_deg: yaw,
                position: explore_point(context.pose.as_ref(), yaw),
            }),
            reason: format!(
                "nothing in object memory fits \"{}\" (looking for {}); exploring towards yaw {yaw:.0}, the least visited direction",
                context.subtasks[first as usize].text,
                best_types.join(", ")
            ),
        })
    }

    /// The centre yaw of the least-visited sector around the agent (ties: the one closest to
    /// the agent's heading).
    fn explore_yaw(&self, context: &EpisodeContext, exclusions: &[Exclusion]) -> f64 {
        let sectors = self.config.explore_sectors.max(1) as usize;
        let width = 360.0 / sectors as f64;
        let origin = context.pose.map_or([0.0, 0.0], |p| [p.x, p.z]);
        let heading = context.pose.map_or(0.0, |p| p.yaw_deg);
        let mut counts = vec![0.0f64; sectors];
        let mut add = |p: [f64; 2], w: f64| {
            let (dx, dz) = (p[0] - origin[0], p[1] - origin[1]);
            if dx.hypot(dz) < 0.3 {
                return;
            }
            let yaw = dx.atan2(dz).to_degrees().rem_euclid(360.0);
            let s = (((yaw + width / 2.0) / width).floor() as usize) % sectors;
            counts[s] += w;
        };
        for t in &context.target_memory {
            let w = if matches!(t.feedback, TargetFeedback::Success) {
                1.0
            } else {
                2.0
            };
            let w = if t.target_object.eq_ignore_ascii_case(EXPLORE_TARGET) {
                w * 1.5
            } else {
                w
            };
            add(t.position_xz, w);
        }
        for o in &context.object_memory {
            add(o.center_xz, 0.25);
        }
        for e in exclusions {
            if let Some(p) = e.position {
                add(p, 5.0);
            }
        }
        let angular = |s: usize| {
            let d = (s as f64 * width - heading).rem_euclid(360.0);
            d.min(360.0 - d)
        };
        let best = (0..sectors)
            .min_by(|&a, &b| {
                counts[a]
                    .total_cmp(&counts[b])
                    .then(angular(a).total_cmp(&angular(b)))
                    .then(a.cmp(&b))
            })
            .unwrap_or(0);
        best as f64 * width
    }

    /// StatusMLLM's verdict on `frame`: the pending subtasks a detection within `reach_m`
    /// (ε_dis, metres; `None`: the configured one) confirms.
    fn judge(
        &self,
        context: &EpisodeContext,
        frame: &Frame,
        reach_m: Option<f64>,
    ) -> Result<EmbeddedJudgement, CoreError> {
        let reach_m = reach_m.unwrap_or(self.config.success_distance_m);
        let seen: Vec<Detection> = detections(frame)
            .into_iter()
            .filter(|d| d.area_fraction >= self.config.min_area_fraction)
            .collect();
        let last_target = context.target_memory.last();
        // Every pending subtask a detection in reach confirms, with its best detection.
        let mut confirmed: Vec<(f32, u32, &Detection)> = Vec::new();
        for d in seen.iter().filter(|d| d.distance_m <= reach_m) {
            for k in context.pending() {
                let subtask = &context.subtasks[k as usize];
                let ranks = self.rank(&subtask.text)?;
                let Some((rank, score)) = rank_of(&ranks, &d.object_type) else {
                    continue;
                };
                let targeted = last_target.is_some_and(|t| {
                    t.subtask_index == k && t.target_object.eq_ignore_ascii_case(&d.object_type)
                });
                // Strict: only the types that fit the demand best confirm it. The agent stops
                // at every target it reaches anyway (the Done is scored whatever the verdict),
                // so a rejection costs more search, an acceptance ends it.
                if rank >= self.config.status_top_k {
                    continue;
                }
                let adjusted = score + if targeted { 0.05 } else { 0.0 };
                match confirmed.iter_mut().find(|(_, ck, _)| *ck == k) {
                    Some(c) if adjusted > c.0 => *c = (adjusted, k, d),
                    Some(_) => {}
                    None => confirmed.push((adjusted, k, d)),
                }
            }
        }
        // The best confirmation is the subtask completed; the others complete with it (one
        // Done may satisfy several demands).
        confirmed.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let best = confirmed.first().copied();
        let mut status = context.status.clone();
        match best {
            Some((_, k, d)) => {
                let mut reason = format!(
                    "{} is in view {:.2} m away (within {:.2} m) and fits subtask {k} \"{}\"",
                    d.object_type, d.distance_m, reach_m, context.subtasks[k as usize].text
                );
                for &(_, other, od) in &confirmed {
                    status[other as usize] = true;
                    if other != k {
                        reason.push_str(&format!(
                            "; {} {:.2} m away fits subtask {other} too",
                            od.object_type, od.distance_m
                        ));
                    }
                }
                Ok(EmbeddedJudgement {
                    completed_subtask: Some(k),
                    reason,
                    status,
                })
            }
            None => {
                let listed: Vec<String> = seen
                    .iter()
                    .take(6)
                    .map(|d| format!("{} {:.1} m", d.object_type, d.distance_m))
                    .collect();
                Ok(EmbeddedJudgement {
                    completed_subtask: None,
                    reason: if listed.is_empty() {
                        "no object in view".to_string()
                    } else {
                        format!(
                            "nothing within {:.2} m fits a pending subtask (in view: {})",
                            reach_m,
                            listed.join(", ")
                        )
                    },
                    status,
                })
            }
        }
    }
}

fn choice_json(c: &EmbeddedChoice) -> serde_json::Value {
    match &c.decision {
        LocateDecision::Target(t) => json!({
            "subtask_index": c.subtask_index, "decision": "target", "object_id": t.object_id,
            "object_class": t.object_class, "x": t.position[0], "z": t.position[1], "reason": c.reason,
        }),
        LocateDecision::Explore(e) => json!({
            "subtask_index": c.subtask_index, "decision": "explore", "yaw_deg": e.yaw_deg, "reason": c.reason,
        }),
    }
}

#[async_trait]
impl BreakLlm for EmbeddedBackend {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        let instruction = request.instruction.trim().to_string();
        if instruction.is_empty() {
            return Err(CoreError::invalid_argument("instruction is empty"));
        }
        let text = instruction.clone();
        let result = self.run(move |inner| inner.decompose(&text)).await;
        let (subtasks, latency) = match result {
            Ok(v) => v,
            Err(e) => {
                self.record(
                    DecisionRole::Break,
                    &request.episode_id,
                    0,
                    json!({"instruction": instruction}),
                    Err(&e),
                    0.0,
                )
                .await;
                return Err(e);
            }
        };
        let answer = json!({"subtasks": subtasks.iter().map(|s| json!({
            "text": s.text, "requirement": s.requirement, "preference": s.preference,
            "candidate_types": s.candidate_types,
        })).collect::<Vec<_>>()});
        self.record(
            DecisionRole::Break,
            &request.episode_id,
            0,
            json!({"instruction": instruction}),
            Ok(answer),
            latency,
        )
        .await;
        Ok(Decomposition {
            status: vec![false; subtasks.len()],
            subtasks,
            usage: usage(latency),
        })
    }
}

#[async_trait]
impl LocateLlm for EmbeddedBackend {
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        let (context, exclusions, extra) = prepare_locate(&request, self.inner.config.n_tolerance)?;
        let summary = json!({
            "pending": context.pending(),
            "subtasks": context.subtasks.iter().map(|s| &s.text).collect::<Vec<_>>(),
            "objects": context.object_memory.len(),
            "targets": context.target_memory.len(),
            "extra_info": extra,
        });
        let step = context.step;
        let result = self
            .run(move |inner| inner.locate(&context, &exclusions))
            .await;
        match result {
            Ok((choice, latency)) => {
                self.record(
                    DecisionRole::Locate,
                    &request.episode_id,
                    step,
                    summary,
                    Ok(choice_json(&choice)),
                    latency,
                )
                .await;
                Ok(LocateAnswer {
                    subtask_index: choice.subtask_index,
                    decision: choice.decision,
                    reason: choice.reason,
                    usage: usage(latency),
                })
            }
            Err(e) => {
                self.record(
                    DecisionRole::Locate,
                    &request.episode_id,
                    step,
                    summary,
                    Err(&e),
                    0.0,
                )
                .await;
                Err(e)
            }
        }
    }
}

#[async_trait]
impl StatusMllm for EmbeddedBackend {
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        let context = prepare_status(&request)?;
        let step = context.step;
        let summary = json!({
            "status": context.status,
            "detections": detections(&request.frame).iter().map(|d| json!({
                "type": d.object_type, "distance_m": d.distance_m, "area": d.area_fraction,
            })).collect::<Vec<_>>(),
        });
        let frame = request.frame;
        let reach = request.success_distance_m;
        let result = self
            .run(move |inner| inner.judge(&context, &frame, reach))
            .await;
        match result {
            Ok((j, latency)) => {
                let answer = json!({"completed_subtask": j.completed_subtask, "reason": j.reason, "status": j.status});
                self.record(
                    DecisionRole::Status,
                    &request.episode_id,
                    step,
                    summary,
                    Ok(answer),
                    latency,
                )
                .await;
                Ok(StatusAnswer {
                    completed_subtask: j.completed_subtask,
                    reason: j.reason,
                    status: j.status,
                    usage: usage(latency),
                })
            }
            Err(e) => {
                self.record(
                    DecisionRole::Status,
                    &request.episode_id,
                    step,
                    summary,
                    Err(&e),
                    0.0,
                )
                .await;
                Err(e)
            }
        }
    }
}
