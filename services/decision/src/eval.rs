//! Scoring a reasoner from outside, through its ports, on labelled files (the only code here
//! that reads labels; the backends never see them).
//!
//! * Demands: lines `{"demand": TEXT, "objects": [TYPES]}` (or the demand catalogue's
//!   `{"text": TEXT, "objects": [...], ...}`). Each demand is put to LocateLLM as the only
//!   subtask with an object memory holding one object of each of the 109 types, all at the
//!   same distance from the agent; its choice is the top-1 type, and two more calls excluding
//!   the earlier choices give the top 3. `top1` is the share of demands whose first choice is
//!   one of its objects, `recall_at_3` the share with one in the first three.
//! * Instructions: lines `{"instruction": TEXT, "subtasks": [{"text": ..., "objects": [...]}]}`.
//!   BreakLLM decomposes each; `subtask_count_accuracy` is the share with the right number of
//!   subtasks. Each labelled subtask is matched to the predicted subtask sharing most words with
//!   it, whose LocateLLM choice (as above) scores `top1` / `recall_at_3`.

use std::collections::BTreeSet;

use serde::Deserialize;
use serde_json::{Value, json};
use tpmddn_core::AgentPose;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, EpisodeContext, Exclusion, LocateDecision, LocateLlm, LocateRequest,
    ReasonerSpec, ReasonerUsage, Subtask,
};
use tpmddn_core::memory::ObjectMemoryEntry;
use tpmddn_core::{CoreError, ErrorKind};

/// One labelled demand.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DemandCase {
    /// The demand's text.
    pub demand: String,
    /// The object types that satisfy it.
    pub objects: Vec<String>,
}

/// One labelled instruction.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InstructionCase {
    /// The instruction.
    pub instruction: String,
    /// Its subtasks, in order.
    pub subtasks: Vec<DemandCase>,
}

#[derive(Deserialize)]
struct DemandLine {
    #[serde(default)]
    demand: Option<String>,
    #[serde(default)]
    text: Option<String>,
    objects: Vec<String>,
}

#[derive(Deserialize)]
struct InstructionLine {
    instruction: String,
    subtasks: Vec<DemandLine>,
}

fn bad_line(file: &str, line: usize, message: impl std::fmt::Display) -> CoreError {
    CoreError::invalid_argument(format!("{file}: line {line}: {message}"))
}

fn demand_of(d: DemandLine, file: &str, line: usize) -> Result<DemandCase, CoreError> {
    let demand = d
        .demand
        .or(d.text)
        .map(|t| t.trim().to_string())
        .filter(|t| !t.is_empty())
        .ok_or_else(|| bad_line(file, line, "needs a non-empty \"demand\" (or \"text\")"))?;
    if d.objects.is_empty() {
        return Err(bad_line(file, line, "\"objects\" is empty"));
    }
    Ok(DemandCase {
        demand,
        objects: d.objects,
    })
}

/// A dataset episode line's subtasks as labelled demands (`text` with `object_types`), or
/// `None` when `v` is not an episode.
fn episode_subtasks(
    v: &Value,
    file: &str,
    line: usize,
) -> Option<Result<Vec<DemandCase>, CoreError>> {
    let subtasks = v.get("subtasks")?.as_array()?;
    v.get("episode_id")?;
    Some(
        subtasks
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let demand = s["text"].as_str().map(str::trim).filter(|t| !t.is_empty());
                let objects: Vec<String> = s["object_types"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|o| o.as_str().map(String::from))
                            .collect()
                    })
                    .unwrap_or_default();
                match demand {
                    Some(d) if !objects.is_empty() => Ok(DemandCase {
                        demand: d.to_string(),
                        objects,
                    }),
                    _ => Err(bad_line(
                        file,
                        line,
                        format!("subtasks[{i}] needs \"text\" and a non-empty \"object_types\""),
                    )),
                }
            })
            .collect(),
    )
}

/// Whether `v` is a dataset file's header line.
fn is_header(v: &Value) -> bool {
    v.get("schema").is_some() && v.get("episode_id").is_none()
}

