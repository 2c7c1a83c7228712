//! What a frame shows: one detection per labelled instance in view, with its pixel area, its
//! distance on the floor plane from the agent (from the depth at its pixels) and its bearing.
//! StatusMLLM judges completion from these (the embedded backend) or sends them as text next
//! to the image (the OpenAI-compatible backend).

use tpmddn_core::Frame;

/// Classes that are never detections (the house's shell).
pub const STRUCTURE_CLASSES: [&str; 3] = ["Floor", "Wall", "Ceiling"];

/// Pixels sampled per instance at most when measuring distances (a stride is used beyond).
const MAX_SAMPLES: usize = 4096;

/// One object in view.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The instance id in the frame's segmentation.
    pub instance_id: u32,
    /// The object type.
    pub object_type: String,
    /// Pixels covered.
    pub pixels: u32,
    /// Share of the image covered, in [0, 1].
    pub area_fraction: f64,
    /// Planar (x–z) distance from the agent to the centre of the visible points, metres.
    pub distance_m: f64,
    /// Planar distance from the agent to the nearest visible point, metres.
    pub nearest_m: f64,
    /// Centre of the visible points on the floor plane (x, z), world frame, metres.
    pub center_xz: [f64; 2],
    /// Bearing from the image centre, degrees (negative: left of centre).
    pub bearing_deg: f64,
    /// Pixel box: (min col, min row, max col, max row), inclusive.
    pub pixel_box: [u32; 4],
}

/// The detections of `frame` (an invalid frame yields none): every labelled instance except
/// [`STRUCTURE_CLASSES`] with at least one pixel of positive depth, largest first.
pub fn detections(frame: &Frame) -> Vec<Detection> {
    if frame.validate().is_err() {
        return Vec::new();
    }
    let w = frame.width as usize;
    let total = (frame.width as usize * frame.height as usize) as f64;
    let mut out = Vec::new();
    for (&id, class) in &frame.instance_types {
        if id == 0
            || STRUCTURE_CLASSES
                .iter()
                .any(|s| s.eq_ignore_ascii_case(class))
        {
            continue;
        }
        let idx: Vec<usize> = frame
            .instance
            .iter()
            .enumerate()
            .filter(|(i, v)| **v == id && frame.depth_m[*i] > 0.0)
            .map(|(i, _)| i)
            .collect();
        if idx.is_empty() {
            continue;
        }
        let stride = idx.len().div_ceil(MAX_SAMPLES).max(1);
        let mut xs = Vec::new();
        let mut zs = Vec::new();
        let mut nearest = f64::INFINITY;
        let mut bbox = [u32::MAX, u32::MAX, 0, 0];
        for &i in &idx {
            let (col, row) = ((i % w) as u32, (i / w) as u32);
            bbox[0] = bbox[0].min(col);
            bbox[1] = bbox[1].min(row);
            bbox[2] = bbox[2].max(col);
            bbox[3] = bbox[3].max(row);
        }
        for &i in idx.iter().step_by(stride) {
            let (col, row) = ((i % w) as u32, (i / w) as u32);
            let p = frame
                .intrinsics
                .unproject(col, row, f64::from(frame.depth_m[i]));
            let world = frame.world_from_camera * nalgebra::Point3::new(p[0], p[1], p[2]);
            xs.push(world.x);
            zs.push(world.z);
            nearest = nearest.min(frame.agent_pose.distance_xz(world.x, world.z));
        }
        let cx = median(&mut xs);
        let cz = median(&mut zs);
        let mid_col = f64::from(bbox[0] + bbox[2]) / 2.0 + 0.5;
        let bearing = ((mid_col - frame.intrinsics.cx) / frame.intrinsics.fx)
            .atan()
            .to_degrees();
        out.push(Detection {
            instance_id: id,
            object_type: class.clone(),
            pixels: idx.len() as u32,
            area_fraction: idx.len() as f64 / total,
            distance_m: frame.agent_pose.distance_xz(cx, cz),
            nearest_m: nearest,
            center_xz: [cx, cz],
            bearing_deg: bearing,
            pixel_box: bbox,
        });
    }
    out.sort_by(|a, b| {
        b.pixels
            .cmp(&a.pixels)
            .then(a.instance_id.cmp(&b.instance_id))
    });
    out
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

/// The detections as text, one line each (what a multimodal model reads next to the image).
pub fn describe(detections: &[Detection]) -> String {
    if detections.is_empty() {
        return "(no objects detected)".to_string();
    }
    detections
        .iter()
        .map(|d| {
            format!(
                "- {} (instance {}): {:.1}% of the image, {:.2} m away (nearest point {:.2} m), {} at {:+.0} deg, centre (x {:.2}, z {:.2})",
                d.object_type,
                d.instance_id,
                d.area_fraction * 100.0,
                d.distance_m,
                d.nearest_m,
                if d.bearing_deg < 0.0 { "left" } else { "right" },
                d.bearing_deg,
                d.center_xz[0],
                d.center_xz[1],
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
pub(crate) mod tests {
    use std::collections::BTreeMap;

    use nalgebra::Isometry3;
    use tpmddn_core::{AgentPose, Intrinsics};

    use super::*;

    /// A 20×10 frame at the origin facing +z: a Sofa (id 7) covering columns 0..5 at depth 1 m,
    /// a Wall (id 1) elsewhere at 3 m.
    pub(crate) fn sofa_frame(depth: f32) -> Frame {
        let (w, h) = (20u32, 10u32);
        let n = (w * h) as usize;
        let mut instance = vec![1u32; n];
        let mut depth_m = vec![3.0f32; n];
        for row in 0..h as usize {
            for col in 0..5usize {
                instance[row * w as usize + col] = 7;
                depth_m[row * w as usize + col] = depth;
            }
        }
        let mut types = BTreeMap::new();
        types.insert(1, "Wall".to_string());
        types.insert(7, "Sofa".to_string());
        Frame {
            width: w,
            height: h,
            rgb: vec![128; n * 3],
            depth_m,
            instance,
            instance_types: types,
            intrinsics: Intrinsics::from_hfov(w, h, 90.0),
            world_from_camera: Isometry3::identity(),
            agent_pose: AgentPose::new(0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn detections_measure_area_distance_and_bearing() {
        let d = detections(&sofa_frame(1.0));
        assert_eq!(d.len(), 1, "walls are not detections");
        let sofa = &d[0];
        assert_eq!(sofa.object_type, "Sofa");
        assert_eq!(sofa.pixels, 50);
        assert!((sofa.area_fraction - 0.25).abs() < 1e-9);
        assert!(sofa.bearing_deg < -20.0, "{}", sofa.bearing_deg);
        // Planar depth 1 m; columns 0..5 are 0.5–0.95 m to the left.
        assert!(
            sofa.distance_m > 1.0 && sofa.distance_m < 1.5,
            "{}",
            sofa.distance_m
        );
        assert!(sofa.nearest_m <= sofa.distance_m);
        assert!(describe(&d).contains("Sofa (instance 7)"));
        let mut bad = sofa_frame(1.0);
        bad.rgb.pop();
        assert!(detections(&bad).is_empty());
    }
}
