//! The phases an evaluation can be started in: which split, what the agent senses and its
//! clocks. Until phases are read from a file, every public split of the dataset is a phase of
//! its own name, with the semantic sensor on (as Table 1's ground-truth detector is).

use std::time::Duration;

use tpmddn_core::CoreError;
use tpmddn_core::limits::check_len;

use crate::view::SensorSwitches;

/// Default time an agent has to answer an observation.
pub const DEFAULT_STEP_DEADLINE: Duration = Duration::from_secs(10);

/// Default time a dropped stream may stay away before the rest of its evaluation fails.
pub const DEFAULT_RESUME_GRACE: Duration = Duration::from_secs(300);

/// Largest agent message the Arena accepts, bytes (an answer is a few dozen).
pub const DEFAULT_MAX_AGENT_MESSAGE_BYTES: u32 = 64 * 1024;

/// Longest phase or split name, bytes.
pub const MAX_PHASE_NAME_BYTES: usize = 32;

/// One phase.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// Its name.
    pub name: String,
    /// The dataset split it plays.
    pub split: String,
    /// What the agent senses, and the clocks.
    pub switches: SensorSwitches,
}

/// The phases offered.
#[derive(Debug, Clone, PartialEq)]
pub struct Phases {
    phases: Vec<Phase>,
}

impl Phases {
    /// One phase per public split in `splits`, named after it: semantic sensor and LookAround
    /// on, `step_deadline` to answer, `resume_grace` to come back, ε_dis `success_distance_m`.
    pub fn public(
        splits: &[&str],
        step_deadline: Duration,
        resume_grace: Duration,
        success_distance_m: f64,
    ) -> Phases {
        let millis = |d: Duration| u32::try_from(d.as_millis()).unwrap_or(u32::MAX);
        Phases {
            phases: splits
                .iter()
                .map(|s| Phase {
                    name: (*s).to_string(),
                    split: (*s).to_string(),
                    switches: SensorSwitches {
                        semantic: true,
                        look_around: true,
                        step_deadline_ms: millis(step_deadline),
                        resume_grace_ms: millis(resume_grace),
                        success_distance_m,
                        max_message_bytes: DEFAULT_MAX_AGENT_MESSAGE_BYTES,
                    },
                })
                .collect(),
        }
    }

    /// The phase a request names: `phase` when given, else the public split `split`;
    /// `InvalidArgument` naming the field for an unknown or missing one, or a `split` that
    /// contradicts the phase's.
    pub fn resolve(&self, phase: &str, split: &str) -> Result<&Phase, CoreError> {
        check_len("phase", phase, MAX_PHASE_NAME_BYTES)?;
        check_len("split", split, MAX_PHASE_NAME_BYTES)?;
        let (field, name) = match (phase.is_empty(), split.is_empty()) {
            (true, true) => {
                return Err(CoreError::invalid_argument(format!(
                    "phase: give a phase or a split (one of {})",
                    self.names().join(", ")
                )));
            }
            (true, false) => ("split", split),
            (false, _) => ("phase", phase),
        };
        let found = self.phases.iter().find(|p| p.name == name).ok_or_else(|| {
            CoreError::invalid_argument(format!(
                "{field}: unknown {field} {name:?}; the phases are {}",
                self.names().join(", ")
            ))
        })?;
        if !phase.is_empty() && !split.is_empty() && split != found.split {
            return Err(CoreError::invalid_argument(format!(
                "split: phase {phase:?} plays split {:?}, not {split:?}",
                found.split
            )));
        }
        Ok(found)
    }

    /// The phases' names.
    pub fn names(&self) -> Vec<&str> {
        self.phases.iter().map(|p| p.name.as_str()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_phase_is_found_by_name_or_by_its_split_and_anything_else_named() {
        let phases = Phases::public(
            &["val", "test"],
            DEFAULT_STEP_DEADLINE,
            DEFAULT_RESUME_GRACE,
            1.5,
        );
        assert_eq!(phases.resolve("", "val").unwrap().split, "val");
        assert_eq!(phases.resolve("test", "").unwrap().split, "test");
        assert_eq!(phases.resolve("test", "test").unwrap().name, "test");
        let e = phases.resolve("", "nope").unwrap_err();
        assert!(
            e.message.starts_with("split: unknown split"),
            "{}",
            e.message
        );
        let e = phases.resolve("hidden", "").unwrap_err();
        assert!(
            e.message.starts_with("phase: unknown phase"),
            "{}",
            e.message
        );
        let e = phases.resolve("test", "val").unwrap_err();
        assert!(e.message.starts_with("split:"), "{}", e.message);
        assert!(phases.resolve("", "").is_err());
        assert_eq!(
            phases.resolve("val", "").unwrap().switches.step_deadline_ms,
            10_000
        );
    }
}