/// Parses a demands file (`file` names it in errors); blank lines are skipped. Besides demand
/// lines it reads a dataset split (`data/tpmddn-v1/<split>.jsonl`): its header is skipped and
/// its episodes' distinct sub-demands (`text` + `object_types`) are the demands.
pub fn parse_demands(text: &str, file: &str) -> Result<Vec<DemandCase>, CoreError> {
    let mut out: Vec<DemandCase> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: Value = serde_json::from_str(line).map_err(|e| bad_line(file, i + 1, e))?;
        if is_header(&v) {
            continue;
        }
        if let Some(cases) = episode_subtasks(&v, file, i + 1) {
            for c in cases? {
                if !out.iter().any(|o| o.demand == c.demand) {
                    out.push(c);
                }
            }
            continue;
        }
        let d: DemandLine = serde_json::from_value(v).map_err(|e| bad_line(file, i + 1, e))?;
        out.push(demand_of(d, file, i + 1)?);
    }
    Ok(out)
}

/// Parses an instructions file; blank lines are skipped. A dataset split is read too (header
/// skipped; each episode's `instruction` with its subtasks' `text` and `object_types`).
pub fn parse_instructions(text: &str, file: &str) -> Result<Vec<InstructionCase>, CoreError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: Value = serde_json::from_str(line).map_err(|e| bad_line(file, i + 1, e))?;
        if is_header(&v) {
            continue;
        }
        if let Some(cases) = episode_subtasks(&v, file, i + 1) {
            let instruction = v["instruction"]
                .as_str()
                .ok_or_else(|| bad_line(file, i + 1, "needs \"instruction\""))?;
            let subtasks = cases?;
            if subtasks.is_empty() {
                return Err(bad_line(file, i + 1, "\"subtasks\" is empty"));
            }
            out.push(InstructionCase {
                instruction: instruction.to_string(),
                subtasks,
            });
            continue;
        }
        let l: InstructionLine = serde_json::from_value(v).map_err(|e| bad_line(file, i + 1, e))?;
        if l.subtasks.is_empty() {
            return Err(bad_line(file, i + 1, "\"subtasks\" is empty"));
        }
        let subtasks = l
            .subtasks
            .into_iter()
            .map(|d| demand_of(d, file, i + 1))
            .collect::<Result<_, _>>()?;
        out.push(InstructionCase {
            instruction: l.instruction,
            subtasks,
        });
    }
    Ok(out)
}

/// The object memory used for scoring: one object of each type, ids from 1, on a circle of
/// radius 1 m around the origin (all at the same distance from the agent).
pub fn all_types_memory(types: &[String]) -> Vec<ObjectMemoryEntry> {
    let n = types.len().max(1) as f64;
    types
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let a = i as f64 / n * std::f64::consts::TAU;
            let c = [a.sin(), a.cos()];
            ObjectMemoryEntry {
                object_id: i as u64 + 1,
                object_class: t.clone(),
                center_xz: c,
                bbox_xz: [c[0] - 0.2, c[1] - 0.2, c[0] + 0.2, c[1] + 0.2],
                center_y: 0.5,
                score: 1.0,
                observations: 1,
                first_seen_step: 0,
                last_seen_step: 0,
            }
        })
        .collect()
}

/// LocateLLM's first `k` distinct type choices for `subtask` among `memory` (fewer when it
/// starts exploring), with the usage summed.
pub async fn top_k_types<L: LocateLlm + ?Sized>(
    locate: &L,
    reasoner: &ReasonerSpec,
    subtask: &Subtask,
    memory: &[ObjectMemoryEntry],
    k: usize,
) -> Result<(Vec<String>, ReasonerUsage), CoreError> {
    let mut chosen: Vec<String> = Vec::new();
    let mut usage = ReasonerUsage::default();
    let mut subtask = subtask.clone();
    subtask.index = 0;
    while chosen.len() < k {
        let exclusions: Vec<Exclusion> = chosen
            .iter()
            .map(|t| Exclusion {
                object_class: t.clone(),
                object_id: None,
                position: None,
                radius_m: 0.0,
                failures: 0,
            })
            .collect();
        let answer = locate
            .locate(LocateRequest {
                episode_id: String::new(),
                reasoner: reasoner.clone(),
                context: Some(EpisodeContext {
                    instruction: subtask.text.clone(),
                    subtasks: vec![subtask.clone()],
                    status: vec![false],
                    object_memory: memory.to_vec(),
                    pose: Some(AgentPose::new(0.0, 0.0, 0.0)),
                    ..EpisodeContext::default()
                }),
                do_not_select: exclusions,
            })
            .await?;
        usage.add(&answer.usage);
        match answer.decision {
            LocateDecision::Target(t) if !chosen.contains(&t.object_class) => {
                chosen.push(t.object_class)
            }
            _ => break,
        }
    }
    Ok((chosen, usage))
}

