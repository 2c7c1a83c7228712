//! The decision modules of AWMSystem (paper §4.1.2): their inputs, outputs and ports.
//!
//! * **BreakLLM** — `(d_sub, Sub_Status) = BreakLLM(d)`: an instruction becomes a subtask list
//!   and a status list, every entry `false` ([`BreakLlm`]).
//! * **LocateLLM** — `TargetObj_t = LocateLLM(T_t, OM_t, Sub_Status, d, d_sub,
//!   1(n_CFE >= n_tolerance) · Extra_info)`: the next target object and its (x, z), or
//!   "explore" with a direction ([`LocateLlm`]). The loop-avoidance rule that produces
//!   `Extra_info` ("Do not select `<object>` or `<position>` in the next step") is
//!   [`loop_exclusions`] with [`extra_info`].
//! * **StatusMLLM** — `(Sub_cur, Reason, Sub^t_Status) = StatusMLLM(d, Sub^{t-1}_Status, T_t,
//!   I^t_1)`, called when the fast policy says `Done` ([`StatusMllm`]).
//!
//! The ports through which the memory bank keeps what the reasoners did are here too:
//! [`CallLog`] records every call and its answer, [`ResponseCache`] keeps validated answers so
//! the same prompt is never sent twice, and [`EpisodeContextSource`] reads an episode's context
//! when a request does not carry it.
//!
//! Long by design: the three decision modules' ports and the types they exchange read best in
//! one place; about a hundred lines are tests.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

#[cfg(doc)]
use crate::ErrorKind;
use crate::memory::{ObjectMemoryEntry, TargetFeedback, TargetMemoryEntry};
use crate::{AgentPose, CoreError, Frame};

/// The paper's `n_tolerance`: consecutive failures on one target before LocateLLM is told not
/// to select it again.
pub const N_TOLERANCE: u32 = 2;

/// Radius, metres, around an excluded position that counts as "the same position" when an
/// [`Exclusion`] gives none.
pub const DEFAULT_EXCLUSION_RADIUS_M: f64 = 0.5;

/// The target-memory name of an exploration target (`<explore, (x, z), feedback>`).
pub const EXPLORE_TARGET: &str = "explore";

/// The embedded reasoner backend's name in [`ReasonerSpec::backend`]: the backend of a run
/// that names none (`heuristic` is accepted as another name for it).
pub const EMBEDDED_BACKEND: &str = "embedded";

/// One subtask of a long-horizon instruction: a basic requirement with a task preference.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Subtask {
    /// Position in the instruction's subtask list, from 0.
    pub index: u32,
    /// The whole subtask as text.
    pub text: String,
    /// The basic requirement (`set up a cozy entertainment corner`).
    pub requirement: String,
    /// The task preference (`with seating and media devices`); empty when none was given.
    pub preference: String,
    /// AI2-THOR object types expected to satisfy the subtask, best first (may be empty).
    pub candidate_types: Vec<String>,
}

impl Subtask {
    /// A subtask `index` whose requirement is the whole `text`, with no preference and no
    /// candidate types.
    pub fn new(index: u32, text: impl Into<String>) -> Self {
        let text = text.into();
        Subtask {
            index,
            requirement: text.clone(),
            text,
            preference: String::new(),
            candidate_types: Vec::new(),
        }
    }
}

/// Which reasoner a call uses; endpoints and credentials are the service's configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReasonerSpec {
    /// Backend name as configured on the decision service (`embedded`, `openai`, ...); empty:
    /// the service's default.
    pub backend: String,
    /// Model name for backends that serve several; empty: the backend's default.
    pub model: String,
    /// Sampling temperature; `None`: the backend's default.
    pub temperature: Option<f64>,
    /// Sampling seed; `None`: the backend's default.
    pub seed: Option<u64>,
}

impl ReasonerSpec {
    /// The spec naming `backend` with every other setting left to the backend.
    pub fn backend(backend: impl Into<String>) -> Self {
        ReasonerSpec {
            backend: backend.into(),
            ..ReasonerSpec::default()
        }
    }
}

