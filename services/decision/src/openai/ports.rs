//! The three ports: each renders its prompt, StatusMLLM with the frame as a PNG image when
//! asked, and completes it to a validated answer.

use async_trait::async_trait;
use base64::Engine;
use serde_json::{Value, json};
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, LocateAnswer, LocateLlm, LocateRequest, StatusAnswer,
    StatusMllm, StatusRequest,
};
use tpmddn_core::{CoreError, Frame};

use crate::detections::{describe, detections};
use crate::error::DecisionError;
use crate::prompts::{
    BREAK_V1, LOCATE_V1, Prompt, STATUS_V1, locate_values, subtasks_text, target_memory_text,
};
use crate::roles::{prepare_locate, prepare_status};
use crate::schema::{parse_break, parse_locate, parse_status};

use super::{CallMeta, OpenAiBackend};

/// The frame's RGB as a PNG file.
pub fn frame_png(frame: &Frame) -> Result<Vec<u8>, DecisionError> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, frame.width, frame.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| DecisionError::Inference(format!("encoding the frame as PNG: {e}")))?;
        writer
            .write_image_data(&frame.rgb)
            .map_err(|e| DecisionError::Inference(format!("encoding the frame as PNG: {e}")))?;
    }
    Ok(out)
}

/// The frame as a `data:image/png;base64,...` URL.
pub fn frame_data_url(frame: &Frame) -> Result<String, DecisionError> {
    let png = frame_png(frame)?;
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    ))
}

fn system_and_user(prompt: &Prompt, user: Value) -> Vec<Value> {
    vec![
        json!({"role": "system", "content": prompt.system()}),
        json!({"role": "user", "content": user}),
    ]
}

#[async_trait]
impl BreakLlm for OpenAiBackend {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        let instruction = request.instruction.trim();
        if instruction.is_empty() {
            return Err(CoreError::invalid_argument("instruction is empty"));
        }
        let types = self.config.object_types.join(", ");
        let user = BREAK_V1.render_user(&[("instruction", instruction), ("object_types", &types)]);
        let known = &self.config.object_types;
        let (subtasks, usage) = self
            .complete(
                CallMeta {
                    episode_id: &request.episode_id,
                    step: 0,
                    prompt: BREAK_V1,
                },
                &request.reasoner,
                system_and_user(&BREAK_V1, Value::String(user)),
                |content| parse_break(content, known),
            )
            .await?;
        Ok(Decomposition {
            status: vec![false; subtasks.len()],
            subtasks,
            usage,
        })
    }
}

#[async_trait]
impl LocateLlm for OpenAiBackend {
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        let (context, exclusions, extra) = prepare_locate(&request, self.config.n_tolerance)?;
        let values = locate_values(&context, extra.as_deref());
        let refs: Vec<(&str, &str)> = values.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let user = LOCATE_V1.render_user(&refs);
        let (choice, usage) = self
            .complete(
                CallMeta {
                    episode_id: &request.episode_id,
                    step: context.step,
                    prompt: LOCATE_V1,
                },
                &request.reasoner,
                system_and_user(&LOCATE_V1, Value::String(user)),
                |content| parse_locate(content, &context, &exclusions),
            )
            .await?;
        Ok(LocateAnswer {
            subtask_index: choice.subtask_index,
            decision: choice.decision,
            reason: choice.reason,
            usage,
        })
    }
}

#[async_trait]
impl StatusMllm for OpenAiBackend {
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        let context = prepare_status(&request)?;
        let seen = describe(&detections(&request.frame));
        let distance = format!(
            "{:.2}",
            request
                .success_distance_m
                .unwrap_or(self.config.success_distance_m)
        );
        let user = STATUS_V1.render_user(&[
            ("instruction", context.instruction.as_str()),
            (
                "subtasks",
                &subtasks_text(&context.subtasks, &context.status),
            ),
            ("target_memory", &target_memory_text(&context.target_memory)),
            ("detections", &seen),
            ("success_distance_m", &distance),
        ]);
        let content = if self.config.send_images {
            let url = frame_data_url(&request.frame)?;
            json!([
                {"type": "text", "text": user},
                {"type": "image_url", "image_url": {"url": url}},
            ])
        } else {
            Value::String(user)
        };
        let (judgement, usage) = self
            .complete(
                CallMeta {
                    episode_id: &request.episode_id,
                    step: context.step,
                    prompt: STATUS_V1,
                },
                &request.reasoner,
                system_and_user(&STATUS_V1, content),
                |content| parse_status(content, &context),
            )
            .await?;
        Ok(StatusAnswer {
            completed_subtask: judgement.completed_subtask,
            reason: judgement.reason,
            status: judgement.status,
            usage,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_encode_as_png() {
        let frame = crate::detections::tests::sofa_frame(1.0);
        let png = frame_png(&frame).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(
            frame_data_url(&frame)
                .unwrap()
                .starts_with("data:image/png;base64,iVBOR")
        );
    }
}
