//! [`MappingEngine`]: MASMap over a memory bank, implementing the [`Mapper`] port.
//!
//! One integration: validate the frames → detect → one point cloud per detection (depth pixels
//! through the intrinsics and `world_from_camera`, voxel down-sampled, pruned) → accumulate
//! with the os*/ros* rule → 2D objects (points dropped) → fuse into object memory by IoU and
//! Hungarian matching → add the frames' floor/obstacle points to the grids → commit it all in
//! one transaction at the revision read. A concurrent commit by another replica makes the
//! commit fail its revision check: fusion and grids are then redone on a fresh snapshot.

use std::collections::BTreeMap;
use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_core::memory::{MapCommit, MapUpdate, MemoryBank, ObjectMemoryEntry};
use tpmddn_core::perception::{
    Detection, Detector, Grid, GridLayer, IntegrateReport, Mapper, MappingSettings,
};
use tpmddn_core::{CoreError, ErrorKind, Frame};

use crate::accumulate::{Accumulated, DetectionCloud, UpdateRule, update};
use crate::cloud::{P3, PixelDivider, Unprojector, prune, voxel_downsample};
use crate::detectors::{GROUND_TRUTH, GroundTruthDetector};
use crate::fusion::{Observed2D, consolidate, fuse};
use crate::grids::{self, CountGrids, ProjectedPoints};

/// Most frames one integration takes.
pub const MAX_FRAMES: usize = 64;
/// Voxel side of object clouds, metres.
pub const OBJECT_VOXEL_M: f32 = 0.035;
/// Spacing on the object of the pixels sampled from a detection's mask, metres.
pub const SAMPLE_SPACING_M: f64 = 0.035;
/// At most this many pixels of one detection are unprojected (evenly thinned beyond).
pub const MAX_DETECTION_PIXELS: usize = 6000;
/// Object points farther than this from the camera are not used, metres.
pub const MAX_OBJECT_DEPTH_M: f32 = 10.0;
/// Least points an object cloud keeps after pruning to be recorded.
pub const MIN_OBJECT_POINTS: usize = 5;
/// How often an integration is recomputed after losing a race with another replica.
pub const MAX_COMMIT_ATTEMPTS: usize = 8;
/// Default of [`MappingEngine::with_min_sightings`]: remembered objects detected in fewer views
/// than this (and below [`DEFAULT_CONFIRMED_SCORE`]) are not served.
pub const DEFAULT_MIN_SIGHTINGS: u32 = 2;
/// Default of [`MappingEngine::with_confirmed_score`]: a sighting at full confidence (the
/// ground-truth detector's score, 1) needs no second one.
pub const DEFAULT_CONFIRMED_SCORE: f32 = 1.0;

/// Runs the CPU-bound `work` without stalling the async executor. On a multi-thread tokio
/// runtime it goes through [`tokio::task::block_in_place`]: the worker hands its queued tasks
/// to another thread for the duration, and nothing (the frames, say) has to be copied to
/// move to a blocking thread. Outside a runtime, or on a current-thread runtime (tests, the
/// CLI, benches: one thread either way), `work` runs inline.
///
/// Other futures polled by the same task (in a `join!`) wait for `work`.
pub fn run_cpu_bound<R>(work: impl FnOnce() -> R) -> R {
    match tokio::runtime::Handle::try_current() {
        Ok(h) if h.runtime_flavor() == tokio::runtime::RuntimeFlavor::MultiThread => {
            tokio::task::block_in_place(work)
        }
        _ => work(),
    }
}

/// What the frames of one integration show, before fusion with memory.
#[derive(Debug, Clone, Default)]
pub struct Observation {
    /// Detections kept (score and class filters) over all frames.
    pub detections: u32,
    /// The accumulated objects as 2D records.
    pub objects: Vec<Observed2D>,
    /// Floor and obstacle points for the grids.
    pub points: ProjectedPoints,
}