/// What a reasoner call (or a sum of calls) cost.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReasonerUsage {
    /// The backend that answered (after any fallback).
    pub backend: String,
    /// The model that answered.
    pub model: String,
    /// Model calls made (a cached answer makes none).
    pub calls: u32,
    /// Calls that failed or whose answer was rejected and retried.
    pub failed_calls: u32,
    /// Prompt tokens, summed over calls (0 when the backend does not count tokens).
    pub prompt_tokens: u64,
    /// Completion tokens, summed over calls.
    pub completion_tokens: u64,
    /// Wall time spent in model calls, seconds.
    pub latency_s: f64,
    /// Whether a fallback backend produced the answer.
    pub fallback_used: bool,
}

impl ReasonerUsage {
    /// Adds the counters of `other` to these (backend and model are kept unless empty).
    pub fn add(&mut self, other: &ReasonerUsage) {
        if self.backend.is_empty() {
            self.backend.clone_from(&other.backend);
        }
        if self.model.is_empty() {
            self.model.clone_from(&other.model);
        }
        self.calls += other.calls;
        self.failed_calls += other.failed_calls;
        self.prompt_tokens += other.prompt_tokens;
        self.completion_tokens += other.completion_tokens;
        self.latency_s += other.latency_s;
        self.fallback_used |= other.fallback_used;
    }
}

/// Everything a decision module may need to know about an episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeContext {
    /// The long-horizon instruction `d`.
    pub instruction: String,
    /// The subtasks `d_sub`, as BreakLLM gave them.
    pub subtasks: Vec<Subtask>,
    /// `Sub_Status`, one entry per subtask.
    pub status: Vec<bool>,
    /// The target memory `T_t`, oldest first.
    pub target_memory: Vec<TargetMemoryEntry>,
    /// The object memory `OM_t`.
    pub object_memory: Vec<ObjectMemoryEntry>,
    /// The agent's current pose, when known.
    pub pose: Option<AgentPose>,
    /// Steps taken so far.
    pub step: u32,
    /// The episode's step budget (`Len_max`); 0 when not given.
    pub max_steps: u32,
}

impl EpisodeContext {
    /// Checks the context's consistency (one status per subtask, subtask indices `0..n` in
    /// order, target indices in range, finite coordinates); `InvalidArgument` naming the first
    /// problem.
    pub fn validate(&self) -> Result<(), CoreError> {
        if self.status.len() != self.subtasks.len() {
            return Err(CoreError::invalid_argument(format!(
                "context.status has {} entries but there are {} subtasks",
                self.status.len(),
                self.subtasks.len()
            )));
        }
        for (i, s) in self.subtasks.iter().enumerate() {
            if s.index as usize != i {
                return Err(CoreError::invalid_argument(format!(
                    "context.subtasks[{i}].index is {} (must be {i})",
                    s.index
                )));
            }
        }
        for (i, t) in self.target_memory.iter().enumerate() {
            if !(t.position_xz[0].is_finite() && t.position_xz[1].is_finite()) {
                return Err(CoreError::invalid_argument(format!(
                    "context.target_memory[{i}].position is not finite"
                )));
            }
            if !self.subtasks.is_empty() && t.subtask_index as usize >= self.subtasks.len() {
                return Err(CoreError::invalid_argument(format!(
                    "context.target_memory[{i}].subtask_index is {} but there are {} subtasks",
                    t.subtask_index,
                    self.subtasks.len()
                )));
            }
        }
        for (i, o) in self.object_memory.iter().enumerate() {
            if !(o.center_xz[0].is_finite() && o.center_xz[1].is_finite()) {
                return Err(CoreError::invalid_argument(format!(
                    "context.object_memory[{i}].center is not finite"
                )));
            }
        }
        if let Some(p) = &self.pose
            && !p.is_finite()
        {
            return Err(CoreError::invalid_argument("context.pose is not finite"));
        }
        Ok(())
    }

    /// Indices of the subtasks not done yet.
    pub fn pending(&self) -> Vec<u32> {
        self.status
            .iter()
            .enumerate()
            .filter(|(_, done)| !**done)
            .map(|(i, _)| i as u32)
            .collect()
    }
}

