//! MASMap, the paper's Multidimensional Accumulated Semantic Map (§4.1.1, and the grids of the
//! affordance-map paragraph of §4.1.3), as the `tpmddn-mapping` service.
//!
//! * [`cloud`]: depth pixels to world points, voxel down-sampling, pruning, overlap scores
//!   through an R*-tree;
//! * [`accumulate`]: the os*/ros* update rule over the clouds of one integration;
//! * [`fusion`]: 2D objects (points dropped) fused into object memory by IoU and Hungarian
//!   matching;
//! * [`grids`]: navigable / obstacle / explored / semantic grids from point heights;
//! * [`detectors`]: the ground-truth detector and the seeded noisy detector;
//! * [`engine`]: [`MappingEngine`], the `Mapper` port over a memory bank;
//! * [`eval`]: scores against the simulator's ground truth (tests and `tpmddn map eval`).
//!
//! Frames and units: world y up, floor x–z, metres; camera frame x right, y up, z forward.

#![warn(missing_docs)]

pub mod accumulate;
pub mod cloud;
pub mod detectors;
pub mod engine;
pub mod eval;
pub mod fusion;
pub mod grids;

pub use detectors::{GROUND_TRUTH, GroundTruthDetector, NOISY, NoiseConfig, NoisyDetector};
pub use engine::{
    DEFAULT_CONFIRMED_SCORE, DEFAULT_MIN_SIGHTINGS, MappingEngine, Observation, observe,
    run_cpu_bound, validate_frames,
};
