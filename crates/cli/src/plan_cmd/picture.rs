//! Pictures of a plan for `tpmddn plan eval --pictures`, like the paper's Figure 2: the
//! affordance map (redder is higher) over the labelled top-down map of the house, the A* path,
//! its numbered waypoints, the agent's simulated trajectory, the start (disc and heading), the
//! goal and the target. World (x, z) in metres map to pixels through the top-down map's view.

use tpmddn_core::AgentPose;
use tpmddn_core::planning::{Plan, PlanTarget};
use tpmddn_planner::AffordanceMap;
use tpmddn_simulator::images::{Canvas, ImageError, TopDownView, top_down_map};
use tpmddn_simulator::scene::Scene;

/// Pixels per metre of the picture (the top-down map's scale).
pub const SCALE_PX_PER_M: f64 = 60.0;

/// The colour of affordance `a` in [0.1, 1]: blue (low) through yellow to red (high).
pub fn affordance_color(a: f32) -> [u8; 3] {
    let t = f64::from(((a - 0.1) / 0.9).clamp(0.0, 1.0));
    let stops = [
        (0.0, [40.0, 70.0, 200.0]),
        (0.5, [250.0, 220.0, 60.0]),
        (1.0, [215.0, 30.0, 30.0]),
    ];
    let (a0, c0, a1, c1) = if t <= 0.5 {
        (stops[0].0, stops[0].1, stops[1].0, stops[1].1)
    } else {
        (stops[1].0, stops[1].1, stops[2].0, stops[2].1)
    };
    let u = (t - a0) / (a1 - a0);
    let mix = |k: usize| (c0[k] + (c1[k] - c0[k]) * u).round() as u8;
    [mix(0), mix(1), mix(2)]
}

/// The picture of a plan on `scene` (see the module docs). `plan` and `trajectory` may be
/// absent (the affordance map alone, for a "no path" answer).
pub fn plan_picture(
    scene: &Scene,
    map: &AffordanceMap,
    plan: Option<&Plan>,
    trajectory: &[AgentPose],
    start: &AgentPose,
    target: &PlanTarget,
    title: &str,
) -> Canvas {
    let mut canvas = top_down_map(scene, None, None);
    let view = TopDownView::of(scene, SCALE_PX_PER_M);
    let g = map.geometry;
    let h = g.cell_m / 2.0;
    for r in 0..g.rows {
        for c in 0..g.cols {
            let a = map.value[g.index(c, r)];
            if a <= 0.0 {
                continue;
            }
            let [x, z] = g.center_of(c, r);
            let pts = [
                view.px(x - h, z - h),
                view.px(x + h, z - h),
                view.px(x + h, z + h),
                view.px(x - h, z + h),
            ];
            canvas.fill_polygon(&pts, affordance_color(a), 0.55);
        }
    }
    if let Some(plan) = plan {
        for w in plan.path.windows(2) {
            let (a, b) = (view.px(w[0][0], w[0][1]), view.px(w[1][0], w[1][1]));
            canvas.line(a, b, [255, 255, 255], 5.0);
        }
        for w in plan.path.windows(2) {
            let (a, b) = (view.px(w[0][0], w[0][1]), view.px(w[1][0], w[1][1]));
            canvas.line(a, b, [20, 20, 20], 2.0);
        }
    }
    for w in trajectory.windows(2) {
        let (a, b) = (view.px(w[0].x, w[0].z), view.px(w[1].x, w[1].z));
        canvas.line(a, b, [200, 0, 200], 2.0);
    }
    if let Some(plan) = plan {
        for (k, w) in plan.waypoints.iter().enumerate() {
            let p = view.px(w[0], w[1]);
            canvas.disc(p, 6.0, [20, 20, 20]);
            canvas.disc(p, 4.0, [255, 255, 255]);
            canvas.text(
                p[0] as i64 + 6,
                p[1] as i64 - 12,
                &format!("{}", k + 1),
                [20, 20, 20],
            );
        }
        let gp = view.px(plan.goal[0], plan.goal[1]);
        canvas.disc(gp, 8.0, [0, 150, 0]);
        canvas.disc(gp, 5.0, [255, 255, 255]);
    }
    let tp = view.px(target.position[0], target.position[1]);
    for d in [-1.0, 1.0] {
        canvas.line(
            [tp[0] - 9.0, tp[1] - 9.0 * d],
            [tp[0] + 9.0, tp[1] + 9.0 * d],
            [0, 120, 0],
            3.0,
        );
    }
    let sp = view.px(start.x, start.z);
    canvas.disc(sp, 7.0, [220, 30, 30]);
    let f = start.forward_xz();
    canvas.line(
        sp,
        view.px(start.x + f[0] * 0.5, start.z + f[1] * 0.5),
        [220, 30, 30],
        3.0,
    );
    with_legend(&canvas, title)
}

/// Height of the legend band above the map, pixels.
const LEGEND_PX: u32 = 40;

/// `map` below a legend band: the title, the colour ramp, the marks.
fn with_legend(map: &Canvas, title: &str) -> Canvas {
    let width = map.width.max(420);
    let mut out = Canvas::new(width, map.height + LEGEND_PX, [255, 255, 255]);
    let row = map.width as usize * 3;
    for y in 0..map.height as usize {
        let dst = ((y + LEGEND_PX as usize) * width as usize) * 3;
        out.rgb[dst..dst + row].copy_from_slice(&map.rgb[y * row..(y + 1) * row]);
    }
    out.text(4, 3, title, [20, 20, 20]);
    out.text(4, 15, "affordance 0.1", [20, 20, 20]);
    for k in 0..100i64 {
        let a = 0.1 + 0.9 * k as f32 / 99.0;
        for y in 0..8 {
            out.put(122 + k, 15 + y, affordance_color(a));
        }
    }
    out.text(226, 15, "1.0", [20, 20, 20]);
    out.text(
        4,
        27,
        "black: A* path  dots: waypoints  magenta: actions",
        [20, 20, 20],
    );
    out
}

/// [`plan_picture`] encoded as PNG.
pub fn plan_png(
    scene: &Scene,
    map: &AffordanceMap,
    plan: Option<&Plan>,
    trajectory: &[AgentPose],
    start: &AgentPose,
    target: &PlanTarget,
    title: &str,
) -> Result<Vec<u8>, ImageError> {
    plan_picture(scene, map, plan, trajectory, start, target, title).to_png()
}
