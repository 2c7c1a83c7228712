//! The agent's discrete actions and the feedback each one returns.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::CoreError;

/// One primitive action, with AI2-THOR's names. Step sizes are simulator settings
/// (MoveAhead 0.25 m, rotations and looks 30° by default).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    /// Move forward along the current yaw by the move step (metres).
    MoveAhead,
    /// Turn left (yaw decreases) by the rotation step (degrees).
    RotateLeft,
    /// Turn right (yaw increases) by the rotation step (degrees).
    RotateRight,
    /// Tilt the camera up (horizon decreases) by the look step (degrees).
    LookUp,
    /// Tilt the camera down (horizon increases) by the look step (degrees).
    LookDown,
    /// Declare that the current target has been found; the pose does not change.
    Done,
}

impl Action {
    /// Every action, in the order of the wire enum.
    pub const ALL: [Action; 6] = [
        Action::MoveAhead,
        Action::RotateLeft,
        Action::RotateRight,
        Action::LookUp,
        Action::LookDown,
        Action::Done,
    ];

    /// AI2-THOR's name of the action (`"MoveAhead"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Action::MoveAhead => "MoveAhead",
            Action::RotateLeft => "RotateLeft",
            Action::RotateRight => "RotateRight",
            Action::LookUp => "LookUp",
            Action::LookDown => "LookDown",
            Action::Done => "Done",
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Action {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Action::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                CoreError::invalid_argument(format!(
                    "unknown action {s:?}; expected one of MoveAhead, RotateLeft, RotateRight, LookUp, LookDown, Done"
                ))
            })
    }
}

/// What happened when an action was executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ActionFeedback {
    /// The action was carried out.
    Success,
    /// The move would collide with a wall or an object; the agent did not move.
    Obstructed,
    /// The move (or the look) would leave the house or the allowed range; nothing changed.
    OutOfBounds,
}

impl ActionFeedback {
    /// The feedback name used in target memory and reports (`"Success"`, `"Obstructed"`,
    /// `"Out-of-Bounds"`).
    pub const fn name(self) -> &'static str {
        match self {
            ActionFeedback::Success => "Success",
            ActionFeedback::Obstructed => "Obstructed",
            ActionFeedback::OutOfBounds => "Out-of-Bounds",
        }
    }
}

impl fmt::Display for ActionFeedback {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_names_parse_back() {
        for a in Action::ALL {
            assert_eq!(a.name().parse::<Action>().unwrap(), a);
        }
        assert_eq!("moveahead".parse::<Action>().unwrap(), Action::MoveAhead);
        let err = "Jump".parse::<Action>().unwrap_err();
        assert_eq!(err.kind, crate::ErrorKind::InvalidArgument);
        assert!(err.message.contains("Jump"));
    }
}
