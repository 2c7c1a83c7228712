//! The bounds of the requests of the mapping, decision, planner, policy and detector services,
//! checked by their server adapters before a request is converted or any work is done (the
//! simulator's are in [`crate::simulator`], the episodes API's and the leaderboard's in their
//! crates). Every message names the field (`context.subtasks: at most 64 items, got 65`).
//!
//! | what | bound |
//! |---|---|
//! | ids (`episode_id`) | [`MAX_ID_BYTES`] |
//! | names (reasoner backend and model, policy, object classes and types) | [`MAX_LABEL_BYTES`] |
//! | texts (instruction, subtask texts) | [`MAX_TEXT_BYTES`] |
//! | frames and images in one request | [`MAX_FRAMES`], each at most [`MAX_FRAME_PIXELS`], together at most [`MAX_REQUEST_PIXELS`] |
//! | subtasks, and status entries | [`MAX_SUBTASKS`] |
//! | candidate types of a subtask, object classes asked for | [`MAX_TYPES`] |
//! | target memory entries, exclusions, failure history | [`MAX_HISTORY`] |
//! | object memory entries | [`MAX_OBJECTS`] |
//! | grids in one request | [`MAX_GRIDS`] |
//!
//! Frames are bounded by pixels before they are decoded: run-length coded frames are tiny on
//! the wire, so the message limit alone does not bound what decoding them allocates.

use tpmddn_core::CoreError;
use tpmddn_core::limits::{
    MAX_ID_BYTES, MAX_LABEL_BYTES, MAX_TEXT_BYTES, check_items, check_len, check_strings,
};

use crate::v1 as pb;

/// Most frames (or detector images) in one request: the most views of a panorama.
pub const MAX_FRAMES: usize = tpmddn_core::scene::MAX_PANORAMA_VIEWS as usize;

/// Largest frame, pixels: the simulator's ([`tpmddn_core::scene::MAX_FRAME_PIXELS`],
/// 1024 × 1024).
pub const MAX_FRAME_PIXELS: u64 = tpmddn_core::scene::MAX_FRAME_PIXELS;

/// Most pixels of all the frames of one request together: a panorama's
/// ([`tpmddn_core::scene::MAX_PANORAMA_PIXELS`], 12 views of 640 × 480).
pub const MAX_REQUEST_PIXELS: u64 = tpmddn_core::scene::MAX_PANORAMA_PIXELS;

/// Most subtasks of an instruction.
pub const MAX_SUBTASKS: usize = 64;

/// Most object types a subtask may name, or a request may ask for.
pub const MAX_TYPES: usize = 1024;

/// Most target-memory entries, exclusions or failure events in one request.
pub const MAX_HISTORY: usize = 10_000;

/// Most remembered objects in one request.
pub const MAX_OBJECTS: usize = 50_000;

/// Most grids in one request.
pub const MAX_GRIDS: usize = 8;

/// Checks the count and the declared sizes of `frames` (`(width, height)` each).
pub fn check_frame_sizes(
    field: &str,
    sizes: impl ExactSizeIterator<Item = (u32, u32)>,
) -> Result<(), CoreError> {
    check_items(field, sizes.len(), MAX_FRAMES)?;
    let mut total = 0u64;
    for (i, (w, h)) in sizes.enumerate() {
        let pixels = u64::from(w) * u64::from(h);
        if pixels > MAX_FRAME_PIXELS {
            return Err(CoreError::invalid_argument(format!(
                "{field}[{i}]: a {w}x{h} frame has more than {MAX_FRAME_PIXELS} pixels"
            )));
        }
        total += pixels;
    }
    if total > MAX_REQUEST_PIXELS {
        return Err(CoreError::invalid_argument(format!(
            "{field}: {total} pixels in all, more than the {MAX_REQUEST_PIXELS} one request may carry"
        )));
    }
    Ok(())
}

/// Checks wire frames.
pub fn check_frames(field: &str, frames: &[pb::Frame]) -> Result<(), CoreError> {
    check_frame_sizes(field, frames.iter().map(|f| (f.width, f.height)))
}

fn check_reasoner(field: &str, r: Option<&pb::ReasonerSpec>) -> Result<(), CoreError> {
    if let Some(r) = r {
        check_len(&format!("{field}.backend"), &r.backend, MAX_LABEL_BYTES)?;
        check_len(&format!("{field}.model"), &r.model, MAX_LABEL_BYTES)?;
    }
    Ok(())
}

fn check_subtasks(field: &str, subtasks: &[pb::Subtask]) -> Result<(), CoreError> {
    check_items(field, subtasks.len(), MAX_SUBTASKS)?;
    for (i, s) in subtasks.iter().enumerate() {
        let f = format!("{field}[{i}]");
        check_len(&format!("{f}.text"), &s.text, MAX_TEXT_BYTES)?;
        check_len(&format!("{f}.requirement"), &s.requirement, MAX_TEXT_BYTES)?;
        check_len(&format!("{f}.preference"), &s.preference, MAX_TEXT_BYTES)?;
        check_strings(
            &format!("{f}.candidate_types"),
            &s.candidate_types,
            MAX_TYPES,
            MAX_LABEL_BYTES,
        )?;
    }
    Ok(())
}

