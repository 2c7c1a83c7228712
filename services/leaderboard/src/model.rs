//! The leaderboard API's own types: what a participant submits ([`SubmitSubmission`], the REST
//! body and the submission file `tpmddn leaderboard submission` writes) and what callers read
//! back ([`SubmissionView`], [`LeaderboardView`]). Field names mirror the messages of
//! `proto/tpmddn/v1/leaderboard.proto` (snake_case), so the REST bodies are these types in JSON
//! and the gRPC adapter converts them field by field.
//!
//! Rates are fractions in [0, 1]; STL is in steps; times are RFC 3339 (UTC).

use serde::{Deserialize, Serialize};
use tpmddn_api::ErrorView;
use tpmddn_bench::record::{EpisodeRecord, Metrics};
use tpmddn_core::leaderboard::{
    DeclaredColumns, EpisodeActions, RankBy, ReplayStep, SubmissionRequest, SubmissionState,
};
use tpmddn_core::{Action, CoreError};

/// One action of a submission (`ReplayStep`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct ReplayStepBody {
    /// The action's AI2-THOR name (`MoveAhead`, `RotateLeft`, `RotateRight`, `LookUp`,
    /// `LookDown`, `Done`; case-insensitive; the wire names `ACTION_MOVE_AHEAD`, ... too).
    pub action: String,
    /// For `Done`: the subtask the agent declares satisfied; unset: every pending subtask is
    /// checked. Ignored for other actions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subtask_index: Option<u32>,
}

/// The actions of one episode (`EpisodeActions`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct EpisodeActionsBody {
    /// The dataset episode id.
    pub episode_id: String,
    /// The actions in order (at most the episode's step budget are replayed).
    pub steps: Vec<ReplayStepBody>,
}

/// A submission (`SubmitRequest`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct SubmitSubmission {
    /// Who submits (a team or a person).
    pub participant: String,
    /// The method's name, for the table.
    pub method: String,
    /// A description or a link to the method.
    pub description: String,
    /// The dataset split (`test`, `val`, ...).
    pub split: String,
    /// One entry per episode of the split; a missing episode scores as a failure.
    pub episodes: Vec<EpisodeActionsBody>,
    /// Declared: the method is zero-shot.
    pub zero_shot: bool,
    /// Declared: the method uses large-model inference.
    pub large_model_inference: bool,
    /// Declared: the method keeps an explicit history.
    pub explicit_history: bool,
}

/// The action named `name` (field `field` in errors): AI2-THOR names or the wire names,
/// case-insensitive; `ACTION_UNSPECIFIED` (or nothing) is `InvalidArgument` like on gRPC.
pub fn action_from_name(name: &str, field: &str) -> Result<Action, CoreError> {
    let trimmed = name.trim();
    let bare: String = trimmed
        .strip_prefix("ACTION_")
        .or_else(|| trimmed.strip_prefix("action_"))
        .unwrap_or(trimmed)
        .chars()
        .filter(|c| *c != '_')
        .collect();
    if bare.is_empty() || bare.eq_ignore_ascii_case("unspecified") {
        return Err(CoreError::invalid_argument(format!(
            "{field}: is ACTION_UNSPECIFIED; expected one of MoveAhead, RotateLeft, RotateRight, \
             LookUp, LookDown, Done"
        )));
    }
    bare.parse::<Action>()
        .map_err(|e| CoreError::invalid_argument(format!("{field}: {}", e.message)))
}

impl SubmitSubmission {
    /// The domain request (actions parsed; the service checks the rest against the dataset).
    pub fn to_request(&self) -> Result<SubmissionRequest, CoreError> {
        let episodes = self
            .episodes
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let steps = e
                    .steps
                    .iter()
                    .enumerate()
                    .map(|(j, s)| {
                        Ok(ReplayStep {
                            action: action_from_name(
                                &s.action,
                                &format!("episodes[{i}].steps[{j}].action"),
                            )?,
                            subtask_index: s.subtask_index,
                        })
                    })
                    .collect::<Result<Vec<_>, CoreError>>()?;
                Ok(EpisodeActions {
                    episode_id: e.episode_id.clone(),
                    steps,
                })
            })
            .collect::<Result<Vec<_>, CoreError>>()?;
        Ok(SubmissionRequest {
            participant: self.participant.clone(),
            method: self.method.clone(),
            description: self.description.clone(),
            split: self.split.clone(),
            declared: DeclaredColumns {
                zero_shot: self.zero_shot,
                large_model_inference: self.large_model_inference,
                explicit_history: self.explicit_history,
            },
            episodes,
        })
    }

    /// The body of a domain request (the inverse of [`SubmitSubmission::to_request`]).
    pub fn from_request(r: &SubmissionRequest) -> Self {
        SubmitSubmission {
            participant: r.participant.clone(),
            method: r.method.clone(),
            description: r.description.clone(),
            split: r.split.clone(),
            episodes: r
                .episodes
                .iter()
                .map(|e| EpisodeActionsBody {
                    episode_id: e.episode_id.clone(),
                    steps: e
                        .steps
                        .iter()
                        .map(|s| ReplayStepBody {
                            action: s.action.name().to_string(),
                            subtask_index: s.subtask_index,
                        })
                        .collect(),
                })
                .collect(),
            zero_shot: r.declared.zero_shot,
            large_model_inference: r.declared.large_model_inference,
            explicit_history: r.declared.explicit_history,
        }
    }
}

