//! The JSON answers the prompts ask for, and their validation against the episode: a model's
//! answer is accepted only when it parses (serde) and passes every check here; otherwise the
//! reason is sent back to the model on the next attempt.

use serde::Deserialize;
use serde_json::Value;
use tpmddn_core::AgentPose;
use tpmddn_core::decision::{
    EpisodeContext, Exclusion, ExploreDirection, LocateDecision, LocateTarget, Subtask,
};
use tpmddn_core::pose::normalize_yaw_deg;

/// Most subtasks accepted from BreakLLM.
pub const MAX_SUBTASKS: usize = 16;

/// Most candidate types kept per subtask.
pub const MAX_CANDIDATES: usize = 5;

/// How far ahead an exploration point is put, metres.
pub const EXPLORE_STEP_M: f64 = 2.0;

/// The first JSON object in `content` (models wrap answers in code fences or prose).
pub fn extract_json(content: &str) -> Result<Value, String> {
    let start = content
        .find('{')
        .ok_or_else(|| "the answer holds no JSON object".to_string())?;
    let mut stream = serde_json::Deserializer::from_str(&content[start..]).into_iter::<Value>();
    match stream.next() {
        Some(Ok(v @ Value::Object(_))) => Ok(v),
        Some(Ok(_)) => Err("the answer is not a JSON object".into()),
        Some(Err(e)) => Err(format!("the answer is not valid JSON: {e}")),
        None => Err("the answer holds no JSON object".into()),
    }
}

fn from_value<T: for<'de> Deserialize<'de>>(value: Value) -> Result<T, String> {
    serde_json::from_value(value).map_err(|e| format!("the JSON does not match the schema: {e}"))
}

#[derive(Debug, Deserialize)]
struct BreakReply {
    subtasks: Vec<BreakReplySubtask>,
}

#[derive(Debug, Deserialize)]
struct BreakReplySubtask {
    text: String,
    #[serde(default)]
    requirement: Option<String>,
    #[serde(default)]
    preference: Option<String>,
    #[serde(default)]
    candidate_types: Vec<String>,
}

/// `name` as one of `known` (ASCII case-insensitive, spaces ignored), if it is one.
pub fn canonical_type(name: &str, known: &[String]) -> Option<String> {
    let squashed: String = name.chars().filter(|c| !c.is_whitespace()).collect();
    known
        .iter()
        .find(|k| k.eq_ignore_ascii_case(&squashed))
        .cloned()
}

/// Validates BreakLLM's answer: 1 to [`MAX_SUBTASKS`] subtasks with non-empty text; a missing
/// requirement is the text; candidate types not among `known_types` are dropped.
pub fn parse_break(content: &str, known_types: &[String]) -> Result<Vec<Subtask>, String> {
    let reply: BreakReply = from_value(extract_json(content)?)?;
    if reply.subtasks.is_empty() {
        return Err("subtasks is empty; give at least one subtask".into());
    }
    if reply.subtasks.len() > MAX_SUBTASKS {
        return Err(format!(
            "{} subtasks is more than the {MAX_SUBTASKS} allowed",
            reply.subtasks.len()
        ));
    }
    let mut out = Vec::with_capacity(reply.subtasks.len());
    for (i, s) in reply.subtasks.into_iter().enumerate() {
        let text = s.text.trim().to_string();
        if text.is_empty() {
            return Err(format!("subtasks[{i}].text is empty"));
        }
        let requirement = s
            .requirement
            .map(|r| r.trim().to_string())
            .filter(|r| !r.is_empty())
            .unwrap_or_else(|| text.clone());
        let mut candidate_types: Vec<String> = Vec::new();
        for c in &s.candidate_types {
            if let Some(t) = canonical_type(c, known_types)
                && !candidate_types.contains(&t)
                && candidate_types.len() < MAX_CANDIDATES
            {
                candidate_types.push(t);
            }
        }
        out.push(Subtask {
            index: i as u32,
            text,
            requirement,
            preference: s.preference.unwrap_or_default().trim().to_string(),
            candidate_types,
        });
    }
    Ok(out)
}