/// A target LocateLLM must not choose (the paper's `Extra_info`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Exclusion {
    /// The object class not to choose; empty: any class at `position`.
    pub object_class: String,
    /// The object-memory id not to choose; `None`: any object of `object_class` (near
    /// `position` when that is given).
    pub object_id: Option<u64>,
    /// The position (x, z) not to choose; `None`: anywhere.
    pub position: Option<[f64; 2]>,
    /// Radius around `position` to avoid, metres; 0: [`DEFAULT_EXCLUSION_RADIUS_M`].
    pub radius_m: f64,
    /// Consecutive failed attempts on this target (`n_CFE`).
    pub failures: u32,
}

impl Exclusion {
    /// The radius in effect (the default when 0 or not finite).
    pub fn radius(&self) -> f64 {
        if self.radius_m.is_finite() && self.radius_m > 0.0 {
            self.radius_m
        } else {
            DEFAULT_EXCLUSION_RADIUS_M
        }
    }

    /// Whether a target of class `object_class`, memory id `object_id`, at `position` is
    /// excluded: the class matches (or the exclusion names none) and the id matches, or, for
    /// targets without a common id, the position is within [`Exclusion::radius`].
    pub fn excludes(&self, object_class: &str, object_id: Option<u64>, position: [f64; 2]) -> bool {
        if !self.object_class.is_empty() && !self.object_class.eq_ignore_ascii_case(object_class) {
            return false;
        }
        if let (Some(a), Some(b)) = (self.object_id, object_id) {
            return a == b;
        }
        match self.position {
            Some(p) => dist2(p, position) <= self.radius().powi(2),
            None => !self.object_class.is_empty(),
        }
    }

    /// The sentence naming this exclusion, e.g. `Sofa (object 3) at (1.25, -0.50)`.
    pub fn describe(&self) -> String {
        let mut s = if self.object_class.is_empty() {
            "any object".to_string()
        } else {
            self.object_class.clone()
        };
        if let Some(id) = self.object_id {
            s.push_str(&format!(" (object {id})"));
        }
        if let Some(p) = self.position {
            s.push_str(&format!(" or position ({:.2}, {:.2})", p[0], p[1]));
        }
        s
    }
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Whether the target was not reached.
pub fn is_failure(feedback: &TargetFeedback) -> bool {
    !matches!(feedback, TargetFeedback::Success)
}

/// Whether two target-memory entries name the same target: the same memory id when both have
/// one, else the same class within [`DEFAULT_EXCLUSION_RADIUS_M`].
fn same_target(a: &TargetMemoryEntry, b: &TargetMemoryEntry) -> bool {
    if !a.target_object.eq_ignore_ascii_case(&b.target_object) {
        return false;
    }
    match (a.object_id, b.object_id) {
        (Some(x), Some(y)) => x == y,
        _ => dist2(a.position_xz, b.position_xz) <= DEFAULT_EXCLUSION_RADIUS_M.powi(2),
    }
}

/// The paper's loop-avoidance rule: `n_CFE`, the number of consecutive failed attempts on the
/// latest target (`TargetObj_{t-1}`) at the end of `target_memory`, and, when
/// `n_CFE >= n_tolerance`, the [`Exclusion`] of that target. Empty otherwise (also when
/// `n_tolerance` is 0, which turns the rule off).
pub fn loop_exclusions(target_memory: &[TargetMemoryEntry], n_tolerance: u32) -> Vec<Exclusion> {
    let Some(last) = target_memory.last() else {
        return Vec::new();
    };
    if n_tolerance == 0 || !is_failure(&last.feedback) {
        return Vec::new();
    }
    let failures = target_memory
        .iter()
        .rev()
        .take_while(|t| is_failure(&t.feedback) && same_target(t, last))
        .count() as u32;
    if failures < n_tolerance {
        return Vec::new();
    }
    vec![Exclusion {
        object_class: last.target_object.clone(),
        object_id: last.object_id,
        position: Some(last.position_xz),
        radius_m: DEFAULT_EXCLUSION_RADIUS_M,
        failures,
    }]
}

/// `a` followed by the entries of `b` that `a` does not already hold.
pub fn merge_exclusions(mut a: Vec<Exclusion>, b: Vec<Exclusion>) -> Vec<Exclusion> {
    for e in b {
        let dup = a.iter().any(|x| {
            x.object_class.eq_ignore_ascii_case(&e.object_class)
                && x.object_id == e.object_id
                && match (x.position, e.position) {
                    (Some(p), Some(q)) => dist2(p, q) < 1e-6,
                    (None, None) => true,
                    _ => false,
                }
        });
        if !dup {
            a.push(e);
        }
    }
    a
}

/// The auxiliary prompt `Extra_info` for `exclusions`, one sentence each, in the paper's form
/// "Do not select `<object>` or `<position>` in the next step."; `None` when there are none.
pub fn extra_info(exclusions: &[Exclusion]) -> Option<String> {
    if exclusions.is_empty() {
        return None;
    }
    let lines: Vec<String> = exclusions
        .iter()
        .map(|e| {
            let mut s = format!("Do not select {} in the next step", e.describe());
            if e.failures > 0 {
                s.push_str(&format!(" (it failed {} times in a row)", e.failures));
            }
            s.push('.');
            s
        })
        .collect();
    Some(lines.join("\n"))
}

/// BreakLLM's input.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BreakRequest {
    /// The episode (for tracing and records); may be empty for a one-off call.
    pub episode_id: String,
    /// The long-horizon instruction `d`.
    pub instruction: String,
    /// The reasoner to use.
    pub reasoner: ReasonerSpec,
}

