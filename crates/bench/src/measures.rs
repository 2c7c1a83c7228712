//! The evaluation measures, habitat-lab style: each measure is a type with `reset`, `update`
//! and `value`, a unique id and the ids of the measures it depends on. A [`Measurements`]
//! container runs them in registration order (a measure's dependencies must be registered
//! before it) and hands each one the values its dependencies already produced this step.
//!
//! The exact definitions are in `docs/metrics.md`. Positions are on the floor plane (x–z,
//! metres); steps count primitive actions, `Done` included.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tpmddn_core::{Action, ActionFeedback, AgentPose};

use crate::error::BenchError;
use crate::goals::{GoalDistance, SubtaskGoal};

/// The paper's success distance ε_dis, metres.
pub const DEFAULT_SUCCESS_DISTANCE_M: f64 = 1.5;
/// The paper's step budget Len_max, primitive actions.
pub const DEFAULT_MAX_STEPS: u32 = 50;

/// What the measures know about the episode being scored.
pub struct EpisodeContext<'a> {
    /// The subtasks' goals (satisfying objects and their footprints), in instruction order.
    pub goals: &'a [SubtaskGoal],
    /// Where the agent started, world frame.
    pub start_pose: AgentPose,
    /// The step budget (Len_max).
    pub max_steps: u32,
    /// The success distance ε_dis, metres.
    pub success_distance_m: f64,
    /// Geodesic distances to each subtask's goal region.
    pub goal_distance: &'a dyn GoalDistance,
}

/// One executed primitive action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEvent {
    /// The step number, from 1 (this action included).
    pub step: u32,
    /// The action.
    pub action: Action,
    /// The simulator's feedback.
    pub feedback: ActionFeedback,
    /// The pose before the action, world frame.
    pub pose_before: AgentPose,
    /// The pose after the action, world frame.
    pub pose: AgentPose,
    /// For `Done`: the subtask the agent declares satisfied; `None` checks every pending one.
    pub declared_subtask: Option<usize>,
}

/// How a subtask was credited.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Credit {
    /// The step of the crediting `Done`.
    pub step: u32,
    /// Index of the credit event (0 for the first `Done` that credited anything).
    pub event: u32,
    /// Instance id of the nearest satisfying object at that moment.
    pub object_id: u32,
    /// Its id in the house (`SceneObject::name`).
    pub object_name: String,
    /// Footprint distance from the agent to it, metres.
    pub distance_m: f64,
    /// The agent's pose at the `Done`.
    pub pose: AgentPose,
}

/// A subtask's path-length-weighted success.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SubtaskSpl {
    /// Whether the subtask was credited.
    pub found: bool,
    /// Geodesic distance from the segment start (previous credit event or the start) to the
    /// subtask's goal region, metres; `None` when unreachable.
    pub shortest_m: Option<f64>,
    /// Path walked from the segment start to the credit (or, uncredited, to now), metres.
    pub travelled_m: f64,
    /// found × shortest / max(travelled, shortest), in [0, 1]; 1 for a found subtask when both
    /// are 0.
    pub spl: f64,
}

/// A measure's current value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MeasureValue {
    /// A count (steps).
    Count(u32),
    /// A length in metres.
    Metres(f64),
    /// A fraction in [0, 1].
    Fraction(f64),
    /// A yes/no.
    Flag(bool),
    /// Per subtask, its credit if it has one.
    Credits(Vec<Option<Credit>>),
    /// Per subtask, its SPL terms.
    Spl(Vec<SubtaskSpl>),
}

/// Values produced so far in this reset or update, by measure id.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeasureValues(BTreeMap<&'static str, MeasureValue>);

impl MeasureValues {
    /// The value of measure `uuid`.
    pub fn get(&self, uuid: &str) -> Option<&MeasureValue> {
        self.0.get(uuid)
    }
    /// A [`MeasureValue::Count`] (0 when absent or of another kind).
    pub fn count(&self, uuid: &str) -> u32 {
        match self.get(uuid) {
            Some(MeasureValue::Count(n)) => *n,
            _ => 0,
        }
    }
    /// A [`MeasureValue::Metres`], [`MeasureValue::Fraction`] as f64 (0 when absent).
    pub fn scalar(&self, uuid: &str) -> f64 {
        match self.get(uuid) {
            Some(MeasureValue::Metres(v) | MeasureValue::Fraction(v)) => *v,
            Some(MeasureValue::Count(n)) => f64::from(*n),
            _ => 0.0,
        }
    }
    /// A [`MeasureValue::Flag`] (false when absent).
    pub fn flag(&self, uuid: &str) -> bool {
        matches!(self.get(uuid), Some(MeasureValue::Flag(true)))
    }
    /// A [`MeasureValue::Credits`] (empty when absent).
    pub fn credits(&self, uuid: &str) -> &[Option<Credit>] {
        match self.get(uuid) {
            Some(MeasureValue::Credits(c)) => c,
            _ => &[],
        }
    }
    /// A [`MeasureValue::Spl`] (empty when absent).
    pub fn spl(&self, uuid: &str) -> &[SubtaskSpl] {
        match self.get(uuid) {
            Some(MeasureValue::Spl(s)) => s,
            _ => &[],
        }
    }
}