#[derive(Debug, Deserialize)]
struct LocateReply {
    subtask_index: i64,
    decision: String,
    #[serde(default)]
    object_id: Option<u64>,
    #[serde(default)]
    object_class: Option<String>,
    #[serde(default)]
    x: Option<f64>,
    #[serde(default)]
    z: Option<f64>,
    #[serde(default)]
    yaw_deg: Option<f64>,
    #[serde(default)]
    reason: String,
}

/// A validated LocateLLM answer.
#[derive(Debug, Clone, PartialEq)]
pub struct LocateChoice {
    /// The pending subtask served.
    pub subtask_index: u32,
    /// The decision (positions from the object memory, never from the model's text).
    pub decision: LocateDecision,
    /// The model's reason.
    pub reason: String,
}

/// The point `EXPLORE_STEP_M` ahead of `pose` along `yaw_deg`.
pub fn explore_point(pose: Option<&AgentPose>, yaw_deg: f64) -> Option<[f64; 2]> {
    let p = pose?;
    let yaw = yaw_deg.to_radians();
    Some([
        p.x + EXPLORE_STEP_M * yaw.sin(),
        p.z + EXPLORE_STEP_M * yaw.cos(),
    ])
}

/// Validates LocateLLM's answer against the context: the subtask must be pending; a target
/// must be an object of the object memory (by id, or by class near the given x, z) that no
/// exclusion forbids, and its position is the memory's; an exploration needs a finite yaw.
pub fn parse_locate(
    content: &str,
    context: &EpisodeContext,
    exclusions: &[Exclusion],
) -> Result<LocateChoice, String> {
    let reply: LocateReply = from_value(extract_json(content)?)?;
    let pending = context.pending();
    let index = u32::try_from(reply.subtask_index)
        .ok()
        .filter(|i| pending.contains(i))
        .ok_or_else(|| {
            format!(
                "subtask_index {} is not a pending subtask (pending: {pending:?})",
                reply.subtask_index
            )
        })?;
    let reason = reply.reason.trim().to_string();
    match reply.decision.trim().to_ascii_lowercase().as_str() {
        "target" | "goto" | "object" => {
            let entry = match reply.object_id {
                Some(id) => context
                    .object_memory
                    .iter()
                    .find(|o| o.object_id == id)
                    .ok_or_else(|| format!("object_id {id} is not in the object memory"))?,
                None => {
                    let class = reply
                        .object_class
                        .as_deref()
                        .filter(|c| !c.trim().is_empty())
                        .ok_or("a target needs object_id (from the object memory)")?;
                    let near = match (reply.x, reply.z) {
                        (Some(x), Some(z)) if x.is_finite() && z.is_finite() => Some([x, z]),
                        _ => None,
                    };
                    context
                        .object_memory
                        .iter()
                        .filter(|o| o.object_class.eq_ignore_ascii_case(class.trim()))
                        .filter(|o| {
                            !exclusions.iter().any(|e| {
                                e.excludes(&o.object_class, Some(o.object_id), o.center_xz)
                            })
                        })
                        .min_by(|a, b| {
                            let d = |o: &&tpmddn_core::memory::ObjectMemoryEntry| {
                                near.map_or(0.0, |p| {
                                    (o.center_xz[0] - p[0]).powi(2)
                                        + (o.center_xz[1] - p[1]).powi(2)
                                })
                            };
                            d(a).total_cmp(&d(b))
                        })
                        .ok_or_else(|| {
                            format!("no object of class {class:?} is in the object memory")
                        })?
                }
            };
            if let Some(e) = exclusions
                .iter()
                .find(|e| e.excludes(&entry.object_class, Some(entry.object_id), entry.center_xz))
            {
                return Err(format!(
                    "object {} ({}) is excluded: do not select {}",
                    entry.object_id,
                    entry.object_class,
                    e.describe()
                ));
            }
            Ok(LocateChoice {
                subtask_index: index,
                decision: LocateDecision::Target(LocateTarget {
                    object_class: entry.object_class.clone(),
                    object_id: Some(entry.object_id),
                    position: entry.center_xz,
                }),
                reason,
            })
        }
        "explore" => {
            let yaw = reply
                .yaw_deg
                .filter(|y| y.is_finite())
                .ok_or("an exploration needs a finite yaw_deg")?;
            let yaw = normalize_yaw_deg(yaw);
            Ok(LocateChoice {
                subtask_index: index,
                decision: LocateDecision::Explore(ExploreDirection {
                    yaw_deg: yaw,
                    position: explore_point(context.pose.as_ref(), yaw),
                }),
                reason,
            })
        }
        other => Err(format!(
            "decision {other:?} is neither \"target\" nor \"explore\""
        )),
    }
}