/// BreakLLM's answer: `(d_sub, Sub_Status)`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Decomposition {
    /// The subtasks, in the order the instruction gives them (at least one).
    pub subtasks: Vec<Subtask>,
    /// The initial status, one `false` per subtask.
    pub status: Vec<bool>,
    /// What the reasoner calls cost.
    pub usage: ReasonerUsage,
}

/// LocateLLM's input.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LocateRequest {
    /// The episode.
    pub episode_id: String,
    /// The reasoner to use.
    pub reasoner: ReasonerSpec,
    /// The episode's context; `None`: read from the memory bank by `episode_id`.
    pub context: Option<EpisodeContext>,
    /// Targets not to choose this time (besides those the service derives from the target
    /// memory with [`loop_exclusions`]).
    pub do_not_select: Vec<Exclusion>,
}

/// A chosen target object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocateTarget {
    /// The object class chosen.
    pub object_class: String,
    /// The object-memory id of the chosen object, when it is one.
    pub object_id: Option<u64>,
    /// Where to go (x, z), world frame, metres.
    pub position: [f64; 2],
}

/// Explore, because nothing known fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExploreDirection {
    /// Heading to explore towards, world yaw in degrees in [0, 360).
    pub yaw_deg: f64,
    /// A point (x, z) to head for, when the module chose one.
    pub position: Option<[f64; 2]>,
}

/// LocateLLM's decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LocateDecision {
    /// Go to this object.
    Target(LocateTarget),
    /// Explore in this direction.
    Explore(ExploreDirection),
}

/// LocateLLM's answer: `TargetObj_t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocateAnswer {
    /// The subtask (index) the decision serves.
    pub subtask_index: u32,
    /// Go to an object, or explore.
    pub decision: LocateDecision,
    /// The module's explanation.
    pub reason: String,
    /// What the reasoner calls cost.
    pub usage: ReasonerUsage,
}

/// StatusMLLM's input.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusRequest {
    /// The episode.
    pub episode_id: String,
    /// The reasoner to use.
    pub reasoner: ReasonerSpec,
    /// The episode's context (instruction, subtasks, previous status, target memory); `None`:
    /// read from the memory bank by `episode_id`.
    pub context: Option<EpisodeContext>,
    /// The current frame `I^t_1`.
    pub frame: Frame,
    /// ε_dis for this judgement: an object farther than this planar distance from the camera,
    /// metres, does not complete a subtask; `None`: the backend's own (1.5, the paper's).
    pub success_distance_m: Option<f64>,
}

/// StatusMLLM's answer: `(Sub_cur, Reason, Sub^t_Status)`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusAnswer {
    /// The subtask (index) judged just completed; `None`: none.
    pub completed_subtask: Option<u32>,
    /// The module's explanation.
    pub reason: String,
    /// The updated status, one entry per subtask (a done subtask stays done).
    pub status: Vec<bool>,
    /// What the reasoner calls cost.
    pub usage: ReasonerUsage,
}