/// Scores of a demand evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct DemandScores {
    /// Demands scored.
    pub count: usize,
    /// Share whose first choice satisfies it, in [0, 1].
    pub top1: f64,
    /// Share with a satisfying type among the first three, in [0, 1].
    pub recall_at_3: f64,
    /// What the reasoner calls cost.
    pub usage: ReasonerUsage,
    /// Per demand: text, expected objects, the top-3 chosen, hit@1, hit@3.
    pub cases: Vec<Value>,
}

fn hits(chosen: &[String], gold: &[String]) -> (bool, bool) {
    let gold: BTreeSet<String> = gold.iter().map(|g| g.to_ascii_lowercase()).collect();
    let is = |t: &String| gold.contains(&t.to_ascii_lowercase());
    (
        chosen.first().is_some_and(is),
        chosen.iter().take(3).any(is),
    )
}

fn share(n: usize, of: usize) -> f64 {
    if of == 0 { 0.0 } else { n as f64 / of as f64 }
}

/// Scores LocateLLM on `cases` (see the module docs).
pub async fn eval_demands<L: LocateLlm + ?Sized>(
    locate: &L,
    reasoner: &ReasonerSpec,
    types: &[String],
    cases: &[DemandCase],
) -> Result<DemandScores, CoreError> {
    let memory = all_types_memory(types);
    let mut usage = ReasonerUsage::default();
    let (mut h1, mut h3) = (0, 0);
    let mut out = Vec::with_capacity(cases.len());
    for case in cases {
        let (chosen, u) = top_k_types(
            locate,
            reasoner,
            &Subtask::new(0, case.demand.clone()),
            &memory,
            3,
        )
        .await?;
        usage.add(&u);
        let (a, b) = hits(&chosen, &case.objects);
        h1 += usize::from(a);
        h3 += usize::from(b);
        out.push(json!({"demand": case.demand, "objects": case.objects, "chosen": chosen, "hit1": a, "hit3": b}));
    }
    Ok(DemandScores {
        count: cases.len(),
        top1: share(h1, cases.len()),
        recall_at_3: share(h3, cases.len()),
        usage,
        cases: out,
    })
}

/// Scores of an instruction evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct InstructionScores {
    /// Instructions scored.
    pub count: usize,
    /// Share decomposed into the right number of subtasks, in [0, 1].
    pub subtask_count_accuracy: f64,
    /// Labelled subtasks scored.
    pub subtasks: usize,
    /// Share of labelled subtasks whose matched subtask's first choice satisfies it.
    pub top1: f64,
    /// Share with a satisfying type among the first three.
    pub recall_at_3: f64,
    /// What the reasoner calls cost.
    pub usage: ReasonerUsage,
    /// Per instruction: expected and predicted subtask counts, the predicted subtasks.
    pub cases: Vec<Value>,
}

fn words(s: &str) -> BTreeSet<String> {
    s.split(|c: char| !c.is_alphanumeric())
        .filter(|w| w.len() > 2)
        .map(str::to_lowercase)
        .collect()
}

/// The index of the predicted subtask sharing most words with `text` (Jaccard).
fn best_match(text: &str, predicted: &[Subtask]) -> Option<usize> {
    let w = words(text);
    predicted
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let pw = words(&p.text);
            let inter = w.intersection(&pw).count() as f64;
            let union = w.union(&pw).count().max(1) as f64;
            (i, inter / union)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|(i, _)| i)
}