#[derive(Debug, Deserialize)]
struct StatusReply {
    #[serde(default)]
    completed_subtask: Option<i64>,
    #[serde(default)]
    reason: String,
    status: Vec<bool>,
}

/// A validated StatusMLLM answer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusJudgement {
    /// The subtask just completed, if any.
    pub completed_subtask: Option<u32>,
    /// The model's reason.
    pub reason: String,
    /// The updated status (done subtasks stay done).
    pub status: Vec<bool>,
}

/// Validates StatusMLLM's answer: one status per subtask; a completed subtask must have been
/// pending and be marked done. Subtasks done before stay done whatever the answer says; when
/// the answer marks pending subtasks done without naming one, the first is the one completed.
pub fn parse_status(content: &str, context: &EpisodeContext) -> Result<StatusJudgement, String> {
    let reply: StatusReply = from_value(extract_json(content)?)?;
    let n = context.subtasks.len();
    if reply.status.len() != n {
        return Err(format!(
            "status has {} entries but there are {n} subtasks",
            reply.status.len()
        ));
    }
    let status: Vec<bool> = context
        .status
        .iter()
        .zip(&reply.status)
        .map(|(before, now)| *before || *now)
        .collect();
    let completed = match reply.completed_subtask {
        Some(k) => {
            let k = u32::try_from(k)
                .ok()
                .filter(|k| (*k as usize) < n)
                .ok_or_else(|| format!("completed_subtask {k} is not a subtask index"))?;
            if context.status[k as usize] {
                return Err(format!("completed_subtask {k} was already done"));
            }
            if !reply.status[k as usize] {
                return Err(format!("completed_subtask is {k} but status[{k}] is false"));
            }
            Some(k)
        }
        None => (0..n)
            .find(|&i| !context.status[i] && status[i])
            .map(|i| i as u32),
    };
    Ok(StatusJudgement {
        completed_subtask: completed,
        reason: reply.reason.trim().to_string(),
        status,
    })
}

#[cfg(test)]
mod tests {
    use tpmddn_core::memory::ObjectMemoryEntry;

    use super::*;

    fn context() -> EpisodeContext {
        let obj = |id, class: &str, x| ObjectMemoryEntry {
            object_id: id,
            object_class: class.into(),
            center_xz: [x, 1.0],
            bbox_xz: [x - 0.5, 0.5, x + 0.5, 1.5],
            center_y: 0.4,
            score: 1.0,
            observations: 1,
            first_seen_step: 0,
            last_seen_step: 0,
        };
        EpisodeContext {
            instruction: "watch a movie and get a snack".into(),
            subtasks: vec![
                Subtask::new(0, "watch a movie"),
                Subtask::new(1, "get a snack"),
            ],
            status: vec![true, false],
            object_memory: vec![
                obj(1, "Television", 0.0),
                obj(2, "Apple", 3.0),
                obj(3, "Apple", 6.0),
            ],
            pose: Some(AgentPose::new(0.0, 0.0, 0.0)),
            ..EpisodeContext::default()
        }
    }

    #[test]
    fn json_is_found_inside_prose_and_fences() {
        let v = extract_json("Sure!\n```json\n{\"a\": 1}\n```\nbye").unwrap();
        assert_eq!(v["a"], 1);
        assert!(extract_json("no json").is_err());
        assert!(
            extract_json("{\"a\": ")
                .unwrap_err()
                .contains("not valid JSON")
        );
    }