/// BreakLLM: decomposes an instruction.
#[async_trait]
pub trait BreakLlm: Send + Sync {
    /// `(d_sub, Sub_Status) = BreakLLM(d)`; `InvalidArgument` for an empty instruction.
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError>;
}

/// LocateLLM: chooses the next target.
#[async_trait]
pub trait LocateLlm: Send + Sync {
    /// `TargetObj_t = LocateLLM(...)`; `FailedPrecondition` when every subtask is done.
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError>;
}

/// StatusMLLM: judges subtask completion from the current view.
#[async_trait]
pub trait StatusMllm: Send + Sync {
    /// `(Sub_cur, Reason, Sub^t_Status) = StatusMLLM(...)`.
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError>;
}

/// All three decision modules.
pub trait Reasoner: BreakLlm + LocateLlm + StatusMllm {}

impl<T: BreakLlm + LocateLlm + StatusMllm + ?Sized> Reasoner for T {}

/// Reads an episode's context (the memory bank implements this).
#[async_trait]
pub trait EpisodeContextSource: Send + Sync {
    /// The context of `episode_id`; `NotFound` for an unknown episode.
    async fn episode_context(&self, episode_id: &str) -> Result<EpisodeContext, CoreError>;
}

/// Which decision module made a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum DecisionRole {
    /// BreakLLM.
    Break,
    /// LocateLLM.
    Locate,
    /// StatusMLLM.
    Status,
}

impl DecisionRole {
    /// The role's name (`break`, `locate`, `status`), as in prompt file names.
    pub const fn name(self) -> &'static str {
        match self {
            DecisionRole::Break => "break",
            DecisionRole::Locate => "locate",
            DecisionRole::Status => "status",
        }
    }
}

/// One reasoner call (one attempt) and its answer, as the call log keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReasonerCall {
    /// The episode (empty for one-off calls).
    pub episode_id: String,
    /// The episode step of the call (0 when not known).
    pub step: u32,
    /// The decision module.
    pub role: DecisionRole,
    /// The backend that was called.
    pub backend: String,
    /// The model that was called.
    pub model: String,
    /// The prompt file and version (`locate.v1`), or the embedded method's name.
    pub prompt_version: String,
    /// The request as sent (JSON text; images replaced by a short placeholder).
    pub request: String,
    /// The answer as received (raw text), when one came.
    pub answer: Option<String>,
    /// The failure, when the call failed or its answer was rejected.
    pub error: Option<String>,
    /// The kind of that failure (an [`ErrorKind`] name such as
    /// `DeadlineExceeded`).
    pub error_kind: Option<String>,
    /// 1 for the first attempt of a call, 2 for its first retry...
    pub attempt: u32,
    /// Whether the answer came from the response cache (no model call made).
    pub cached: bool,
    /// Prompt tokens of this call (0 when not counted).
    pub prompt_tokens: u64,
    /// Completion tokens of this call.
    pub completion_tokens: u64,
    /// Wall time of this call, seconds.
    pub latency_s: f64,
    /// When the call ended, milliseconds since the Unix epoch.
    pub unix_ms: u64,
}

/// Records every reasoner call and its answer. The memory bank keeps them through its
/// [`ReasonerMemory`](crate::memory::ReasonerMemory) port (the decision service adapts one to
/// this); an in-memory log serves one-off runs and tests.
#[async_trait]
pub trait CallLog: Send + Sync {
    /// Appends `call`.
    async fn record(&self, call: ReasonerCall) -> Result<(), CoreError>;
}

/// Keeps validated answers by request key (a hash of backend, model and the whole prompt), so
/// the same prompt is never sent twice. The memory bank's
/// [`ReasonerMemory`](crate::memory::ReasonerMemory) cache serves as one.
#[async_trait]
pub trait ResponseCache: Send + Sync {
    /// The answer stored under `key`, if any.
    async fn get(&self, key: &str) -> Result<Option<String>, CoreError>;
    /// Stores `answer` under `key` (replacing any).
    async fn put(&self, key: &str, answer: &str) -> Result<(), CoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(
        class: &str,
        id: Option<u64>,
        pos: [f64; 2],
        kind: TargetFeedback,
    ) -> TargetMemoryEntry {
        TargetMemoryEntry {
            target_object: class.to_string(),
            object_id: id,
            position_xz: pos,
            feedback: kind,
            subtask_index: 0,
            step: 0,
        }
    }

