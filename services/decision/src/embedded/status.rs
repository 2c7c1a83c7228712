//! StatusMLLM: a detection in the frame within the success distance whose type fits a pending
//! subtask completes it.

use async_trait::async_trait;
use serde_json::json;
use tpmddn_core::decision::{
    DecisionRole, EpisodeContext, StatusAnswer, StatusMllm, StatusRequest,
};
use tpmddn_core::{CoreError, Frame};

use crate::detections::{Detection, detections};
use crate::roles::prepare_status;

use super::scoring::rank_of;
use super::{EmbeddedBackend, Inner, usage};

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

impl Inner {
    /// StatusMLLM's verdict on `frame`: the pending subtasks a detection within `reach_m`
    /// (ε_dis, metres; `None`: the configured one) confirms.
    pub(super) fn judge(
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