/// One measure.
pub trait Measure: Send {
    /// The measure's unique id.
    fn uuid(&self) -> &'static str;
    /// Ids of the measures whose values this one reads; they must be registered before it.
    fn dependencies(&self) -> &'static [&'static str] {
        &[]
    }
    /// Starts a new episode; `deps` holds the dependencies' values after their reset.
    fn reset(&mut self, ctx: &EpisodeContext<'_>, deps: &MeasureValues);
    /// Takes one executed action into account; `deps` holds the dependencies' values after
    /// this same action.
    fn update(&mut self, ctx: &EpisodeContext<'_>, event: &StepEvent, deps: &MeasureValues);
    /// The current value.
    fn value(&self) -> MeasureValue;
}

/// Steps taken: primitive actions since the start, `Done` included (id `steps`).
#[derive(Debug, Default)]
pub struct StepCount {
    steps: u32,
}

impl StepCount {
    /// The id.
    pub const UUID: &'static str = "steps";
}

impl Measure for StepCount {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn reset(&mut self, _: &EpisodeContext<'_>, _: &MeasureValues) {
        self.steps = 0;
    }
    fn update(&mut self, _: &EpisodeContext<'_>, _: &StepEvent, _: &MeasureValues) {
        self.steps += 1;
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Count(self.steps)
    }
}

/// Path walked: the sum of the x–z displacements of every action, metres (id `path_length`).
#[derive(Debug, Default)]
pub struct PathLength {
    metres: f64,
}

impl PathLength {
    /// The id.
    pub const UUID: &'static str = "path_length";
}

impl Measure for PathLength {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn reset(&mut self, _: &EpisodeContext<'_>, _: &MeasureValues) {
        self.metres = 0.0;
    }
    fn update(&mut self, _: &EpisodeContext<'_>, e: &StepEvent, _: &MeasureValues) {
        self.metres += e.pose_before.distance_xz(e.pose.x, e.pose.z);
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Metres(self.metres)
    }
}

/// Which subtasks are credited (id `subtask_success`): a `Done` within ε_dis (footprint
/// distance) of an object satisfying a pending subtask credits it; one `Done` credits every
/// pending subtask so satisfied, or only the declared one when the agent names one.
#[derive(Debug, Default)]
pub struct SubtaskSuccess {
    credits: Vec<Option<Credit>>,
    events: u32,
}

impl SubtaskSuccess {
    /// The id.
    pub const UUID: &'static str = "subtask_success";
}

impl Measure for SubtaskSuccess {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn reset(&mut self, ctx: &EpisodeContext<'_>, _: &MeasureValues) {
        self.credits = vec![None; ctx.goals.len()];
        self.events = 0;
    }
    fn update(&mut self, ctx: &EpisodeContext<'_>, e: &StepEvent, _: &MeasureValues) {
        if e.action != Action::Done {
            return;
        }
        let mut credited = false;
        for (i, goal) in ctx.goals.iter().enumerate() {
            if self.credits[i].is_some() || e.declared_subtask.is_some_and(|d| d != i) {
                continue;
            }
            let Some((object, d)) = goal.nearest(e.pose.x, e.pose.z) else {
                continue;
            };
            if d <= ctx.success_distance_m {
                self.credits[i] = Some(Credit {
                    step: e.step,
                    event: self.events,
                    object_id: object.id,
                    object_name: object.name.clone(),
                    distance_m: d,
                    pose: e.pose,
                });
                credited = true;
            }
        }
        if credited {
            self.events += 1;
        }
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Credits(self.credits.clone())
    }
}

/// Whether every subtask is credited (id `success`; the per-episode term of SR).
#[derive(Debug, Default)]
pub struct Success {
    success: bool,
}

impl Success {
    /// The id.
    pub const UUID: &'static str = "success";
    fn compute(deps: &MeasureValues) -> bool {
        let c = deps.credits(SubtaskSuccess::UUID);
        !c.is_empty() && c.iter().all(Option::is_some)
    }
}

impl Measure for Success {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn dependencies(&self) -> &'static [&'static str] {
        &[SubtaskSuccess::UUID]
    }
    fn reset(&mut self, _: &EpisodeContext<'_>, deps: &MeasureValues) {
        self.success = Self::compute(deps);
    }
    fn update(&mut self, _: &EpisodeContext<'_>, _: &StepEvent, deps: &MeasureValues) {
        self.success = Self::compute(deps);
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Flag(self.success)
    }
}

