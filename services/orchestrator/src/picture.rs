//! Top-down pictures of episode runs: the bench's episode picture
//! ([`tpmddn_bench::picture::trajectory_picture`]) with the trajectory coloured by the tempo
//! that chose each action (slow blue, fast orange, unknown purple).

use tpmddn_bench::picture::DrawnStep;

use crate::executor::{StepRecord, Tempo};

const SLOW: [u8; 3] = [40, 90, 220];
const FAST: [u8; 3] = [230, 120, 20];
const OTHER: [u8; 3] = [120, 40, 160];

/// `steps` as the picture draws them: each coloured by its tempo.
pub fn drawn_steps(steps: &[StepRecord]) -> Vec<DrawnStep> {
    steps
        .iter()
        .map(|s| DrawnStep {
            action: s.action,
            feedback: s.feedback,
            pose: s.pose,
            color: match s.tempo {
                Tempo::Slow => SLOW,
                Tempo::Fast => FAST,
                Tempo::Unspecified => OTHER,
            },
        })
        .collect()
}
