//! The bounds of every field the episodes API takes, checked before anything is resolved,
//! stored or run: a field past its bound is `InvalidArgument` (gRPC INVALID_ARGUMENT, HTTP 400)
//! with a message that starts with the field's path (`dataset.episode_ids[3]: at most 128
//! bytes, got 300`).
//!
//! The shared bounds are [`tpmddn_core::limits`]'s; the ones specific to this API are here.
//! `episodes.proto` and `openapi.json` state each of them, so the documents say what the
//! server enforces. Text lengths are bytes of UTF-8; list bounds count items.

use tpmddn_core::CoreError;
use tpmddn_core::limits::{
    MAX_EPISODE_IDS, MAX_HOUSE_JSON_BYTES, MAX_ID_BYTES, MAX_LABEL_BYTES, MAX_PAGE_SIZE,
    MAX_REPEATS, MAX_STEPS, MAX_TEXT_BYTES, check_at_most, check_items, check_len, check_strings,
};

use super::model::{CustomEpisodeBody, SceneSourceBody, SubmitRun};

/// Most subtask goals of one custom episode (the dataset's instructions have 2 to 5 subtasks).
pub const MAX_GOALS: usize = 32;

/// Most object types of one subtask goal (the catalogue has 109 AI2-THOR types; a demand is
/// met by a handful).
pub const MAX_GOAL_OBJECT_TYPES: usize = 64;

/// Most episode runs (episodes × repeats) of one run: ten times the largest split (2,000
/// episodes). Bounds a run's stored results, its metrics and `GetRun` with episodes.
pub const MAX_EPISODE_RUNS: u64 = 20_000;

/// Largest `max_side_px` of a top-down picture, pixels (0 asks for the default, 800).
pub const MAX_TOP_DOWN_PX: u32 = 4096;

/// Largest reasoner sampling temperature (the OpenAI-compatible range is 0 to 2).
pub const MAX_TEMPERATURE: f64 = 2.0;

/// Most rooms of a generated house (core's bound, which the generator enforces).
pub use tpmddn_core::scene::MAX_GENERATED_ROOMS;

/// Checks a run id, episode id or page token named `field`: at most [`MAX_ID_BYTES`] bytes
/// (so a longer one is refused before any database query).
pub fn check_id(field: &str, value: &str) -> Result<(), CoreError> {
    check_len(field, value, MAX_ID_BYTES)
}

/// Checks a listing's page size: at most [`MAX_PAGE_SIZE`] (a larger one is refused, not
/// clamped, so a caller learns the bound); 0 asks for the default.
pub fn check_page_size(page_size: u32) -> Result<(), CoreError> {
    check_at_most("page_size", page_size.into(), MAX_PAGE_SIZE.into())
}

/// Checks a top-down picture's `max_side_px`: at most [`MAX_TOP_DOWN_PX`].
pub fn check_top_down_px(max_side_px: u32) -> Result<(), CoreError> {
    check_at_most("max_side_px", max_side_px.into(), MAX_TOP_DOWN_PX.into())
}

/// Checks how many episode runs a run resolved to (`episodes` episodes, `repeats` each): at
/// most [`MAX_EPISODE_RUNS`].
pub fn check_episode_runs(episodes: usize, repeats: u32) -> Result<u64, CoreError> {
    let total = (episodes as u64).saturating_mul(u64::from(repeats));
    if total > MAX_EPISODE_RUNS {
        return Err(CoreError::invalid_argument(format!(
            "repeats: {episodes} episodes × {repeats} repeats is {total} episode runs, at most \
             {MAX_EPISODE_RUNS}"
        )));
    }
    Ok(total)
}

fn check_scene(body: &SceneSourceBody) -> Result<(), CoreError> {
    if let Some(g) = &body.generated {
        if let Some(rooms) = g.rooms
            && !(1..=MAX_GENERATED_ROOMS).contains(&rooms)
        {
            return Err(CoreError::invalid_argument(format!(
                "custom.scene.generated.rooms: 1 to {MAX_GENERATED_ROOMS}, got {rooms}"
            )));
        }
        if let Some(split) = &g.asset_split {
            check_len("custom.scene.generated.asset_split", split, MAX_LABEL_BYTES)?;
        }
    }
    if let Some(h) = &body.house_json {
        check_len("custom.scene.house_json.name", &h.name, MAX_LABEL_BYTES)?;
        check_len(
            "custom.scene.house_json.json",
            &h.json,
            MAX_HOUSE_JSON_BYTES,
        )?;
    }
    if let Some(i) = &body.ithor {
        check_len("custom.scene.ithor.scene", &i.scene, MAX_LABEL_BYTES)?;
    }
    if let Some(e) = &body.episode {
        check_len("custom.scene.episode.split", &e.split, MAX_LABEL_BYTES)?;
        check_len(
            "custom.scene.episode.episode_id",
            &e.episode_id,
            MAX_ID_BYTES,
        )?;
    }
    Ok(())
}