/// Share of the episode's subtasks credited (id `isr`; the per-episode term of ISR).
#[derive(Debug, Default)]
pub struct IndependentSuccess {
    fraction: f64,
}

impl IndependentSuccess {
    /// The id.
    pub const UUID: &'static str = "isr";
    fn compute(deps: &MeasureValues) -> f64 {
        let c = deps.credits(SubtaskSuccess::UUID);
        if c.is_empty() {
            return 0.0;
        }
        c.iter().filter(|c| c.is_some()).count() as f64 / c.len() as f64
    }
}

impl Measure for IndependentSuccess {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn dependencies(&self) -> &'static [&'static str] {
        &[SubtaskSuccess::UUID]
    }
    fn reset(&mut self, _: &EpisodeContext<'_>, deps: &MeasureValues) {
        self.fraction = Self::compute(deps);
    }
    fn update(&mut self, _: &EpisodeContext<'_>, _: &StepEvent, deps: &MeasureValues) {
        self.fraction = Self::compute(deps);
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Fraction(self.fraction)
    }
}

/// Per-subtask SPL terms (id `subtask_spl`). Segments run between credit events: a subtask
/// credited at event k is measured from the pose of event k − 1 (or the start): shortest is
/// the geodesic distance from there to its goal region, travelled the path walked from there
/// to event k. Subtasks credited by the same `Done` share the segment.
#[derive(Debug, Default)]
pub struct SubtaskSplMeasure {
    segment_start: Option<AgentPose>,
    segment_path_m: f64,
    path_now_m: f64,
    terms: Vec<SubtaskSpl>,
    seen_events: u32,
}

impl SubtaskSplMeasure {
    /// The id.
    pub const UUID: &'static str = "subtask_spl";

    fn open_segment(&mut self, ctx: &EpisodeContext<'_>, from: AgentPose) {
        self.segment_start = Some(from);
        self.segment_path_m = self.path_now_m;
        for (i, t) in self.terms.iter_mut().enumerate() {
            if !t.found {
                t.shortest_m = ctx.goal_distance.to_goal(i, [from.x, from.z]);
                t.travelled_m = 0.0;
            }
        }
    }
}

/// found × shortest / max(travelled, shortest), with 1 for a found subtask when both are 0 (or
/// when the shortest distance is unknown).
pub fn spl_term(found: bool, shortest_m: Option<f64>, travelled_m: f64) -> f64 {
    if !found {
        return 0.0;
    }
    let Some(shortest) = shortest_m else {
        return 1.0;
    };
    let denom = travelled_m.max(shortest);
    if denom <= 0.0 { 1.0 } else { shortest / denom }
}

impl Measure for SubtaskSplMeasure {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn dependencies(&self) -> &'static [&'static str] {
        &[SubtaskSuccess::UUID, PathLength::UUID]
    }
    fn reset(&mut self, ctx: &EpisodeContext<'_>, deps: &MeasureValues) {
        self.path_now_m = deps.scalar(PathLength::UUID);
        self.terms = vec![
            SubtaskSpl {
                found: false,
                shortest_m: None,
                travelled_m: 0.0,
                spl: 0.0,
            };
            ctx.goals.len()
        ];
        self.seen_events = 0;
        self.open_segment(ctx, ctx.start_pose);
    }
    fn update(&mut self, ctx: &EpisodeContext<'_>, e: &StepEvent, deps: &MeasureValues) {
        self.path_now_m = deps.scalar(PathLength::UUID);
        let travelled = self.path_now_m - self.segment_path_m;
        let credits = deps.credits(SubtaskSuccess::UUID);
        let mut new_event = false;
        for (i, t) in self.terms.iter_mut().enumerate() {
            if t.found {
                continue;
            }
            t.travelled_m = travelled;
            if let Some(Some(c)) = credits.get(i)
                && c.event >= self.seen_events
            {
                t.found = true;
                t.spl = spl_term(true, t.shortest_m, travelled);
                new_event = true;
            }
        }
        if new_event {
            self.seen_events += 1;
            self.open_segment(ctx, e.pose);
        }
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Spl(self.terms.clone())
    }
}

/// Mean of the subtasks' SPL terms (id `ispl`; the per-episode term of ISPL).
#[derive(Debug, Default)]
pub struct Ispl {
    value: f64,
}