    #[test]
    fn exclusion_only_after_n_tolerance_consecutive_failures() {
        let mut memory = vec![entry(
            "Sofa",
            Some(3),
            [1.0, 2.0],
            TargetFeedback::Obstructed,
        )];
        assert!(loop_exclusions(&memory, N_TOLERANCE).is_empty());
        assert!(extra_info(&loop_exclusions(&memory, N_TOLERANCE)).is_none());
        memory.push(entry(
            "Sofa",
            Some(3),
            [1.0, 2.0],
            TargetFeedback::OutOfBounds,
        ));
        let ex = loop_exclusions(&memory, N_TOLERANCE);
        assert_eq!(ex.len(), 1);
        assert_eq!(ex[0].failures, 2);
        assert_eq!(ex[0].object_id, Some(3));
        let text = extra_info(&ex).unwrap();
        assert!(text.starts_with("Do not select Sofa (object 3)"), "{text}");
        assert!(text.contains("in the next step"), "{text}");
        // A success in between resets the count; another target breaks the run.
        memory.push(entry("Sofa", Some(3), [1.0, 2.0], TargetFeedback::Success));
        memory.push(entry(
            "Sofa",
            Some(3),
            [1.0, 2.0],
            TargetFeedback::Obstructed,
        ));
        assert!(loop_exclusions(&memory, N_TOLERANCE).is_empty());
        memory.push(entry(
            "Bed",
            Some(4),
            [5.0, 2.0],
            TargetFeedback::Obstructed,
        ));
        assert!(loop_exclusions(&memory, N_TOLERANCE).is_empty());
        assert!(loop_exclusions(&memory, 1).len() == 1);
        assert!(loop_exclusions(&memory, 0).is_empty());
    }

    #[test]
    fn targets_without_ids_match_by_class_and_position() {
        let memory = vec![
            entry(EXPLORE_TARGET, None, [1.0, 2.0], TargetFeedback::Obstructed),
            entry(
                EXPLORE_TARGET,
                None,
                [1.2, 2.1],
                TargetFeedback::OtherFailure("no path".into()),
            ),
        ];
        let ex = loop_exclusions(&memory, 2);
        assert_eq!(ex.len(), 1);
        assert!(ex[0].excludes(EXPLORE_TARGET, None, [1.1, 2.0]));
        assert!(!ex[0].excludes(EXPLORE_TARGET, None, [3.0, 2.0]));
        assert!(!ex[0].excludes("Sofa", None, [1.1, 2.0]));
        let far = vec![
            entry("Sofa", None, [1.0, 2.0], TargetFeedback::Obstructed),
            entry("Sofa", None, [4.0, 2.0], TargetFeedback::Obstructed),
        ];
        assert!(loop_exclusions(&far, 2).is_empty());
    }

    #[test]
    fn merge_drops_duplicates() {
        let e = Exclusion {
            object_class: "Sofa".into(),
            object_id: Some(1),
            position: Some([0.0, 0.0]),
            radius_m: 0.0,
            failures: 2,
        };
        let merged = merge_exclusions(vec![e.clone()], vec![e.clone()]);
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].radius(), DEFAULT_EXCLUSION_RADIUS_M);
    }

    #[test]
    fn context_validation_names_the_problem() {
        let mut c = EpisodeContext {
            instruction: "x".into(),
            subtasks: vec![Subtask::new(0, "a"), Subtask::new(1, "b")],
            status: vec![false],
            ..EpisodeContext::default()
        };
        assert!(c.validate().unwrap_err().message.contains("status"));
        c.status = vec![true, false];
        assert!(c.validate().is_ok());
        assert_eq!(c.pending(), vec![1]);
        c.subtasks[1].index = 5;
        assert!(c.validate().unwrap_err().message.contains("subtasks[1]"));
    }
}