/// Scores BreakLLM and LocateLLM on `cases` (see the module docs).
pub async fn eval_instructions<R: BreakLlm + LocateLlm + ?Sized>(
    reasoner_impl: &R,
    reasoner: &ReasonerSpec,
    types: &[String],
    cases: &[InstructionCase],
) -> Result<InstructionScores, CoreError> {
    let memory = all_types_memory(types);
    let mut usage = ReasonerUsage::default();
    let (mut right_count, mut total, mut h1, mut h3) = (0, 0, 0, 0);
    let mut out = Vec::with_capacity(cases.len());
    for case in cases {
        let decomposition = match reasoner_impl
            .decompose(BreakRequest {
                episode_id: String::new(),
                instruction: case.instruction.clone(),
                reasoner: reasoner.clone(),
            })
            .await
        {
            Ok(d) => d,
            Err(e) if e.kind == ErrorKind::InvalidArgument => Default::default(),
            Err(e) => return Err(e),
        };
        usage.add(&decomposition.usage);
        let predicted = decomposition.subtasks;
        right_count += usize::from(predicted.len() == case.subtasks.len());
        let mut per = Vec::new();
        for gold in &case.subtasks {
            total += 1;
            let Some(i) = best_match(&gold.demand, &predicted) else {
                per.push(json!({"text": gold.demand, "matched": null, "chosen": []}));
                continue;
            };
            let (chosen, u) =
                top_k_types(reasoner_impl, reasoner, &predicted[i], &memory, 3).await?;
            usage.add(&u);
            let (a, b) = hits(&chosen, &gold.objects);
            h1 += usize::from(a);
            h3 += usize::from(b);
            per.push(json!({"text": gold.demand, "matched": predicted[i].text, "chosen": chosen, "hit1": a, "hit3": b}));
        }
        out.push(json!({
            "instruction": case.instruction,
            "expected_subtasks": case.subtasks.len(),
            "predicted_subtasks": predicted.iter().map(|s| &s.text).collect::<Vec<_>>(),
            "subtasks": per,
        }));
    }
    Ok(InstructionScores {
        count: cases.len(),
        subtask_count_accuracy: share(right_count, cases.len()),
        subtasks: total,
        top1: share(h1, total),
        recall_at_3: share(h3, total),
        usage,
        cases: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_demand_forms_parse() {
        let text = "{\"demand\":\"I am thirsty\",\"objects\":[\"Cup\"]}\n\n{\"id\":\"d1\",\"category\":\"x\",\"text\":\"watch a film\",\"objects\":[\"Television\"],\"requirement\":\"r\",\"preference\":\"p\"}\n";
        let d = parse_demands(text, "f").unwrap();
        assert_eq!(d.len(), 2);
        assert_eq!(d[1].demand, "watch a film");
        assert!(
            parse_demands("{\"objects\":[\"Cup\"]}", "f")
                .unwrap_err()
                .message
                .contains("line 1")
        );
        assert!(parse_demands("{\"demand\":\"x\",\"objects\":[]}", "f").is_err());
        let i = parse_instructions(
            "{\"instruction\":\"a, then b\",\"subtasks\":[{\"text\":\"a\",\"objects\":[\"Cup\"]},{\"text\":\"b\",\"objects\":[\"Bed\"]}]}",
            "f",
        )
        .unwrap();
        assert_eq!(i[0].subtasks.len(), 2);
    }

    #[test]
    fn dataset_splits_parse_as_demands_and_instructions() {
        let split = concat!(
            "{\"schema\":\"tpmddn-episodes\",\"split\":\"test\"}\n",
            "{\"episode_id\":\"t-1\",\"instruction\":\"Wash up; then rest.\",\"subtasks\":[",
            "{\"text\":\"wash up\",\"demand_id\":\"a\",\"object_types\":[\"Sink\"],\"objects\":[{\"id\":3}]},",
            "{\"text\":\"rest\",\"demand_id\":\"b\",\"object_types\":[\"Bed\",\"Sofa\"],\"objects\":[]}]}\n",
            "{\"episode_id\":\"t-2\",\"instruction\":\"Rest.\",\"subtasks\":[",
            "{\"text\":\"rest\",\"demand_id\":\"b\",\"object_types\":[\"Bed\",\"Sofa\"],\"objects\":[]}]}\n",
        );
        let d = parse_demands(split, "f").unwrap();
        assert_eq!(d.len(), 2, "distinct sub-demands");
        assert_eq!(d[1].objects, vec!["Bed", "Sofa"]);
        let i = parse_instructions(split, "f").unwrap();
        assert_eq!(i.len(), 2);
        assert_eq!(i[0].subtasks[0].objects, vec!["Sink"]);
    }

    #[test]
    fn matching_and_hits() {
        let p = vec![
            Subtask::new(0, "make some coffee"),
            Subtask::new(1, "read a good book"),
        ];
        assert_eq!(best_match("read a book tonight", &p), Some(1));
        assert_eq!(best_match("x", &[]), None);
        let (a, b) = hits(&["Mug".into(), "Cup".into()], &["cup".into()]);
        assert!(!a && b);
        let m = all_types_memory(&["A".into(), "B".into()]);
        assert_eq!(m[1].object_id, 2);
        assert!(
            ((m[1].center_xz[0].powi(2) + m[1].center_xz[1].powi(2)).sqrt() - 1.0).abs() < 1e-9
        );
    }
}
