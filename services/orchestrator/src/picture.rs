//! Top-down pictures of episodes: the house map (rooms, walls, objects), the subtasks'
//! satisfying objects ringed, the trajectory coloured by tempo, the start and end poses and
//! the targets with their feedback. North-up: +x to the right, +z up the image.

use tpmddn_bench::episode::Episode;
use tpmddn_core::CoreError;
use tpmddn_core::memory::TargetFeedback;
use tpmddn_simulator::images::{TopDownView, top_down_map_at};
use tpmddn_simulator::scene::Scene;

use crate::executor::{EpisodeRun, Tempo, TopDownPicture};

const SLOW: [u8; 3] = [40, 90, 220];
const FAST: [u8; 3] = [230, 120, 20];
const OTHER: [u8; 3] = [120, 40, 160];

/// Draws `run` of `episode` over the top-down map of `scene`, the longest side at most
/// `max_side_px` pixels (0: 800).
pub fn trajectory_picture(
    scene: &Scene,
    episode: &Episode,
    run: &EpisodeRun,
    max_side_px: u32,
) -> Result<TopDownPicture, CoreError> {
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
        let found = run.record.subtasks.get(k).is_some_and(|s| s.found);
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
    let start = run.record.start_pose;
    let mut prev = view.px(start.x, start.z);
    for s in &run.steps {
        let p = view.px(s.pose.x, s.pose.z);
        let color = match s.tempo {
            Tempo::Slow => SLOW,
            Tempo::Fast => FAST,
            Tempo::Unspecified => OTHER,
        };
        canvas.line(prev, p, color, 2.5);
        if s.feedback != tpmddn_core::ActionFeedback::Success {
            canvas.disc(p, 3.0, [0, 0, 0]);
        }
        if s.action == tpmddn_core::Action::Done {
            canvas.disc(p, 5.0, [20, 160, 60]);
        }
        prev = p;
    }
    for t in &run.targets {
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
    let end = run.steps.last().map_or(start, |s| s.pose);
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
            run.record.agent,
            run.record.episode_id,
            u8::from(run.record.success),
            run.record.isr * 100.0,
            run.record.steps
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
