//! Aggregate measures and episode records as the APIs show them (with the reasoner's cost),
//! and their wire forms.

use serde::{Deserialize, Serialize};
use tpmddn_bench::record::{EpisodeRecord, Metrics, StopReason};
use tpmddn_core::ErrorKind;
use tpmddn_core::decision::ReasonerUsage;
use tpmddn_proto::v1 as pb;

/// Aggregate measures with the reasoner cost summed over the episodes (`Metrics`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsView {
    /// The paper's measures (`tpmddn_bench::record::Metrics`).
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Reasoner cost summed over the episodes.
    pub usage: ReasonerUsage,
}

impl MetricsView {
    /// The measures over `episodes` (each record with its reasoner cost, summed by
    /// [`ReasonerUsage::add`]: the backend and model named are the first ones a cost names).
    pub fn from_episodes<'a>(
        episodes: impl IntoIterator<Item = (&'a EpisodeRecord, &'a ReasonerUsage)>,
    ) -> MetricsView {
        let mut records = Vec::new();
        let mut usage = ReasonerUsage::default();
        for (record, u) in episodes {
            records.push(record.clone());
            usage.add(u);
        }
        MetricsView {
            metrics: Metrics::from_records(&records),
            usage,
        }
    }
}

/// One episode's record (`EpisodeRecord`): the evaluator's record and the reasoner cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecordView {
    /// The evaluator's record (`tpmddn_bench::record::EpisodeRecord`).
    #[serde(flatten)]
    pub record: EpisodeRecord,
    /// Reasoner cost of the episode.
    pub usage: ReasonerUsage,
    /// Wall time of the agent's slow-tempo rounds (panorama, map, locate, plan), seconds; 0
    /// for agents without tempos (the reference agents, a replayed submission).
    #[serde(default)]
    pub slow_tempo_s: f64,
    /// Wall time of the agent choosing fast-tempo actions, seconds; 0 for agents without
    /// tempos.
    #[serde(default)]
    pub fast_tempo_s: f64,
}

impl EpisodeRecordView {
    /// `record` with no reasoner cost and no tempo times (a replayed submission, a reference
    /// agent).
    pub fn without_cost(record: EpisodeRecord) -> Self {
        EpisodeRecordView {
            record,
            usage: ReasonerUsage::default(),
            slow_tempo_s: 0.0,
            fast_tempo_s: 0.0,
        }
    }
}

/// The wire form of aggregate measures.
pub fn metrics_to_wire(m: &MetricsView) -> pb::Metrics {
    pb::Metrics {
        episodes: m.metrics.episodes,
        sr: m.metrics.sr,
        isr: m.metrics.isr,
        ispl: m.metrics.ispl,
        stl: m.metrics.stl,
        subtasks: m.metrics.subtasks,
        subtasks_found: m.metrics.subtasks_found,
        mean_episode_s: m.metrics.mean_episode_s,
        usage: Some(m.usage.clone().into()),
    }
}

fn stop_reason_to_wire(s: StopReason) -> pb::StopReason {
    match s {
        StopReason::AllDone => pb::StopReason::AllDone,
        StopReason::MaxSteps => pb::StopReason::MaxSteps,
        StopReason::GaveUp => pb::StopReason::GaveUp,
        StopReason::Error => pb::StopReason::Error,
        StopReason::TimedOut => pb::StopReason::TimedOut,
    }
}

/// The wire form of an episode record. An episode that could not be run carries its cause
/// with its kind (`Internal` for a record written before kinds were kept).
pub fn record_to_wire(v: &EpisodeRecordView) -> pb::EpisodeRecord {
    let r = &v.record;
    pb::EpisodeRecord {
        episode_id: r.episode_id.clone(),
        repeat: r.repeat,
        house_id: r.house_id.clone(),
        instruction: r.instruction.clone(),
        stop_reason: stop_reason_to_wire(r.stop_reason) as i32,
        success: r.success,
        steps: r.steps,
        path_length_m: r.path_length_m,
        subtasks: r
            .subtasks
            .iter()
            .map(|s| pb::SubtaskResult {
                index: s.index,
                text: s.text.clone(),
                found: s.found,
                found_step: s.found_step,
                found_object: s.found_object.clone(),
                shortest_path_m: s.shortest_path_m.unwrap_or(0.0),
                path_length_m: s.path_length_m,
                spl: s.spl,
            })
            .collect(),
        isr: r.isr,
        ispl: r.ispl,
        wall_time_s: r.wall_time_s,
        slow_tempo_s: v.slow_tempo_s,
        fast_tempo_s: v.fast_tempo_s,
        usage: Some(v.usage.clone().into()),
        error: r.error.as_ref().map(|m| pb::ErrorDetail {
            kind: r.error_kind.unwrap_or(ErrorKind::Internal).to_string(),
            message: m.clone(),
            field: String::new(),
        }),
    }
}
