//! The versioned prompts (`prompts/<role>.v<N>.md`, compiled in) and the text forms of an
//! episode's context that fill them.
//!
//! A prompt file holds an HTML comment describing it, a `## System` section and a `## User`
//! section; `{{name}}` placeholders in the user section are replaced when rendering.

use tpmddn_core::AgentPose;
use tpmddn_core::decision::{DecisionRole, EpisodeContext, Subtask};
use tpmddn_core::memory::{ObjectMemoryEntry, TargetMemoryEntry};

/// One prompt: its role, version and the two messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Prompt {
    /// The decision module it is for.
    pub role: DecisionRole,
    /// Its name and version (`break.v1`), recorded with every call.
    pub version: &'static str,
    /// The whole file.
    pub source: &'static str,
}

/// BreakLLM's prompt.
pub const BREAK_V1: Prompt = Prompt {
    role: DecisionRole::Break,
    version: "break.v1",
    source: include_str!("../prompts/break.v1.md"),
};

/// LocateLLM's prompt.
pub const LOCATE_V1: Prompt = Prompt {
    role: DecisionRole::Locate,
    version: "locate.v1",
    source: include_str!("../prompts/locate.v1.md"),
};

/// StatusMLLM's prompt.
pub const STATUS_V1: Prompt = Prompt {
    role: DecisionRole::Status,
    version: "status.v1",
    source: include_str!("../prompts/status.v1.md"),
};

/// The prompt in use for `role`.
pub const fn prompt_for(role: DecisionRole) -> Prompt {
    match role {
        DecisionRole::Break => BREAK_V1,
        DecisionRole::Locate => LOCATE_V1,
        DecisionRole::Status => STATUS_V1,
    }
}

impl Prompt {
    /// The system message (the `## System` section, trimmed); empty when the file has none.
    pub fn system(&self) -> &'static str {
        self.section("## System").unwrap_or("")
    }

    /// The user template (the `## User` section, trimmed); empty when the file has none.
    pub fn user_template(&self) -> &'static str {
        self.section("## User").unwrap_or("")
    }

    fn section(&self, heading: &str) -> Option<&'static str> {
        let src = self.source;
        let start = src.find(&format!("\n{heading}\n"))? + heading.len() + 2;
        let rest = &src[start..];
        let end = rest.find("\n## ").unwrap_or(rest.len());
        Some(rest[..end].trim())
    }

    /// The user message with every `{{key}}` of `values` replaced. Placeholders not given stay
    /// as they are (a test checks none is left).
    pub fn render_user(&self, values: &[(&str, &str)]) -> String {
        let mut out = self.user_template().to_string();
        for (key, value) in values {
            out = out.replace(&format!("{{{{{key}}}}}"), value);
        }
        out
    }
}

/// Subtasks as lines `index. [done|pending] text`.
pub fn subtasks_text(subtasks: &[Subtask], status: &[bool]) -> String {
    if subtasks.is_empty() {
        return "(none)".into();
    }
    subtasks
        .iter()
        .map(|s| {
            let done = status.get(s.index as usize).copied().unwrap_or(false);
            let mut line = format!(
                "{}. [{}] {}",
                s.index,
                if done { "done" } else { "pending" },
                s.text
            );
            if !s.candidate_types.is_empty() {
                line.push_str(&format!(" (candidates: {})", s.candidate_types.join(", ")));
            }
            line
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Target memory as lines `<target, (x, z), feedback> for subtask i at step s`.
pub fn target_memory_text(targets: &[TargetMemoryEntry]) -> String {
    if targets.is_empty() {
        return "(empty)".into();
    }
    targets
        .iter()
        .map(|t| {
            let id = t.object_id.map(|i| format!(" #{i}")).unwrap_or_default();
            format!(
                "<{}{id}, ({:.2}, {:.2}), {}> for subtask {} at step {}",
                t.target_object,
                t.position_xz[0],
                t.position_xz[1],
                t.feedback.label(),
                t.subtask_index,
                t.step
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Object memory as lines `#id class (x, z)`.
pub fn object_memory_text(objects: &[ObjectMemoryEntry]) -> String {
    if objects.is_empty() {
        return "(empty: nothing seen yet)".into();
    }
    objects
        .iter()
        .map(|o| {
            format!(
                "#{} {} ({:.2}, {:.2})",
                o.object_id, o.object_class, o.center_xz[0], o.center_xz[1]
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The pose as `x 1.00, z 2.00, yaw 90`, or `unknown`.
pub fn pose_text(pose: Option<&AgentPose>) -> String {
    match pose {
        Some(p) => format!("x {:.2}, z {:.2}, yaw {:.0} deg", p.x, p.z, p.yaw_deg),
        None => "unknown".into(),
    }
}

/// The values of LocateLLM's placeholders for `context`, with `extra_info` (the loop-avoidance
/// prompt; empty when none).
pub fn locate_values(
    context: &EpisodeContext,
    extra_info: Option<&str>,
) -> Vec<(&'static str, String)> {
    vec![
        ("instruction", context.instruction.clone()),
        (
            "subtasks",
            subtasks_text(&context.subtasks, &context.status),
        ),
        ("target_memory", target_memory_text(&context.target_memory)),
        ("object_memory", object_memory_text(&context.object_memory)),
        ("pose", pose_text(context.pose.as_ref())),
        (
            "extra_info",
            extra_info.map(|e| format!("\n{e}\n")).unwrap_or_default(),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_prompt_has_both_sections_and_fills_all_placeholders() {
        let keys: &[(Prompt, &[&str])] = &[
            (BREAK_V1, &["instruction", "object_types"]),
            (
                LOCATE_V1,
                &[
                    "instruction",
                    "subtasks",
                    "target_memory",
                    "object_memory",
                    "pose",
                    "extra_info",
                ],
            ),
            (
                STATUS_V1,
                &[
                    "instruction",
                    "subtasks",
                    "target_memory",
                    "detections",
                    "success_distance_m",
                ],
            ),
        ];
        for (prompt, names) in keys {
            assert!(!prompt.system().is_empty(), "{}", prompt.version);
            assert!(prompt.system().contains("JSON"), "{}", prompt.version);
            let values: Vec<(&str, &str)> = names.iter().map(|n| (*n, "X")).collect();
            let user = prompt.render_user(&values);
            assert!(!user.contains("{{"), "{}: {user}", prompt.version);
            assert!(!prompt.system().contains("## User"));
            assert_eq!(prompt_for(prompt.role), *prompt);
        }
    }
}