/// Checks the frames: at least one, at most [`MAX_FRAMES`], each valid (buffer sizes agree with
/// the shape, depth finite and non-negative); the message names the frame.
pub fn validate_frames(frames: &[Frame]) -> Result<(), CoreError> {
    if frames.is_empty() {
        return Err(CoreError::invalid_argument(
            "frames: at least one frame is needed",
        ));
    }
    if frames.len() > MAX_FRAMES {
        return Err(CoreError::invalid_argument(format!(
            "frames: {} frames, at most {MAX_FRAMES} a call",
            frames.len()
        )));
    }
    for (i, f) in frames.iter().enumerate() {
        // One branch-free pass over the depth; the problem is named only when there is one.
        f.validate()
            .map_err(|e| CoreError::invalid_argument(format!("frames[{i}]: {}", e.message)))?;
        let k = &f.intrinsics;
        let finite = [k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite());
        if !finite || k.fx <= 0.0 || k.fy <= 0.0 {
            return Err(CoreError::invalid_argument(format!(
                "frames[{i}].intrinsics: focal lengths must be finite and > 0"
            )));
        }
        let m = f.world_from_camera.to_homogeneous();
        if !m.iter().all(|v| v.is_finite()) {
            return Err(CoreError::invalid_argument(format!(
                "frames[{i}].world_from_camera: must be finite"
            )));
        }
    }
    Ok(())
}

/// Checks a detector's answer against the frames (a remote detector can send anything).
fn check_detections(
    name: &str,
    frames: &[Frame],
    detections: &[Vec<Detection>],
) -> Result<(), CoreError> {
    let bad = |what: String| CoreError::internal(format!("detector {name:?} answered {what}"));
    if detections.len() != frames.len() {
        return Err(bad(format!(
            "{} results for {} frames",
            detections.len(),
            frames.len()
        )));
    }
    for (i, (f, ds)) in frames.iter().zip(detections).enumerate() {
        let n = (f.width as usize * f.height as usize) as u64;
        for d in ds {
            if !d.score.is_finite() || !d.bbox.is_valid() || d.class_name.is_empty() {
                return Err(bad(format!(
                    "a malformed detection in frame {i} ({:?})",
                    d.class_name
                )));
            }
            if let Some(p) = &d.pixels
                && p.iter().any(|&j| u64::from(j) >= n)
            {
                return Err(bad(format!("a mask pixel outside frame {i}")));
            }
        }
    }
    Ok(())
}

/// The pixels of a detection to unproject: the mask, or for a box-only detection the box's
/// pixels within 0.3 m of their median depth; evenly thinned to [`MAX_DETECTION_PIXELS`].
fn detection_pixels(frame: &Frame, d: &Detection) -> Vec<u32> {
    let w = frame.width;
    let mut pixels: Vec<u32> = match &d.pixels {
        Some(p) => p
            .iter()
            .copied()
            .filter(|&i| {
                let z = frame.depth_m[i as usize];
                z > 0.0 && z <= MAX_OBJECT_DEPTH_M
            })
            .collect(),
        None => {
            let c0 = d.bbox.x_min.floor().max(0.0) as u32;
            let r0 = d.bbox.y_min.floor().max(0.0) as u32;
            let c1 = (d.bbox.x_max.ceil() as u32).min(w);
            let r1 = (d.bbox.y_max.ceil() as u32).min(frame.height);
            let mut inside: Vec<u32> = (r0..r1)
                .flat_map(|r| (c0..c1).map(move |c| r * w + c))
                .filter(|&i| {
                    let z = frame.depth_m[i as usize];
                    z > 0.0 && z <= MAX_OBJECT_DEPTH_M
                })
                .collect();
            let mut depths: Vec<f32> = inside.iter().map(|&i| frame.depth_m[i as usize]).collect();
            if depths.is_empty() {
                return Vec::new();
            }
            let mid = depths.len() / 2;
            let median = *depths.select_nth_unstable_by(mid, f32::total_cmp).1;
            inside.retain(|&i| (frame.depth_m[i as usize] - median).abs() <= 0.3);
            inside
        }
    };
    // Sample on a regular pixel lattice whose spacing on the object is about
    // SAMPLE_SPACING_M, finer than the overlap distance, so the clouds of one surface seen from
    // two views interleave closely enough for the overlap score.
    if pixels.len() > 4 {
        let mut depths: Vec<f32> = pixels.iter().map(|&i| frame.depth_m[i as usize]).collect();
        let mid = depths.len() / 2;
        let median = f64::from(*depths.select_nth_unstable_by(mid, f32::total_cmp).1);
        let stride = ((SAMPLE_SPACING_M * frame.intrinsics.fx / median).floor() as u32).clamp(1, 8);
        if stride > 1 {
            let split = PixelDivider::new(w);
            pixels.retain(|&i| {
                let (c, r) = split.split(i);
                c.is_multiple_of(stride) && r.is_multiple_of(stride)
            });
        }
    }
    if pixels.len() > MAX_DETECTION_PIXELS {
        let step = pixels.len().div_ceil(MAX_DETECTION_PIXELS);
        pixels = pixels.into_iter().step_by(step).collect();
    }
    pixels
}

