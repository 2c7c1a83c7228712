//! Real-time accumulation (paper §4.1.1): the per-detection point clouds of one integration
//! (a panorama at one location) are accumulated into the recorded set `PC_R` with the update
//! rule on the overlap shares os* and ros*.
//!
//! For a detection's cloud `r_cur`, the recorded objects near it are visited in decreasing
//! order of overlap. At each stage the intermediate cloud `r*_cur` (what of `r_cur` no object
//! visited so far explains) gives, against the next object `r`,
//! `os* = overlap(r*_cur, r) / |r*_cur|` and `ros* = overlap(r*_cur, r) / |r|`. Then:
//!
//! * the largest os* over `PC_R` is below `new_object_os` (0.25): `r_cur` is a new object;
//! * some `r` has os* > `merge_os` and ros* > `merge_ros` (0.8 each): the same object seen
//!   again: `r.pcd ← Merge(r.pcd, r_final_cur)` and `r.class ← r_cur.class`;
//! * otherwise (the residual case) `r_final_cur`, the points of `r_cur` that overlap no recorded
//!   object, is merged into the best-overlapping object when it has `r_cur`'s class (a partial
//!   view of the same object), else recorded as a new object of its own when it keeps at least
//!   `min_points` points, else dropped (it is explained by what is recorded).

use crate::cloud::{IndexedCloud, P3, voxel_downsample};

/// One accumulated object of the current integration.
#[derive(Debug, Clone)]
pub struct Accumulated {
    /// Its class (the latest merged detection's, per the update rule).
    pub class: String,
    /// Best detection score merged.
    pub score: f32,
    /// The frames (indexes into the integration's frames) it was detected in.
    pub views: Vec<u32>,
    /// Its points, indexed.
    pub cloud: IndexedCloud,
}

/// One detection's cloud, ready to accumulate.
#[derive(Debug, Clone)]
pub struct DetectionCloud {
    /// Detected class.
    pub class: String,
    /// Detection score.
    pub score: f32,
    /// Frame index within the integration.
    pub view: u32,
    /// Down-sampled, pruned world points.
    pub points: Vec<P3>,
}

/// What the update rule did with one detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpdateOutcome {
    /// Added as a new object (max os* below the threshold).
    New,
    /// Merged into object `usize` and relabelled (os* and ros* above their thresholds).
    Merged(usize),
    /// Residual merged into the best-overlapping object of the same class.
    ResidualMerged(usize),
    /// Residual recorded as a new object.
    ResidualNew,
    /// Residual too small: dropped.
    Dropped,
}

/// Thresholds of the update rule.
#[derive(Debug, Clone, Copy)]
pub struct UpdateRule {
    /// New object when max os* is below this.
    pub new_object_os: f64,
    /// Merge when os* is above this...
    pub merge_os: f64,
    /// ...and ros* above this.
    pub merge_ros: f64,
    /// Overlap distance, metres.
    pub overlap_distance_m: f32,
    /// Voxel side used when merging clouds, metres.
    pub voxel_m: f32,
    /// Least points of a residual recorded as its own object.
    pub min_points: usize,
}

/// Applies the update rule for `det` to `recorded` (`PC_R`).
pub fn update(
    recorded: &mut Vec<Accumulated>,
    det: DetectionCloud,
    rule: &UpdateRule,
) -> UpdateOutcome {
    let d = rule.overlap_distance_m;
    let Some(query_box) = crate::cloud::Aabb::of(&det.points) else {
        return UpdateOutcome::Dropped;
    };
    // Overlap of the whole r_cur with each nearby recorded object, to order the stages.
    let mut candidates: Vec<(usize, Vec<bool>)> = recorded
        .iter()
        .enumerate()
        .filter(|(_, r)| r.cloud.aabb.near(&query_box, d))
        .map(|(i, r)| (i, r.cloud.overlapping(&det.points, d)))
        .filter(|(_, marks)| marks.iter().any(|m| *m))
        .collect();
    candidates
        .sort_by_key(|(i, marks)| (std::cmp::Reverse(marks.iter().filter(|m| **m).count()), *i));

    // Stages: r*_cur shrinks by the points each visited object explains.
    let mut remaining = vec![true; det.points.len()];
    let mut max_os = 0.0f64;
    let mut best: Option<usize> = None;
    for (i, marks) in &candidates {
        let cur_len = remaining.iter().filter(|m| **m).count();
        if cur_len == 0 {
            break;
        }
        let overlap = marks
            .iter()
            .zip(&remaining)
            .filter(|(m, r)| **m && **r)
            .count();
        let os = overlap as f64 / cur_len as f64;
        let ros = (overlap as f64 / recorded[*i].cloud.len().max(1) as f64).min(1.0);
        if os > max_os {
            max_os = os;
            best = Some(*i);
        }
        if os > rule.merge_os && ros > rule.merge_ros {
            let residual = residual(&det.points, &candidates);
            merge_into(&mut recorded[*i], &residual, &det, rule.voxel_m, true);
            return UpdateOutcome::Merged(*i);
        }
        for (r, m) in remaining.iter_mut().zip(marks) {
            if *m {
                *r = false;
            }
        }
    }
    if max_os < rule.new_object_os {
        let DetectionCloud {
            class,
            score,
            view,
            points,
        } = det;
        push_new(recorded, points, &class, score, view);
        return UpdateOutcome::New;
    }
    let residual = residual(&det.points, &candidates);
    if let Some(b) = best
        && recorded[b].class == det.class
    {
        merge_into(&mut recorded[b], &residual, &det, rule.voxel_m, false);
        return UpdateOutcome::ResidualMerged(b);
    }
    if residual.len() >= rule.min_points {
        push_new(recorded, residual, &det.class, det.score, det.view);
        return UpdateOutcome::ResidualNew;
    }
    UpdateOutcome::Dropped
}