fn check_custom(c: &CustomEpisodeBody) -> Result<(), CoreError> {
    check_len("custom.instruction", &c.instruction, MAX_TEXT_BYTES)?;
    if let Some(scene) = &c.scene {
        check_scene(scene)?;
    }
    check_items("custom.goals", c.goals.len(), MAX_GOALS)?;
    for (i, g) in c.goals.iter().enumerate() {
        check_len(&format!("custom.goals[{i}].text"), &g.text, MAX_TEXT_BYTES)?;
        check_strings(
            &format!("custom.goals[{i}].object_types"),
            &g.object_types,
            MAX_GOAL_OBJECT_TYPES,
            MAX_LABEL_BYTES,
        )?;
    }
    Ok(())
}

/// Checks every field of `r` against its bound (lengths, counts, ranges that need nothing but
/// the request); which names are known and which settings are valid together is checked
/// after ([`SubmitRun::to_spec`], the executor's `resolve`).
pub fn check_submit(r: &SubmitRun) -> Result<(), CoreError> {
    if let Some(d) = &r.dataset {
        check_len("dataset.split", &d.split, MAX_LABEL_BYTES)?;
        check_strings(
            "dataset.episode_ids",
            &d.episode_ids,
            MAX_EPISODE_IDS,
            MAX_ID_BYTES,
        )?;
        check_at_most("dataset.limit", d.limit.into(), MAX_EPISODE_IDS as u64)?;
    }
    if let Some(c) = &r.custom {
        check_custom(c)?;
    }
    let a = &r.agent;
    check_len("agent.method", &a.method, MAX_LABEL_BYTES)?;
    check_len("agent.segmenter", &a.segmenter, MAX_LABEL_BYTES)?;
    check_len("agent.policy", &a.policy, MAX_LABEL_BYTES)?;
    if let Some(reasoner) = &a.reasoner {
        check_len("agent.reasoner.backend", &reasoner.backend, MAX_LABEL_BYTES)?;
        check_len("agent.reasoner.model", &reasoner.model, MAX_LABEL_BYTES)?;
        if let Some(t) = reasoner.temperature
            && !(t.is_finite() && (0.0..=MAX_TEMPERATURE).contains(&t))
        {
            return Err(CoreError::invalid_argument(format!(
                "agent.reasoner.temperature: 0 to {MAX_TEMPERATURE}, got {t}"
            )));
        }
    }
    if let Some(n) = a.n_tolerance {
        check_at_most("agent.n_tolerance", n.into(), MAX_STEPS.into())?;
    }
    if let Some(steps) = r.max_steps {
        check_at_most("max_steps", steps.into(), MAX_STEPS.into())?;
    }
    check_at_most("repeats", r.repeats.into(), MAX_REPEATS.into())?;
    check_len("label", &r.label, MAX_LABEL_BYTES)?;
    check_len("request_id", &r.request_id, MAX_ID_BYTES)?;
    Ok(())
}