fn check_context(field: &str, c: Option<&pb::EpisodeContext>) -> Result<(), CoreError> {
    let Some(c) = c else {
        return Ok(());
    };
    check_len(
        &format!("{field}.instruction"),
        &c.instruction,
        MAX_TEXT_BYTES,
    )?;
    check_subtasks(&format!("{field}.subtasks"), &c.subtasks)?;
    check_items(&format!("{field}.status"), c.status.len(), MAX_SUBTASKS)?;
    check_items(
        &format!("{field}.target_memory"),
        c.target_memory.len(),
        MAX_HISTORY,
    )?;
    check_items(
        &format!("{field}.object_memory"),
        c.object_memory.len(),
        MAX_OBJECTS,
    )
}

/// `BreakLlm/Break`.
pub fn check_break(r: &pb::BreakRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_len("instruction", &r.instruction, MAX_TEXT_BYTES)?;
    check_reasoner("reasoner", r.reasoner.as_ref())
}

/// `LocateLlm/Locate`.
pub fn check_locate(r: &pb::LocateRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_reasoner("reasoner", r.reasoner.as_ref())?;
    check_context("context", r.context.as_ref())?;
    check_items("do_not_select", r.do_not_select.len(), MAX_HISTORY)
}

/// `StatusMllm/UpdateStatus`.
pub fn check_status(r: &pb::StatusRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_reasoner("reasoner", r.reasoner.as_ref())?;
    check_context("context", r.context.as_ref())?;
    check_frames("frame", r.frame.as_slice())
}

/// `Mapping/Integrate`.
pub fn check_integrate(r: &pb::IntegrateRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_frames("frames", &r.frames)
}

/// `Mapping/ListObjects`.
pub fn check_list_objects(r: &pb::ListObjectsRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_strings(
        "object_classes",
        &r.object_classes,
        MAX_TYPES,
        MAX_LABEL_BYTES,
    )
}

/// `Mapping/GetGrids` and `Mapping/Reset`: only the episode id is unbounded text.
pub fn check_episode_id(episode_id: &str) -> Result<(), CoreError> {
    check_len("episode_id", episode_id, MAX_ID_BYTES)
}

/// `Planner/Plan`.
pub fn check_plan(r: &pb::PlanRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_items("grids", r.grids.len(), MAX_GRIDS)
}

/// `Planner/Correct`.
pub fn check_correct(r: &pb::CorrectRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_items("history", r.history.len(), MAX_HISTORY)?;
    check_items("grids", r.grids.len(), MAX_GRIDS)
}

/// `Policy/Act`.
pub fn check_act(r: &pb::ActRequest) -> Result<(), CoreError> {
    check_len("episode_id", &r.episode_id, MAX_ID_BYTES)?;
    check_len("policy", &r.policy, MAX_LABEL_BYTES)?;
    check_strings(
        "candidate_types",
        &r.candidate_types,
        MAX_TYPES,
        MAX_LABEL_BYTES,
    )?;
    if let Some(s) = &r.subtask {
        check_subtasks("subtask", std::slice::from_ref(s))?;
    }
    check_frames("frame", r.frame.as_slice())
}

/// `Detector/Detect`.
pub fn check_detect(r: &pb::DetectRequest) -> Result<(), CoreError> {
    check_frame_sizes("images", r.images.iter().map(|i| (i.width, i.height)))?;
    check_strings("classes", &r.classes, MAX_TYPES, MAX_LABEL_BYTES)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: u32, height: u32) -> pb::Frame {
        pb::Frame {
            width,
            height,
            ..Default::default()
        }
    }

    #[test]
    fn frames_are_bounded_by_count_size_and_total_before_decoding() {
        assert!(check_frames("frames", &vec![frame(300, 300); 12]).is_ok());
        assert!(check_frames("frames", &vec![frame(640, 480); 12]).is_ok());
        let e = check_frames("frames", &vec![frame(1, 1); 361]).unwrap_err();
        assert_eq!(e.message, "frames: at most 360 items, got 361");
        let e = check_frames("frames", &[frame(300, 300), frame(2048, 2048)]).unwrap_err();
        assert_eq!(
            e.message,
            "frames[1]: a 2048x2048 frame has more than 1048576 pixels"
        );
        let e = check_frames("frames", &vec![frame(1024, 1024); 4]).unwrap_err();
        assert!(
            e.message.starts_with("frames: 4194304 pixels in all"),
            "{}",
            e.message
        );
    }

    #[test]
    fn each_request_names_the_field_over_its_bound() {
        let r = pb::BreakRequest {
            instruction: "x".repeat(MAX_TEXT_BYTES + 1),
            ..Default::default()
        };
        assert!(
            check_break(&r)
                .unwrap_err()
                .message
                .starts_with("instruction: at most")
        );
        let r = pb::LocateRequest {
            context: Some(pb::EpisodeContext {
                subtasks: vec![pb::Subtask::default(); MAX_SUBTASKS + 1],
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(
            check_locate(&r).unwrap_err().message,
            "context.subtasks: at most 64 items, got 65"
        );
        let r = pb::ListObjectsRequest {
            episode_id: "e".repeat(129),
            ..Default::default()
        };
        assert_eq!(
            check_list_objects(&r).unwrap_err().message,
            "episode_id: at most 128 bytes, got 129"
        );
        let r = pb::ActRequest {
            candidate_types: vec!["Chair".into(), "x".repeat(300)],
            ..Default::default()
        };
        assert_eq!(
            check_act(&r).unwrap_err().message,
            "candidate_types[1]: at most 256 bytes, got 300"
        );
    }
}
