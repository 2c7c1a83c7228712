//! BreakLLM: the instruction's clauses, each subtask's candidate types the knowledge types
//! closest to its text.

use async_trait::async_trait;
use serde_json::json;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{BreakLlm, BreakRequest, DecisionRole, Decomposition, Subtask};

use crate::clauses::split_instruction;
use crate::schema::MAX_SUBTASKS;

use super::{EmbeddedBackend, Inner, usage};

impl Inner {
    pub(super) fn decompose(&self, instruction: &str) -> Result<Vec<Subtask>, CoreError> {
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