/// `ids` without repeats, each kept at its first occurrence (the order of first occurrences is
/// the run order).
pub fn dedup_keeping_first(ids: &[String]) -> Vec<String> {
    let mut seen = std::collections::HashSet::with_capacity(ids.len());
    ids.iter()
        .filter(|id| seen.insert(id.as_str()))
        .cloned()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::model::{
        AgentSpecBody, DatasetSelection, GeneratedScene, HouseJson, ReasonerBody, SubtaskGoal,
    };

    fn dataset_run() -> SubmitRun {
        SubmitRun {
            dataset: Some(DatasetSelection {
                split: "test".into(),
                ..Default::default()
            }),
            agent: AgentSpecBody {
                method: "random".into(),
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// A change to a request, and the start of the message it gets.
    type Case<T> = (&'static str, Box<dyn Fn(&mut T)>);

    fn refused(r: &SubmitRun) -> String {
        let e = check_submit(r).expect_err("the request is out of bounds");
        assert_eq!(e.kind, tpmddn_core::ErrorKind::InvalidArgument);
        e.message
    }

    #[test]
    fn every_field_past_its_bound_is_refused_naming_it() {
        assert!(check_submit(&dataset_run()).is_ok());
        let cases: Vec<Case<SubmitRun>> = vec![
            (
                "repeats: at most 100, got 4294967295",
                Box::new(|r| r.repeats = u32::MAX),
            ),
            (
                "label: at most 256 bytes",
                Box::new(|r| r.label = "l".repeat(257)),
            ),
            (
                "request_id: at most 128 bytes",
                Box::new(|r| r.request_id = "k".repeat(129)),
            ),
            (
                "max_steps: at most 10000",
                Box::new(|r| r.max_steps = Some(10_001)),
            ),
            (
                "agent.method: at most 256",
                Box::new(|r| r.agent.method = "m".repeat(257)),
            ),
            (
                "agent.segmenter: at most 256",
                Box::new(|r| r.agent.segmenter = "s".repeat(257)),
            ),
            (
                "agent.policy: at most 256",
                Box::new(|r| r.agent.policy = "p".repeat(257)),
            ),
            (
                "agent.n_tolerance: at most 10000",
                Box::new(|r| r.agent.n_tolerance = Some(u32::MAX)),
            ),
            (
                "agent.reasoner.backend: at most 256",
                Box::new(|r| {
                    r.agent.reasoner = Some(ReasonerBody {
                        backend: "b".repeat(257),
                        ..Default::default()
                    })
                }),
            ),
            (
                "agent.reasoner.model: at most 256",
                Box::new(|r| {
                    r.agent.reasoner = Some(ReasonerBody {
                        model: "m".repeat(257),
                        ..Default::default()
                    })
                }),
            ),
            (
                "agent.reasoner.temperature: 0 to 2, got NaN",
                Box::new(|r| {
                    r.agent.reasoner = Some(ReasonerBody {
                        temperature: Some(f64::NAN),
                        ..Default::default()
                    })
                }),
            ),
            (
                "dataset.split: at most 256",
                Box::new(|r| r.dataset.as_mut().unwrap().split = "s".repeat(257)),
            ),
            (
                "dataset.limit: at most 10000, got 10001",
                Box::new(|r| r.dataset.as_mut().unwrap().limit = 10_001),
            ),
            (
                "dataset.episode_ids: at most 10000 items, got 10001",
                Box::new(|r| r.dataset.as_mut().unwrap().episode_ids = vec!["e".into(); 10_001]),
            ),
            (
                "dataset.episode_ids[1]: at most 128 bytes, got 129",
                Box::new(|r| {
                    r.dataset.as_mut().unwrap().episode_ids = vec!["e".into(), "e".repeat(129)]
                }),
            ),
        ];
        for (want, change) in cases {
            let mut r = dataset_run();
            change(&mut r);
            let got = refused(&r);
            assert!(
                got.starts_with(want),
                "{got:?} does not start with {want:?}"
            );
        }
    }

    fn custom_run() -> SubmitRun {
        SubmitRun {
            dataset: None,
            custom: Some(CustomEpisodeBody {
                instruction: "find a seat".into(),
                scene: Some(SceneSourceBody {
                    generated: Some(GeneratedScene {
                        seed: 1,
                        rooms: Some(3),
                        asset_split: None,
                    }),
                    ..Default::default()
                }),
                goals: vec![SubtaskGoal {
                    text: "a seat".into(),
                    object_types: vec!["Sofa".into()],
                }],
                ..Default::default()
            }),
            ..dataset_run()
        }
    }

    #[test]
    fn every_custom_field_past_its_bound_is_refused_naming_it() {
        assert!(check_submit(&custom_run()).is_ok());
        let cases: Vec<Case<CustomEpisodeBody>> = vec![
            (
                "custom.instruction: at most 8192 bytes",
                Box::new(|c| c.instruction = "i".repeat(8193)),
            ),
            (
                "custom.goals: at most 32 items, got 33",
                Box::new(|c| c.goals = vec![c.goals[0].clone(); 33]),
            ),
            (
                "custom.goals[0].text: at most 8192",
                Box::new(|c| c.goals[0].text = "t".repeat(8193)),
            ),
            (
                "custom.goals[0].object_types: at most 64 items",
                Box::new(|c| c.goals[0].object_types = vec!["Sofa".into(); 65]),
            ),
            (
                "custom.goals[0].object_types[0]: at most 256 bytes",
                Box::new(|c| c.goals[0].object_types = vec!["S".repeat(257)]),
            ),
            (
                "custom.scene.generated.rooms: 1 to 10, got 4294967295",
                Box::new(|c| {
                    c.scene.as_mut().unwrap().generated.as_mut().unwrap().rooms = Some(u32::MAX)
                }),
            ),
            (
                "custom.scene.house_json.json: at most 8388608 bytes",
                Box::new(|c| {
                    c.scene = Some(SceneSourceBody {
                        house_json: Some(HouseJson {
                            name: String::new(),
                            json: " ".repeat(8 * 1024 * 1024 + 1),
                        }),
                        ..Default::default()
                    })
                }),
            ),
        ];
        for (want, change) in cases {
            let mut r = custom_run();
            change(r.custom.as_mut().unwrap());
            let got = refused(&r);
            assert!(
                got.starts_with(want),
                "{got:?} does not start with {want:?}"
            );
        }
    }

    #[test]
    fn duplicates_go_keeping_the_first_occurrence_in_order() {
        let ids: Vec<String> = ["b", "a", "b", "c", "a"].map(String::from).into();
        assert_eq!(dedup_keeping_first(&ids), ["b", "a", "c"]);
    }

    #[test]
    fn episode_runs_page_sizes_pictures_and_ids_are_bounded() {
        assert_eq!(check_episode_runs(200, 100).unwrap(), 20_000);
        let e = check_episode_runs(2_000, 11).unwrap_err();
        assert!(
            e.message.starts_with("repeats: 2000 episodes × 11 repeats"),
            "{}",
            e.message
        );
        assert!(check_page_size(1_000).is_ok());
        assert!(
            check_page_size(1_001)
                .unwrap_err()
                .message
                .starts_with("page_size:")
        );
        assert!(
            check_top_down_px(4_097)
                .unwrap_err()
                .message
                .starts_with("max_side_px:")
        );
        assert!(
            check_id("run_id", &"r".repeat(129))
                .unwrap_err()
                .message
                .starts_with("run_id:")
        );
    }
}
