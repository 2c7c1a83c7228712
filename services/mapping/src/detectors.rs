//! The benchmark's stand-ins for a segmenter, behind the [`Detector`] port:
//!
//! * [`GroundTruthDetector`], the "ground-truth detector": one detection per instance of the
//!   frame's segmentation (the simulated segmentation sensor), exact mask, score 1;
//! * [`NoisyDetector`]: the ground-truth detector with seeded errors of a real segmenter —
//!   misses (more for small objects), false positives, confusion between similar types, masks
//!   bleeding into the background — and, applied to the frames, depth noise.
//!
//! A real segmenter behind the `tpmddn.v1.Detector` gRPC service plugs in through
//! `tpmddn_proto::detector::DetectorClient`; any detector here is served to others by
//! `tpmddn_proto::detector::serve_detector` (which passes RGB only: the ground-truth detector
//! needs the segmentation, so served alone it finds nothing).
//!
//! `detect` runs its CPU work through [`crate::run_cpu_bound`], off the async executor.

use async_trait::async_trait;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpmddn_core::perception::{Detection, Detector, DetectorInfo, PixelBox};
use tpmddn_core::{CoreError, Frame};

use crate::cloud::PixelDivider;
use crate::engine::run_cpu_bound;

/// Name of the ground-truth detector, as `MappingSettings.segmenter` names it (core's
/// [`tpmddn_core::perception::GROUND_TRUTH_SEGMENTER`]).
pub use tpmddn_core::perception::GROUND_TRUTH_SEGMENTER as GROUND_TRUTH;
/// Name of the noisy detector (core's [`tpmddn_core::perception::NOISY_SEGMENTER`]).
pub use tpmddn_core::perception::NOISY_SEGMENTER as NOISY;

/// Instances covering fewer pixels than this are not reported by the ground-truth detector.
pub const GT_MIN_PIXELS: usize = 20;

/// The "ground-truth detector": the frame's instance segmentation as detections.
#[derive(Debug, Clone, Copy, Default)]
pub struct GroundTruthDetector;

/// The detections of one frame's instance segmentation: every instance with at least
/// `min_pixels` pixels and a type, largest first.
pub fn ground_truth_detections(frame: &Frame, min_pixels: usize) -> Vec<Detection> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    // Ids are scene object ids (small and dense); index by id. Two passes: count (with the
    // boxes), then fill pixel lists of exactly that size.
    let max_id = frame
        .instance_types
        .keys()
        .next_back()
        .copied()
        .unwrap_or(0) as usize;
    let mut counts = vec![0usize; max_id + 1];
    let mut boxes = vec![[usize::MAX, usize::MAX, 0, 0]; max_id + 1];
    // Runs of one id along rows: segmentation images are made of long runs.
    let mut runs: Vec<(u32, u32, u32)> = Vec::with_capacity(h * 8);
    for r in 0..h {
        let row = &frame.instance[r * w..(r + 1) * w];
        let mut c = 0;
        while c < w {
            let id = row[c];
            let start = c;
            while c < w && row[c] == id {
                c += 1;
            }
            if let Some(n) = counts.get_mut(id as usize)
                && id != 0
            {
                *n += c - start;
                let b = &mut boxes[id as usize];
                b[0] = b[0].min(start);
                b[1] = b[1].min(r);
                b[2] = b[2].max(c);
                b[3] = b[3].max(r + 1);
                runs.push((id, (r * w + start) as u32, (c - start) as u32));
            }
        }
    }
    let mut pixels: Vec<Vec<u32>> = counts
        .iter()
        .enumerate()
        .map(|(id, &n)| {
            if id == 0 || n < min_pixels {
                Vec::new()
            } else {
                Vec::with_capacity(n)
            }
        })
        .collect();
    for &(id, start, len) in &runs {
        let p = &mut pixels[id as usize];
        if p.capacity() > 0 {
            p.extend(start..start + len);
        }
    }
    let mut out: Vec<Detection> = pixels
        .into_iter()
        .enumerate()
        .filter(|(_, p)| !p.is_empty())
        .filter_map(|(id, p)| {
            let class = frame.instance_types.get(&(id as u32))?;
            let b = boxes[id];
            Some(Detection {
                class_name: class.clone(),
                score: 1.0,
                bbox: PixelBox {
                    x_min: b[0] as f32,
                    y_min: b[1] as f32,
                    x_max: b[2] as f32,
                    y_max: b[3] as f32,
                },
                pixels: Some(p),
            })
        })
        .collect();
    out.sort_by_key(|d| std::cmp::Reverse(d.pixels.as_ref().map_or(0, Vec::len)));
    out
}