impl Ispl {
    /// The id.
    pub const UUID: &'static str = "ispl";
    fn compute(deps: &MeasureValues) -> f64 {
        let s = deps.spl(SubtaskSplMeasure::UUID);
        if s.is_empty() {
            return 0.0;
        }
        s.iter().map(|t| t.spl).sum::<f64>() / s.len() as f64
    }
}

impl Measure for Ispl {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn dependencies(&self) -> &'static [&'static str] {
        &[SubtaskSplMeasure::UUID]
    }
    fn reset(&mut self, _: &EpisodeContext<'_>, deps: &MeasureValues) {
        self.value = Self::compute(deps);
    }
    fn update(&mut self, _: &EpisodeContext<'_>, _: &StepEvent, deps: &MeasureValues) {
        self.value = Self::compute(deps);
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Fraction(self.value)
    }
}

/// Whether the episode is over (id `episode_over`): every subtask credited, or `max_steps`
/// actions taken.
#[derive(Debug, Default)]
pub struct EpisodeOver {
    over: bool,
}

impl EpisodeOver {
    /// The id.
    pub const UUID: &'static str = "episode_over";
}

impl Measure for EpisodeOver {
    fn uuid(&self) -> &'static str {
        Self::UUID
    }
    fn dependencies(&self) -> &'static [&'static str] {
        &[StepCount::UUID, Success::UUID]
    }
    fn reset(&mut self, ctx: &EpisodeContext<'_>, deps: &MeasureValues) {
        self.over = deps.flag(Success::UUID) || ctx.max_steps == 0;
    }
    fn update(&mut self, ctx: &EpisodeContext<'_>, _: &StepEvent, deps: &MeasureValues) {
        self.over = deps.flag(Success::UUID) || deps.count(StepCount::UUID) >= ctx.max_steps;
    }
    fn value(&self) -> MeasureValue {
        MeasureValue::Flag(self.over)
    }
}

/// A set of measures run in order.
pub struct Measurements {
    measures: Vec<Box<dyn Measure>>,
    values: MeasureValues,
}

impl std::fmt::Debug for Measurements {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Measurements")
            .field(
                "measures",
                &self.measures.iter().map(|m| m.uuid()).collect::<Vec<_>>(),
            )
            .field("values", &self.values)
            .finish()
    }
}

impl Measurements {
    /// The measures in `measures`, in that order; errors when an id repeats or a dependency is
    /// not registered before the measure that needs it.
    pub fn new(measures: Vec<Box<dyn Measure>>) -> Result<Self, BenchError> {
        let mut seen: Vec<&'static str> = Vec::new();
        for m in &measures {
            if seen.contains(&m.uuid()) {
                return Err(BenchError::Settings(format!(
                    "measure {} is registered twice",
                    m.uuid()
                )));
            }
            if let Some(d) = m.dependencies().iter().find(|d| !seen.contains(d)) {
                return Err(BenchError::Settings(format!(
                    "measure {} depends on {d}, which is not registered before it",
                    m.uuid()
                )));
            }
            seen.push(m.uuid());
        }
        Ok(Measurements {
            measures,
            values: MeasureValues::default(),
        })
    }

    /// The benchmark's measures: steps, path length, subtask success, success, ISR, subtask
    /// SPL, ISPL and episode over.
    pub fn standard() -> Self {
        let measures: Vec<Box<dyn Measure>> = vec![
            Box::new(StepCount::default()),
            Box::new(PathLength::default()),
            Box::new(SubtaskSuccess::default()),
            Box::new(Success::default()),
            Box::new(IndependentSuccess::default()),
            Box::new(SubtaskSplMeasure::default()),
            Box::new(Ispl::default()),
            Box::new(EpisodeOver::default()),
        ];
        Measurements {
            measures,
            values: MeasureValues::default(),
        }
    }

    /// Resets every measure for a new episode.
    pub fn reset(&mut self, ctx: &EpisodeContext<'_>) {
        self.values = MeasureValues::default();
        for m in &mut self.measures {
            m.reset(ctx, &self.values);
            self.values.0.insert(m.uuid(), m.value());
        }
    }

    /// Updates every measure with one executed action.
    pub fn update(&mut self, ctx: &EpisodeContext<'_>, event: &StepEvent) {
        for m in &mut self.measures {
            m.update(ctx, event, &self.values);
            self.values.0.insert(m.uuid(), m.value());
        }
    }

    /// The current values.
    pub fn values(&self) -> &MeasureValues {
        &self.values
    }

    /// The ids of the measures, in order.
    pub fn ids(&self) -> Vec<&'static str> {
        self.measures.iter().map(|m| m.uuid()).collect()
    }
}
