//! Top-down pictures of episodes: the house map (rooms, walls, objects), the subtasks'
//! satisfying objects ringed, the trajectory in the caller's colours, the start and end poses
//! and the targets with their feedback. North-up: +x to the right, +z up the image.

use tpmddn_core::memory::{TargetFeedback, TargetMemoryEntry};
use tpmddn_core::{Action, ActionFeedback, AgentPose, CoreError};
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::images::{TopDownView, top_down_map_at};

use crate::episode::Episode;
use crate::record::EpisodeRecord;

/// A top-down PNG of an episode, north-up (+x right, +z up the image).
#[derive(Debug, Clone, PartialEq)]
pub struct TopDownPicture {
    /// The PNG file.
    pub png: Vec<u8>,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Metres a pixel.
    pub metres_per_pixel: f64,
    /// World x of the left edge, metres.
    pub left_x: f64,
    /// World z of the top edge, metres.
    pub top_z: f64,
}

/// One action of an episode's trajectory as it is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnStep {
    /// The action.
    pub action: Action,
    /// Its feedback (a failed action gets a black dot).
    pub feedback: ActionFeedback,
    /// The pose after it, world frame.
    pub pose: AgentPose,
    /// The colour of the line from the previous pose to `pose`, RGB.
    pub color: [u8; 3],
}

/// Draws the run of `episode` that `record` scores, its `steps` in order and the `targets` it
/// chose, over the top-down map of `house`, the longest side at most `max_side_px` pixels
/// (0: 800).
pub fn trajectory_picture(
    house: &PreparedHouse,
    episode: &Episode,
    record: &EpisodeRecord,
    steps: &[DrawnStep],
    targets: &[TargetMemoryEntry],
    max_side_px: u32,
) -> Result<TopDownPicture, CoreError> {
    let scene = &house.scene;
    let max_side = if max_side_px == 0 {
        800
    } else {
        max_side_px.clamp(64, 8192)
    };
    let b = scene.bounds_xz();
    let span = (b[2] - b[0]).max(b[3] - b[1]).max(0.5);
    let scale = ((f64::from(max_side) - 48.0) / span).clamp(4.0, 200.0);
    let view = TopDownView::of(scene, scale);
    let mut canvas = top_down_map_at(scene, None, None, scale);
    // The objects that satisfy each subtask, ringed (ground truth: this picture is for people).
    for (k, sub) in episode.subtasks.iter().enumerate() {
        let found = record.subtasks.get(k).is_some_and(|s| s.found);
        let color = if found { [20, 160, 60] } else { [200, 30, 30] };
        for o in &sub.objects {
            if let Some(so) = scene.object(o.id)
                && let Some(bx) = scene.boxes.get(&so.id)
            {
                let c = view.px(bx.center[0], bx.center[2]);
                let r = 0.35 * scale;
                for i in 0..48 {
                    let a0 = f64::from(i) / 48.0 * std::f64::consts::TAU;
                    let a1 = f64::from(i + 1) / 48.0 * std::f64::consts::TAU;
                    canvas.line(
                        [c[0] + r * a0.cos(), c[1] + r * a0.sin()],
                        [c[0] + r * a1.cos(), c[1] + r * a1.sin()],
                        color,
                        2.0,
                    );
                }
                canvas.text(
                    c[0] as i64 + r as i64,
                    c[1] as i64 - r as i64,
                    &format!("{}", k + 1),
                    color,
                );
            }
        }
    }
    let start = record.start_pose;
    let mut prev = view.px(start.x, start.z);
    for s in steps {
        let p = view.px(s.pose.x, s.pose.z);
        canvas.line(prev, p, s.color, 2.5);
        if s.feedback != ActionFeedback::Success {
            canvas.disc(p, 3.0, [0, 0, 0]);
        }
        if s.action == Action::Done {
            canvas.disc(p, 5.0, [20, 160, 60]);
        }
        prev = p;
    }
    for t in targets {
        let p = view.px(t.position_xz[0], t.position_xz[1]);
        let color = match t.feedback {
            TargetFeedback::Success => [20, 160, 60],
            _ => [200, 30, 30],
        };
        canvas.line(
            [p[0] - 5.0, p[1] - 5.0],
            [p[0] + 5.0, p[1] + 5.0],
            color,
            2.0,
        );
        canvas.line(
            [p[0] - 5.0, p[1] + 5.0],
            [p[0] + 5.0, p[1] - 5.0],
            color,
            2.0,
        );
    }
    canvas.disc(view.px(start.x, start.z), 6.0, [20, 160, 60]);
    let end = steps.last().map_or(start, |s| s.pose);
    let e = view.px(end.x, end.z);
    canvas.disc(e, 6.0, [220, 30, 30]);
    let f = end.forward_xz();
    canvas.line(
        e,
        view.px(end.x + f[0] * 0.5, end.z + f[1] * 0.5),
        [220, 30, 30],
        3.0,
    );
    canvas.text(
        6,
        6,
        &format!(
            "{} {}  SR {}  ISR {:.0}%  steps {}",
            record.agent,
            record.episode_id,
            u8::from(record.success),
            record.isr * 100.0,
            record.steps
        ),
        [0, 0, 0],
    );
    let (width, height) = view.size();
    let png = canvas
        .to_png()
        .map_err(|e| CoreError::internal(format!("encoding the top-down PNG: {e}")))?;
    Ok(TopDownPicture {
        png,
        width,
        height,
        metres_per_pixel: 1.0 / scale,
        left_x: b[0] - view.margin / scale,
        top_z: b[3] + view.margin / scale,
    })
}