/// The pixel box (edges) of pixel indices in an image `w` wide.
pub fn bbox_of(pixels: &[u32], w: usize) -> PixelBox {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    let split = PixelDivider::new(w as u32);
    for &i in pixels {
        let (c, r) = split.split(i);
        let (c, r) = (c as usize, r as usize);
        x0 = x0.min(c);
        y0 = y0.min(r);
        x1 = x1.max(c + 1);
        y1 = y1.max(r + 1);
    }
    if x0 == usize::MAX {
        return PixelBox {
            x_min: 0.0,
            y_min: 0.0,
            x_max: 0.0,
            y_max: 0.0,
        };
    }
    PixelBox {
        x_min: x0 as f32,
        y_min: y0 as f32,
        x_max: x1 as f32,
        y_max: y1 as f32,
    }
}

#[async_trait]
impl Detector for GroundTruthDetector {
    fn info(&self) -> DetectorInfo {
        DetectorInfo {
            name: GROUND_TRUTH.into(),
            version: "instance segmentation".into(),
            produces_masks: true,
        }
    }

    async fn detect(&self, frames: &[Frame]) -> Result<Vec<Vec<Detection>>, CoreError> {
        Ok(run_cpu_bound(|| {
            frames
                .iter()
                .map(|f| ground_truth_detections(f, GT_MIN_PIXELS))
                .collect()
        }))
    }
}

/// Groups of AI2-THOR types a segmenter confuses.
pub const CONFUSABLE: &[&[&str]] = &[
    &["Sofa", "ArmChair"],
    &["Chair", "Stool"],
    &["DiningTable", "CoffeeTable", "SideTable", "Desk"],
    &["Dresser", "Shelf", "ShelvingUnit", "TVStand"],
    &["Television", "Laptop"],
    &["Cup", "Mug"],
    &["Bowl", "Plate"],
    &["Pillow", "TeddyBear"],
    &["Bed", "Sofa"],
    &["FloorLamp", "DeskLamp"],
    &["Painting", "Mirror"],
    &["CounterTop", "DiningTable"],
    &["Fridge", "Cabinet"],
    &["Toilet", "Bathtub"],
];

/// Classes a false positive is given.
pub const FALSE_POSITIVE_CLASSES: &[&str] = &[
    "Chair", "Plant", "Box", "Bottle", "Vase", "Book", "Cup", "Pillow", "Painting", "Lamp",
];

/// The errors of the [`NoisyDetector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseConfig {
    /// Seed of every random choice (with the frame's pose).
    pub seed: u64,
    /// Chance of missing an object of at least 2,000 pixels; smaller ones are missed more, up
    /// to `miss_rate + 0.4` at the ground-truth minimum.
    pub miss_rate: f64,
    /// Expected false positives a frame.
    pub false_positives_per_frame: f64,
    /// Chance of labelling an object with a similar type ([`CONFUSABLE`]).
    pub confusion_rate: f64,
    /// Chance that a mask bleeds one pixel into its surroundings.
    pub mask_bleed_rate: f64,
    /// Depth noise, a Gaussian with this standard deviation per metre of depth (0.01: 1 cm at
    /// 1 m, 5 cm at 5 m), for [`NoisyDetector::apply_depth_noise`].
    pub depth_noise_per_m: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            seed: 0,
            miss_rate: 0.1,
            false_positives_per_frame: 0.3,
            confusion_rate: 0.1,
            mask_bleed_rate: 0.5,
            depth_noise_per_m: 0.01,
        }
    }
}