/// Runs everything of an integration that needs no memory: clouds, accumulation, 2D objects
/// and grid points, for `frames` and their `detections`.
pub fn observe(
    frames: &[Frame],
    detections: &[Vec<Detection>],
    settings: &MappingSettings,
) -> Observation {
    let unprojectors: Vec<Unprojector> = frames.iter().map(Unprojector::new).collect();
    let rule = UpdateRule {
        new_object_os: settings.new_object_os,
        merge_os: settings.merge_os,
        merge_ros: settings.merge_ros,
        overlap_distance_m: settings.overlap_distance_m as f32,
        voxel_m: OBJECT_VOXEL_M,
        min_points: MIN_OBJECT_POINTS,
    };
    let mut recorded: Vec<Accumulated> = Vec::new();
    let mut kept = 0u32;
    for (view, ((frame, u), ds)) in frames.iter().zip(&unprojectors).zip(detections).enumerate() {
        for d in ds {
            if d.score < settings.min_score || settings.is_ignored(&d.class_name) {
                continue;
            }
            kept += 1;
            let pixels = detection_pixels(frame, d);
            if pixels.len() < MIN_OBJECT_POINTS {
                continue;
            }
            let mut mean_depth = 0.0f32;
            let points: Vec<P3> = pixels
                .iter()
                .map(|&i| {
                    let z = frame.depth_m[i as usize];
                    mean_depth += z;
                    u.world(i, z)
                })
                .collect();
            mean_depth /= pixels.len() as f32;
            // Neighbouring samples are about SAMPLE_SPACING_M apart (more for far objects):
            // link clusters at a few times that, so the object holds together and stray
            // background points fall away.
            let pixel_m = mean_depth / frame.intrinsics.fx as f32;
            let link = (3.0 * pixel_m.max(SAMPLE_SPACING_M as f32)).max(0.08);
            let points = prune(voxel_downsample(&points, OBJECT_VOXEL_M), link, 0.25, 12);
            if points.len() < MIN_OBJECT_POINTS {
                continue;
            }
            update(
                &mut recorded,
                DetectionCloud {
                    class: d.class_name.clone(),
                    score: d.score,
                    view: view as u32,
                    points,
                },
                &rule,
            );
        }
    }
    Observation {
        detections: kept,
        objects: consolidate(
            recorded.iter().map(Observed2D::of).collect(),
            settings.match_iou,
        ),
        points: grids::project(frames, &unprojectors, settings),
    }
}

/// MASMap over a memory bank: stateless between calls (any replica serves any episode).
pub struct MappingEngine {
    bank: Arc<dyn MemoryBank>,
    detectors: BTreeMap<String, Arc<dyn Detector>>,
    default_detector: String,
    obstacle_dilation_m: f64,
    min_sightings: u32,
    confirmed_score: f32,
}

impl MappingEngine {
    /// An engine over `bank` with the ground-truth detector, the default.
    pub fn new(bank: Arc<dyn MemoryBank>) -> Self {
        let mut detectors: BTreeMap<String, Arc<dyn Detector>> = BTreeMap::new();
        detectors.insert(GROUND_TRUTH.to_string(), Arc::new(GroundTruthDetector));
        MappingEngine {
            bank,
            detectors,
            default_detector: GROUND_TRUTH.to_string(),
            obstacle_dilation_m: MappingSettings::default().obstacle_dilation_m,
            min_sightings: DEFAULT_MIN_SIGHTINGS,
            confirmed_score: DEFAULT_CONFIRMED_SCORE,
        }
    }

    /// Serves only remembered objects detected in at least `views` views in all
    /// (`ObjectMemoryEntry::observations`, summed over integrations; 0 and 1 serve everything;
    /// default [`DEFAULT_MIN_SIGHTINGS`]), unless their best score reaches the confirmed score
    /// ([`Self::with_confirmed_score`]). A false positive of a noisy detector is rarely seen
    /// twice; a real object usually is, from the overlapping views of a panorama. Objects
    /// below the threshold stay in the memory bank (a later sighting can confirm them) but are
    /// left out of `objects`, of the semantic grid and of `IntegrateReport::objects_total` /
    /// `changed`.
    pub fn with_min_sightings(mut self, views: u32) -> Self {
        self.min_sightings = views;
        self
    }