/// A submission and its scores (`Submission`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmissionView {
    /// The submission's id.
    pub submission_id: String,
    /// Its state (`pending`, `scoring`, `scored`, `rejected`).
    pub state: SubmissionState,
    /// Who submitted.
    pub participant: String,
    /// The method's name.
    pub method: String,
    /// The description.
    pub description: String,
    /// The split.
    pub split: String,
    /// Episodes with actions in the submission.
    pub episodes_submitted: u32,
    /// The measures computed by replay over every episode of the split (when scored).
    pub metrics: Option<Metrics>,
    /// Per-episode replay records (only when asked for, once scored).
    pub episodes: Vec<EpisodeRecord>,
    /// When it was received, RFC 3339.
    pub submitted_at: String,
    /// When it was scored or rejected, RFC 3339.
    pub scored_at: Option<String>,
    /// Why it was rejected.
    pub error: Option<ErrorView>,
    /// Declared: the method is zero-shot.
    pub zero_shot: bool,
    /// Declared: the method uses large-model inference.
    pub large_model_inference: bool,
    /// Declared: the method keeps an explicit history.
    pub explicit_history: bool,
    /// `submitted_at`, ms since the Unix epoch (not serialised).
    #[serde(skip)]
    pub submitted_ms: i64,
    /// `scored_at`, ms since the Unix epoch (not serialised).
    #[serde(skip)]
    pub scored_ms: Option<i64>,
}

/// One row of a leaderboard (`LeaderboardEntry`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderboardEntryView {
    /// Rank, from 1.
    pub rank: u32,
    /// The scored submission (without per-episode records).
    pub submission: SubmissionView,
}

/// A page of a leaderboard (`ListEntriesResponse`, with the split and ranking it is of).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeaderboardView {
    /// The split.
    pub split: String,
    /// The ranking measure (`sr`, `isr`, `ispl`).
    pub rank_by: RankBy,
    /// The rows, best first.
    pub entries: Vec<LeaderboardEntryView>,
    /// The next page's token; empty: none.
    pub next_page_token: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_parse_by_either_name_and_unspecified_is_refused() {
        for a in Action::ALL {
            assert_eq!(action_from_name(a.name(), "f").unwrap(), a);
        }
        assert_eq!(
            action_from_name("ACTION_MOVE_AHEAD", "f").unwrap(),
            Action::MoveAhead
        );
        assert_eq!(
            action_from_name("look_down", "f").unwrap(),
            Action::LookDown
        );
        let e = action_from_name("ACTION_UNSPECIFIED", "episodes[0].steps[2].action").unwrap_err();
        assert!(
            e.message
                .starts_with("episodes[0].steps[2].action: is ACTION_UNSPECIFIED"),
            "{}",
            e.message
        );
        assert!(action_from_name("", "f").is_err());
        let e = action_from_name("Jump", "f").unwrap_err();
        assert!(e.message.contains("Jump"), "{}", e.message);
    }

    #[test]
    fn a_body_round_trips_through_the_domain_request() {
        let body = SubmitSubmission {
            participant: "p".into(),
            method: "m".into(),
            split: "val".into(),
            episodes: vec![EpisodeActionsBody {
                episode_id: "val-0000".into(),
                steps: vec![
                    ReplayStepBody {
                        action: "MoveAhead".into(),
                        subtask_index: None,
                    },
                    ReplayStepBody {
                        action: "Done".into(),
                        subtask_index: Some(1),
                    },
                ],
            }],
            zero_shot: true,
            ..Default::default()
        };
        let request = body.to_request().unwrap();
        assert_eq!(request.episodes[0].steps[1].subtask_index, Some(1));
        assert!(request.declared.zero_shot);
        assert_eq!(SubmitSubmission::from_request(&request), body);
    }
}