/// `r_final_cur`: the points of the detection that overlap no candidate.
fn residual(points: &[P3], candidates: &[(usize, Vec<bool>)]) -> Vec<P3> {
    points
        .iter()
        .enumerate()
        .filter(|(k, _)| !candidates.iter().any(|(_, marks)| marks[*k]))
        .map(|(_, p)| *p)
        .collect()
}

fn push_new(recorded: &mut Vec<Accumulated>, points: Vec<P3>, class: &str, score: f32, view: u32) {
    if let Some(cloud) = IndexedCloud::new(points) {
        recorded.push(Accumulated {
            class: class.to_string(),
            score,
            views: vec![view],
            cloud,
        });
    }
}

fn merge_into(
    r: &mut Accumulated,
    extra: &[P3],
    det: &DetectionCloud,
    voxel_m: f32,
    relabel: bool,
) {
    if relabel {
        r.class = det.class.clone();
    }
    r.score = r.score.max(det.score);
    if !r.views.contains(&det.view) {
        r.views.push(det.view);
    }
    if extra.is_empty() {
        return;
    }
    let mut points = r.cloud.points.clone();
    points.extend_from_slice(extra);
    let points = voxel_downsample(&points, voxel_m);
    if let Some(cloud) = IndexedCloud::new(points) {
        r.cloud = cloud;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(x0: f32, n: usize, step: f32) -> Vec<P3> {
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    v.push([x0 + i as f32 * step, j as f32 * step, k as f32 * step]);
                }
            }
        }
        v
    }

    fn det(class: &str, points: Vec<P3>, view: u32) -> DetectionCloud {
        DetectionCloud {
            class: class.into(),
            score: 0.9,
            view,
            points,
        }
    }

    const RULE: UpdateRule = UpdateRule {
        new_object_os: 0.25,
        merge_os: 0.8,
        merge_ros: 0.8,
        overlap_distance_m: 0.05,
        voxel_m: 0.025,
        min_points: 5,
    };

    #[test]
    fn the_update_rule_adds_merges_relabels_and_keeps_residuals() {
        let mut recorded = Vec::new();
        assert_eq!(
            update(&mut recorded, det("Chair", cube(0.0, 6, 0.03), 0), &RULE),
            UpdateOutcome::New
        );
        // The same points again, another label: merged and relabelled.
        assert_eq!(
            update(&mut recorded, det("Stool", cube(0.0, 6, 0.03), 1), &RULE),
            UpdateOutcome::Merged(0)
        );
        assert_eq!(recorded[0].class, "Stool");
        assert_eq!(recorded[0].views, vec![0, 1]);
        // Far away: new.
        assert_eq!(
            update(&mut recorded, det("Sofa", cube(5.0, 6, 0.03), 2), &RULE),
            UpdateOutcome::New
        );
        // Half overlapping, same class: the residual joins the object.
        let before = recorded[1].cloud.len();
        assert_eq!(
            update(&mut recorded, det("Sofa", cube(5.09, 6, 0.03), 3), &RULE),
            UpdateOutcome::ResidualMerged(1)
        );
        assert!(recorded[1].cloud.len() > before);
        // Half overlapping, another class: the residual is an object of its own.
        assert_eq!(
            update(&mut recorded, det("Table", cube(5.2, 6, 0.03), 4), &RULE),
            UpdateOutcome::ResidualNew
        );
        assert_eq!(recorded.len(), 3);
    }
}