    /// Objects whose best detection score (in [0, 1]) is at least `score` are served after
    /// one sighting (default [`DEFAULT_CONFIRMED_SCORE`], 1: only certain detections, such as
    /// the ground-truth detector's; above 1: every object needs the minimum sightings).
    pub fn with_confirmed_score(mut self, score: f32) -> Self {
        self.confirmed_score = score;
        self
    }

    /// The least views an object below the confirmed score needs to be served (see
    /// [`Self::with_min_sightings`]).
    pub fn min_sightings(&self) -> u32 {
        self.min_sightings
    }

    /// Whether `entry` has been seen often enough (or confidently enough) to be served.
    fn served(&self, entry: &ObjectMemoryEntry) -> bool {
        entry.observations >= self.min_sightings || entry.score >= self.confirmed_score
    }

    /// Adds (or replaces) the detector `name`, for `MappingSettings.segmenter`.
    pub fn with_detector(mut self, name: &str, detector: Arc<dyn Detector>) -> Self {
        self.detectors.insert(name.to_string(), detector);
        self
    }

    /// Makes `name` (a configured detector) the default; `InvalidArgument` if unknown.
    pub fn with_default_detector(mut self, name: &str) -> Result<Self, CoreError> {
        if !self.detectors.contains_key(name) {
            return Err(self.unknown_detector(name));
        }
        self.default_detector = name.to_string();
        Ok(self)
    }

    /// Sets the dilation of served obstacle grids (default the agent radius, 0.2 m).
    pub fn with_obstacle_dilation_m(mut self, dilation_m: f64) -> Self {
        self.obstacle_dilation_m = dilation_m;
        self
    }

    /// The names of the configured detectors.
    pub fn detector_names(&self) -> Vec<String> {
        self.detectors.keys().cloned().collect()
    }

    /// The memory bank.
    pub fn bank(&self) -> &Arc<dyn MemoryBank> {
        &self.bank
    }

    fn unknown_detector(&self, name: &str) -> CoreError {
        CoreError::invalid_argument(format!(
            "segmenter {name:?} is not configured; known: {}",
            self.detector_names().join(", ")
        ))
    }

    /// The detector `name` (empty: the default) with its name.
    fn detector(&self, name: &str) -> Result<(&str, &Arc<dyn Detector>), CoreError> {
        let name = if name.is_empty() {
            self.default_detector.as_str()
        } else {
            name
        };
        self.detectors
            .get_key_value(name)
            .map(|(k, d)| (k.as_str(), d))
            .ok_or_else(|| self.unknown_detector(name))
    }

