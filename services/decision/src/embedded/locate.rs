//! LocateLLM: the best-fitting remembered object for a pending subtask, else exploration
//! towards the least-visited direction.

use async_trait::async_trait;
use serde_json::json;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{
    DecisionRole, EXPLORE_TARGET, EpisodeContext, Exclusion, ExploreDirection, LocateAnswer,
    LocateDecision, LocateLlm, LocateRequest, LocateTarget,
};
use tpmddn_core::memory::{ObjectMemoryEntry, TargetFeedback};

use crate::roles::prepare_locate;
use crate::schema::explore_point;

use super::scoring::rank_of;
use super::{EmbeddedBackend, Inner, usage};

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

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl Inner {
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

    pub(super) fn locate(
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