    #[test]
    fn break_answers_are_validated() {
        let known = vec!["Television".to_string(), "Apple".to_string()];
        let s = parse_break(
            r#"{"subtasks":[{"text":"watch a movie","candidate_types":["television","Spaceship","Television"]},{"text":"eat","requirement":"eat","preference":"something sweet"}]}"#,
            &known,
        )
        .unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].candidate_types, vec!["Television"]);
        assert_eq!(s[0].requirement, "watch a movie");
        assert_eq!(s[1].preference, "something sweet");
        assert!(parse_break(r#"{"subtasks":[]}"#, &known).is_err());
        assert!(parse_break(r#"{"subtasks":[{"text":"  "}]}"#, &known).is_err());
        assert!(
            parse_break(r#"{"tasks":[]}"#, &known)
                .unwrap_err()
                .contains("schema")
        );
    }

    #[test]
    fn locate_answers_are_checked_against_memory_and_exclusions() {
        let c = context();
        let ok = parse_locate(
            r#"{"subtask_index":1,"decision":"target","object_id":2,"reason":"food"}"#,
            &c,
            &[],
        )
        .unwrap();
        assert_eq!(ok.subtask_index, 1);
        match ok.decision {
            LocateDecision::Target(t) => {
                assert_eq!(t.object_class, "Apple");
                assert_eq!(t.position, [3.0, 1.0]);
            }
            other => panic!("{other:?}"),
        }
        // Done subtask, unknown object, excluded object.
        assert!(
            parse_locate(
                r#"{"subtask_index":0,"decision":"target","object_id":1}"#,
                &c,
                &[]
            )
            .is_err()
        );
        assert!(
            parse_locate(
                r#"{"subtask_index":1,"decision":"target","object_id":9}"#,
                &c,
                &[]
            )
            .unwrap_err()
            .contains("not in the object memory")
        );
        let ex = Exclusion {
            object_class: "Apple".into(),
            object_id: Some(2),
            position: Some([3.0, 1.0]),
            radius_m: 0.5,
            failures: 2,
        };
        assert!(
            parse_locate(
                r#"{"subtask_index":1,"decision":"target","object_id":2}"#,
                &c,
                std::slice::from_ref(&ex)
            )
            .unwrap_err()
            .contains("excluded")
        );
        // By class: the excluded apple is skipped.
        let by_class = parse_locate(
            r#"{"subtask_index":1,"decision":"target","object_class":"apple","x":3,"z":1}"#,
            &c,
            &[ex],
        )
        .unwrap();
        assert!(matches!(
            by_class.decision,
            LocateDecision::Target(LocateTarget {
                object_id: Some(3),
                ..
            })
        ));
        let explore = parse_locate(
            r#"{"subtask_index":1,"decision":"explore","yaw_deg":-90}"#,
            &c,
            &[],
        )
        .unwrap();
        match explore.decision {
            LocateDecision::Explore(e) => {
                assert_eq!(e.yaw_deg, 270.0);
                let p = e.position.unwrap();
                assert!((p[0] + 2.0).abs() < 1e-9 && p[1].abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
        assert!(parse_locate(r#"{"subtask_index":1,"decision":"fly"}"#, &c, &[]).is_err());
    }

    #[test]
    fn status_answers_keep_done_subtasks_done() {
        let c = context();
        let j = parse_status(
            r#"{"completed_subtask":1,"reason":"apple in view","status":[false,true]}"#,
            &c,
        )
        .unwrap();
        assert_eq!(j.completed_subtask, Some(1));
        assert_eq!(j.status, vec![true, true]);
        let none = parse_status(
            r#"{"completed_subtask":null,"reason":"nothing","status":[true,false]}"#,
            &c,
        )
        .unwrap();
        assert_eq!(none.completed_subtask, None);
        let implied = parse_status(r#"{"status":[true,true]}"#, &c).unwrap();
        assert_eq!(implied.completed_subtask, Some(1));
        assert!(parse_status(r#"{"completed_subtask":1,"status":[true]}"#, &c).is_err());
        assert!(
            parse_status(r#"{"completed_subtask":0,"status":[true,false]}"#, &c)
                .unwrap_err()
                .contains("already done")
        );
        assert!(parse_status(r#"{"completed_subtask":1,"status":[true,false]}"#, &c).is_err());
    }
}