/// The seeded noisy detector.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoisyDetector {
    /// Its errors.
    pub config: NoiseConfig,
}

/// A seed from the frame's camera pose (so the same view gets the same noise, whatever the
/// order of calls) and `salt`.
fn frame_seed(frame: &Frame, seed: u64, salt: u64) -> u64 {
    let p = &frame.agent_pose;
    let t = frame.world_from_camera.translation.vector;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed ^ salt.rotate_left(17);
    for v in [p.x, p.z, p.yaw_deg, p.horizon_deg, t.x, t.y, t.z] {
        h ^= v.to_bits();
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// A standard normal sample (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl NoisyDetector {
    /// A noisy detector with `config`.
    pub fn new(config: NoiseConfig) -> Self {
        NoisyDetector { config }
    }

    /// Adds the configured depth noise to every hit pixel of `frames` (a noisy depth sensor),
    /// keeping depths finite and positive.
    pub fn apply_depth_noise(&self, frames: &mut [Frame]) {
        if self.config.depth_noise_per_m <= 0.0 {
            return;
        }
        for f in frames {
            let mut rng = ChaCha8Rng::seed_from_u64(frame_seed(f, self.config.seed, 1));
            for d in f.depth_m.iter_mut().filter(|d| **d > 0.0) {
                let noisy =
                    f64::from(*d) * (1.0 + self.config.depth_noise_per_m * gaussian(&mut rng));
                *d = (noisy as f32).max(0.01);
            }
        }
    }

    fn noisy(&self, frame: &Frame) -> Vec<Detection> {
        let c = &self.config;
        let mut rng = ChaCha8Rng::seed_from_u64(frame_seed(frame, c.seed, 0));
        let (w, h) = (frame.width as usize, frame.height as usize);
        let mut out = Vec::new();
        for mut d in ground_truth_detections(frame, GT_MIN_PIXELS) {
            let n = d.pixels.as_ref().map_or(0, Vec::len);
            let small = (1.0 - (n as f64 / 2000.0)).clamp(0.0, 1.0);
            if rng.random_bool((c.miss_rate + 0.4 * small).clamp(0.0, 1.0)) {
                continue;
            }
            if rng.random_bool(c.confusion_rate.clamp(0.0, 1.0))
                && let Some(group) = CONFUSABLE
                    .iter()
                    .find(|g| g.contains(&d.class_name.as_str()))
            {
                let others: Vec<&&str> = group.iter().filter(|t| **t != d.class_name).collect();
                if !others.is_empty() {
                    d.class_name = others[rng.random_range(0..others.len())].to_string();
                }
            }
            if rng.random_bool(c.mask_bleed_rate.clamp(0.0, 1.0))
                && let Some(p) = d.pixels.take()
            {
                let grown = bleed(&p, w, h);
                d.bbox = bbox_of(&grown, w);
                d.pixels = Some(grown);
            }
            d.score = rng.random_range(0.55f32..1.0);
            out.push(d);
        }
        // False positives: Poisson-distributed count of random boxes.
        let mut k = 0;
        let limit = (-c.false_positives_per_frame.max(0.0)).exp();
        let mut prod: f64 = rng.random();
        while prod > limit && k < 20 {
            k += 1;
            prod *= rng.random::<f64>();
        }
        for _ in 0..k {
            let bw = rng.random_range(8..=(w / 4).max(9));
            let bh = rng.random_range(8..=(h / 4).max(9));
            let x0 = rng.random_range(0..w.saturating_sub(bw).max(1));
            let y0 = rng.random_range(0..h.saturating_sub(bh).max(1));
            let pixels: Vec<u32> = (y0..(y0 + bh).min(h))
                .flat_map(|r| (x0..(x0 + bw).min(w)).map(move |c| (r * w + c) as u32))
                .collect();
            out.push(Detection {
                class_name: FALSE_POSITIVE_CLASSES
                    [rng.random_range(0..FALSE_POSITIVE_CLASSES.len())]
                .to_string(),
                score: rng.random_range(0.3f32..0.7),
                bbox: bbox_of(&pixels, w),
                pixels: Some(pixels),
            });
        }
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        out
    }
}

/// The mask grown by one pixel (4-neighbourhood), sorted.
fn bleed(pixels: &[u32], w: usize, h: usize) -> Vec<u32> {
    let mut inside = std::collections::HashSet::with_capacity(pixels.len() * 2);
    inside.extend(pixels.iter().copied());
    let mut out: Vec<u32> = pixels.to_vec();
    for &i in pixels {
        let (c, r) = (i as usize % w, i as usize / w);
        let around = [
            (c > 0).then(|| i - 1),
            (c + 1 < w).then(|| i + 1),
            (r > 0).then(|| i - w as u32),
            (r + 1 < h).then(|| i + w as u32),
        ];
        for j in around.into_iter().flatten() {
            if inside.insert(j) {
                out.push(j);
            }
        }
    }
    out.sort_unstable();
    out
}

#[async_trait]
impl Detector for NoisyDetector {
    fn info(&self) -> DetectorInfo {
        DetectorInfo {
            name: NOISY.into(),
            version: format!(
                "seed {} miss {} fp/frame {} confusion {} bleed {}",
                self.config.seed,
                self.config.miss_rate,
                self.config.false_positives_per_frame,
                self.config.confusion_rate,
                self.config.mask_bleed_rate
            ),
            produces_masks: true,
        }
    }

    async fn detect(&self, frames: &[Frame]) -> Result<Vec<Vec<Detection>>, CoreError> {
        Ok(run_cpu_bound(|| {
            frames.iter().map(|f| self.noisy(f)).collect()
        }))
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use nalgebra::Isometry3;
    use tpmddn_core::{AgentPose, Intrinsics};

    use super::*;

    fn frame() -> Frame {
        let (w, h) = (40u32, 30u32);
        let mut instance = vec![0u32; (w * h) as usize];
        for r in 5..15 {
            for c in 10..30 {
                instance[(r * w + c) as usize] = 3;
            }
        }
        for r in 20..22 {
            for c in 0..5 {
                instance[(r * w + c) as usize] = 1;
            }
        }
        Frame {
            width: w,
            height: h,
            rgb: vec![0; (w * h * 3) as usize],
            depth_m: vec![2.0; (w * h) as usize],
            instance,
            instance_types: BTreeMap::from([(1, "Cup".to_string()), (3, "Sofa".to_string())]),
            intrinsics: Intrinsics::from_hfov(w, h, 90.0),
            world_from_camera: Isometry3::identity(),
            agent_pose: AgentPose::new(1.0, 2.0, 30.0),
        }
    }

    #[test]
    fn ground_truth_is_the_segmentation() {
        let d = ground_truth_detections(&frame(), 5);
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].class_name, "Sofa");
        assert_eq!(d[0].pixels.as_ref().unwrap().len(), 200);
        assert_eq!(
            d[0].bbox,
            PixelBox {
                x_min: 10.0,
                y_min: 5.0,
                x_max: 30.0,
                y_max: 15.0
            }
        );
        assert_eq!(d[1].class_name, "Cup");
        assert_eq!(ground_truth_detections(&frame(), 20).len(), 1);
    }

    #[tokio::test]
    async fn the_noisy_detector_is_seeded() {
        let config = NoiseConfig {
            false_positives_per_frame: 3.0,
            ..NoiseConfig::default()
        };
        let a = NoisyDetector::new(config).detect(&[frame()]).await.unwrap();
        let b = NoisyDetector::new(config).detect(&[frame()]).await.unwrap();
        assert_eq!(a, b);
        let other = NoisyDetector::new(NoiseConfig { seed: 9, ..config })
            .detect(&[frame()])
            .await
            .unwrap();
        assert_ne!(a, other);
        let mut frames = vec![frame()];
        NoisyDetector::new(config).apply_depth_noise(&mut frames);
        assert!(frames[0].depth_m.iter().any(|d| (*d - 2.0).abs() > 1e-4));
        assert!(frames[0].validate().is_ok());
    }
}
