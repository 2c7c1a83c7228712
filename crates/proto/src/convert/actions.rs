//! Actions and action feedback: the enums both ways and their `i32` wire values.

use tpmddn_core::{Action, ActionFeedback, CoreError};

use super::invalid;
use crate::v1 as pb;

impl From<Action> for pb::Action {
    fn from(action: Action) -> Self {
        match action {
            Action::MoveAhead => pb::Action::MoveAhead,
            Action::RotateLeft => pb::Action::RotateLeft,
            Action::RotateRight => pb::Action::RotateRight,
            Action::LookUp => pb::Action::LookUp,
            Action::LookDown => pb::Action::LookDown,
            Action::Done => pb::Action::Done,
        }
    }
}

impl TryFrom<pb::Action> for Action {
    type Error = CoreError;
    fn try_from(action: pb::Action) -> Result<Self, Self::Error> {
        action_from_enum(action, "action")
    }
}

fn action_from_enum(action: pb::Action, field: &str) -> Result<Action, CoreError> {
    Ok(match action {
        pb::Action::Unspecified => {
            return Err(invalid(
                field,
                "is ACTION_UNSPECIFIED; expected one of MoveAhead, RotateLeft, RotateRight, \
                 LookUp, LookDown, Done",
            ));
        }
        pb::Action::MoveAhead => Action::MoveAhead,
        pb::Action::RotateLeft => Action::RotateLeft,
        pb::Action::RotateRight => Action::RotateRight,
        pb::Action::LookUp => Action::LookUp,
        pb::Action::LookDown => Action::LookDown,
        pb::Action::Done => Action::Done,
    })
}

/// The action of a wire enum field (`i32` in prost messages); unknown values and
/// `ACTION_UNSPECIFIED` are `InvalidArgument` naming `field`.
pub fn action_from_wire(value: i32, field: &str) -> Result<Action, CoreError> {
    let action = pb::Action::try_from(value)
        .map_err(|_| invalid(field, format!("unknown action value {value}")))?;
    action_from_enum(action, field)
}

/// The wire enum value (`i32`) of an action.
pub fn action_to_wire(action: Action) -> i32 {
    pb::Action::from(action) as i32
}

impl From<ActionFeedback> for pb::ActionFeedback {
    fn from(feedback: ActionFeedback) -> Self {
        match feedback {
            ActionFeedback::Success => pb::ActionFeedback::Success,
            ActionFeedback::Obstructed => pb::ActionFeedback::Obstructed,
            ActionFeedback::OutOfBounds => pb::ActionFeedback::OutOfBounds,
        }
    }
}

impl TryFrom<pb::ActionFeedback> for ActionFeedback {
    type Error = CoreError;
    fn try_from(feedback: pb::ActionFeedback) -> Result<Self, Self::Error> {
        feedback_from_enum(feedback, "feedback")
    }
}

fn feedback_from_enum(
    feedback: pb::ActionFeedback,
    field: &str,
) -> Result<ActionFeedback, CoreError> {
    Ok(match feedback {
        pb::ActionFeedback::Unspecified => {
            return Err(invalid(
                field,
                "is ACTION_FEEDBACK_UNSPECIFIED; expected Success, Obstructed or OutOfBounds",
            ));
        }
        pb::ActionFeedback::Success => ActionFeedback::Success,
        pb::ActionFeedback::Obstructed => ActionFeedback::Obstructed,
        pb::ActionFeedback::OutOfBounds => ActionFeedback::OutOfBounds,
    })
}

/// The feedback of a wire enum field (`i32`); unknown values and `ACTION_FEEDBACK_UNSPECIFIED`
/// are `InvalidArgument` naming `field`.
pub fn feedback_from_wire(value: i32, field: &str) -> Result<ActionFeedback, CoreError> {
    let feedback = pb::ActionFeedback::try_from(value)
        .map_err(|_| invalid(field, format!("unknown action feedback value {value}")))?;
    feedback_from_enum(feedback, field)
}

/// The wire enum value (`i32`) of an action feedback.
pub fn feedback_to_wire(feedback: ActionFeedback) -> i32 {
    pb::ActionFeedback::from(feedback) as i32
}