    /// Fuses `observation` into the episode's memory and grids, retrying on lost races.
    pub async fn commit(
        &self,
        episode_id: &str,
        step: u32,
        observation: &Observation,
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError> {
        for _ in 0..MAX_COMMIT_ATTEMPTS {
            let snap = self.bank.map_snapshot(episode_id).await?;
            // Binning the grid points and fusion: CPU work, off the executor too.
            let (fusion, layers) = run_cpu_bound(|| -> Result<_, CoreError> {
                let counts = grids::from_layers(&snap.layers)?;
                let counts = CountGrids::accumulate(
                    counts.as_ref(),
                    &observation.points,
                    settings.grid_cell_m,
                )?;
                let fusion = fuse(
                    &snap.objects,
                    &observation.objects,
                    step,
                    settings.match_iou,
                );
                let layers = if counts.geometry.cols == 0 {
                    Vec::new()
                } else {
                    counts.to_layers()
                };
                Ok((fusion, layers))
            })?;
            let update = MapUpdate {
                expected_revision: snap.revision,
                objects: fusion.writes,
                layers,
                removed: fusion.removed.clone(),
            };
            match self.bank.commit_map(episode_id, update).await? {
                MapCommit::Committed { objects, .. } => {
                    // Served objects afterwards: the untouched remembered ones plus the
                    // written ones, each if seen often enough.
                    let touched: std::collections::BTreeSet<u64> = objects
                        .iter()
                        .map(|o| o.object_id)
                        .chain(fusion.removed.iter().copied())
                        .collect();
                    let untouched = snap
                        .objects
                        .iter()
                        .filter(|o| !touched.contains(&o.object_id) && self.served(o))
                        .count();
                    let changed: Vec<ObjectMemoryEntry> =
                        objects.into_iter().filter(|o| self.served(o)).collect();
                    return Ok(IntegrateReport {
                        detections: observation.detections,
                        objects_added: fusion.added,
                        objects_updated: fusion.updated,
                        objects_total: (untouched + changed.len()) as u32,
                        changed,
                    });
                }
                MapCommit::Conflict { current_revision } => {
                    tracing::debug!(
                        episode_id,
                        read = snap.revision,
                        current_revision,
                        "map commit lost a race; recomputing"
                    );
                }
            }
        }
        Err(CoreError::new(
            ErrorKind::Unavailable,
            format!(
                "episode {episode_id:?}: the map changed under {MAX_COMMIT_ATTEMPTS} attempts \
                 in a row (too many concurrent writers); retry"
            ),
        ))
    }
}

#[async_trait]
impl Mapper for MappingEngine {
    async fn integrate(
        &self,
        episode_id: &str,
        step: u32,
        frames: &[Frame],
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError> {
        settings.validate()?;
        validate_frames(frames)?;
        let (name, detector) = self.detector(&settings.segmenter)?;
        // Unknown episodes fail before any detector work.
        self.bank.episode(episode_id).await?;
        let detections = detector.detect(frames).await?;
        check_detections(name, frames, &detections)?;
        // Clouds, accumulation and grid points take milliseconds of CPU: off the executor.
        let observation = run_cpu_bound(|| observe(frames, &detections, settings));
        self.commit(episode_id, step, &observation, settings).await
    }

    async fn objects(
        &self,
        episode_id: &str,
        classes: &[String],
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError> {
        let mut objects = self.bank.objects(episode_id, classes).await?;
        objects.retain(|o| self.served(o));
        Ok(objects)
    }

    async fn grids(&self, episode_id: &str, layers: &[GridLayer]) -> Result<Vec<Grid>, CoreError> {
        if layers.contains(&GridLayer::Affordance) {
            return Err(CoreError::invalid_argument(
                "layers: the affordance layer is the planner's; the mapper does not store it",
            ));
        }
        let snap = self.bank.map_snapshot(episode_id).await?;
        let Some(counts) = grids::from_layers(&snap.layers)? else {
            return Ok(Vec::new());
        };
        let served: Vec<ObjectMemoryEntry> = snap
            .objects
            .into_iter()
            .filter(|o| self.served(o))
            .collect();
        Ok(counts.grids(layers, &served, self.obstacle_dilation_m))
    }

    async fn reset(&self, episode_id: &str) -> Result<u32, CoreError> {
        self.bank.reset_map(episode_id).await
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::time::{Duration, Instant};

    use super::*;

    /// On a one-worker multi-thread runtime, a task spinning inside `run_cpu_bound` until
    /// another task has run: only possible if the worker was handed over.
    #[test]
    fn cpu_bound_work_leaves_the_executor_free() {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        let ticks = Arc::new(AtomicU64::new(0));
        let progressed = rt.block_on(async {
            let t = ticks.clone();
            let ticker = tokio::spawn(async move {
                loop {
                    t.fetch_add(1, Ordering::Relaxed);
                    tokio::task::yield_now().await;
                }
            });
            let seen = ticks.clone();
            let busy = tokio::spawn(async move {
                run_cpu_bound(|| {
                    let start = seen.load(Ordering::Relaxed);
                    let deadline = Instant::now() + Duration::from_secs(10);
                    while Instant::now() < deadline {
                        if seen.load(Ordering::Relaxed) >= start + 100 {
                            return true;
                        }
                        std::hint::spin_loop();
                    }
                    false
                })
            });
            let progressed = busy.await.unwrap();
            ticker.abort();
            progressed
        });
        assert!(progressed, "the executor stalled during CPU-bound work");
    }

    #[tokio::test]
    async fn cpu_bound_work_runs_inline_on_a_current_thread_runtime() {
        assert_eq!(run_cpu_bound(|| 6 * 7), 42);
        assert_eq!(
            tokio::task::spawn_blocking(|| run_cpu_bound(|| 1))
                .await
                .unwrap(),
            1
        );
    }
}
