//! MASMap in process: the mapping engine over a memory bank with its detectors.

use std::sync::Arc;

use tpmddn_core::memory::MemoryBank;
use tpmddn_core::perception::{GROUND_TRUTH_SEGMENTER, Mapper, NOISY_SEGMENTER};
use tpmddn_mapping::{MappingEngine, NoiseConfig, NoisyDetector};

use crate::AppError;

/// The detector MASMap uses when a request names none.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Detector {
    /// The ground-truth detector (the simulator's instance segmentation).
    #[default]
    GroundTruth,
    /// The seeded noisy detector (misses, false positives, confusions, depth noise).
    Noisy,
}

impl Detector {
    /// The detector's name in `MappingSettings.segmenter` (empty: the engine's default, ground
    /// truth).
    pub fn segmenter(self) -> &'static str {
        match self {
            Detector::GroundTruth => "",
            Detector::Noisy => NOISY_SEGMENTER,
        }
    }
}

/// The segmenters the in-process mapping engine offers by name.
pub fn local_segmenters() -> Vec<String> {
    vec![
        GROUND_TRUTH_SEGMENTER.to_string(),
        NOISY_SEGMENTER.to_string(),
    ]
}

/// MASMap over `bank` with the ground-truth detector and the noisy one (seeded `noise_seed`,
/// also returned for its depth noise), `detector` being the default for requests that name
/// none.
pub fn mapping_engine(
    bank: Arc<dyn MemoryBank>,
    detector: Detector,
    noise_seed: u64,
) -> Result<(MappingEngine, NoisyDetector), AppError> {
    let (engine, noise) = engine_with_noise(bank, noise_seed);
    let engine = match detector {
        Detector::GroundTruth => engine,
        Detector::Noisy => engine.with_default_detector(NOISY_SEGMENTER)?,
    };
    Ok((engine, noise))
}

/// MASMap in process over `bank`: the ground-truth detector by default, the seeded noisy one
/// by name.
pub fn local_mapper(bank: Arc<dyn MemoryBank>, noise_seed: u64) -> Arc<dyn Mapper> {
    Arc::new(engine_with_noise(bank, noise_seed).0)
}

/// The engine over `bank` with the noisy detector (seeded `noise_seed`) beside the
/// ground-truth one, and the noisy detector.
fn engine_with_noise(bank: Arc<dyn MemoryBank>, noise_seed: u64) -> (MappingEngine, NoisyDetector) {
    let noise = NoisyDetector::new(NoiseConfig {
        seed: noise_seed,
        ..NoiseConfig::default()
    });
    let engine = MappingEngine::new(bank).with_detector(NOISY_SEGMENTER, Arc::new(noise));
    (engine, noise)
}
