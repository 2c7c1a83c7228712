//! The embedded backend with the real all-MiniLM-L6-v2 model. Every test skips, saying so,
//! when the model files are not installed (`tpmddn models install`; CI installs them).

use std::collections::BTreeMap;
use std::sync::{Arc, OnceLock};

use nalgebra::Isometry3;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, EpisodeContext, LocateDecision, LocateLlm, LocateRequest, ReasonerSpec,
    StatusMllm, StatusRequest, Subtask,
};
use tpmddn_core::memory::{ObjectMemoryEntry, TargetFeedback, TargetMemoryEntry};
use tpmddn_core::{AgentPose, ErrorKind, Frame, Intrinsics};
use tpmddn_decision::embed::cosine;
use tpmddn_decision::{EmbeddedBackend, EmbeddedConfig, InMemoryCallLog, ModelFiles};

/// Writes a note on the real standard error (not captured by the test harness, so it shows
/// in CI logs): why a test is skipped, or a figure it records.
fn note(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// Says why a test is skipped.
fn skip_note(why: &str) {
    note(&format!("SKIPPED: {why}"));
}

fn backend() -> Option<&'static EmbeddedBackend> {
    static BACKEND: OnceLock<Option<EmbeddedBackend>> = OnceLock::new();
    BACKEND
        .get_or_init(|| {
            let config = EmbeddedConfig::default();
            if let Err(e) = ModelFiles::in_dir(&config.model_dir) {
                skip_note(&format!("the embedding model is not installed ({e})"));
                return None;
            }
            match EmbeddedBackend::load(config, Arc::new(InMemoryCallLog::default())) {
                Ok(b) => Some(b),
                Err(e) => panic!("the model is installed but does not load: {e}"),
            }
        })
        .as_ref()
}

macro_rules! model_or_skip {
    () => {
        match backend() {
            Some(b) => b,
            None => {
                skip_note(&format!("{}: model files absent", module_path!()));
                return;
            }
        }
    };
}

#[test]
fn embeddings_reproduce_sentence_transformers() {
    let b = model_or_skip!();
    let e = b
        .embedder()
        .embed(&[
            "The weather is lovely today.",
            "It's so sunny outside!",
            "He drove to the stadium.",
        ])
        .unwrap();
    assert_eq!(e[0].len(), 384);
    for v in &e {
        let norm: f32 = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "L2-normalised, got {norm}");
    }
    // sentence-transformers' published similarities for all-MiniLM-L6-v2.
    let s01 = cosine(&e[0], &e[1]);
    let s02 = cosine(&e[0], &e[2]);
    let s12 = cosine(&e[1], &e[2]);
    assert!((s01 - 0.6660).abs() < 2e-3, "{s01}");
    assert!((s02 - 0.1046).abs() < 2e-3, "{s02}");
    assert!((s12 - 0.1411).abs() < 2e-3, "{s12}");
}

#[test]
fn batching_and_padding_do_not_change_embeddings() {
    let b = model_or_skip!();
    let texts = [
        "A cup.",
        "Set up a cozy entertainment corner with seating and media devices for a movie night.",
        "tea",
    ];
    let batch = b.embedder().embed(&texts).unwrap();
    for (t, v) in texts.iter().zip(&batch) {
        let one = b.embedder().embed_one(t).unwrap();
        let c = cosine(&one, v);
        assert!(c > 0.9999, "{t}: {c}");
    }
    let same = b
        .embedder()
        .embed(&["I am thirsty", "I am thirsty"])
        .unwrap();
    assert!((cosine(&same[0], &same[1]) - 1.0).abs() < 1e-5);
}

fn top(b: &EmbeddedBackend, text: &str, k: usize) -> Vec<String> {
    b.rank_types(text)
        .unwrap()
        .iter()
        .take(k)
        .map(|t| t.object_type.clone())
        .collect()
}

#[test]
fn everyday_demands_rank_sensible_types_first() {
    let b = model_or_skip!();
    let cases: &[(&str, &[&str])] = &[
        (
            "I want to watch a movie tonight",
            &["Television", "RemoteControl", "Laptop"],
        ),
        (
            "I'm thirsty and need something to drink from",
            &["Cup", "Mug", "Bottle"],
        ),
        (
            "I am exhausted and want to lie down and sleep",
            &["Bed", "Pillow", "Sofa"],
        ),
        (
            "my leftovers are cold, I need to heat them up",
            &["Microwave", "Pot", "Pan", "Toaster"],
        ),
        (
            "I need to use the restroom urgently",
            &["Toilet", "ToiletPaper"],
        ),
        ("wake me up early tomorrow", &["AlarmClock", "CellPhone"]),
    ];
    for (demand, good) in cases {
        let t = top(b, demand, 3);
        assert!(
            t.iter().any(|x| good.contains(&x.as_str())),
            "{demand}: {t:?}"
        );
    }
}

#[tokio::test]
async fn break_llm_splits_clauses_and_names_candidates() {
    let b = model_or_skip!();
    let d = b
        .decompose(BreakRequest {
            episode_id: "e".into(),
            instruction: "First make a hot cup of coffee, then watch the evening news on a big screen, and finally get some sleep in a comfortable place".into(),
            reasoner: ReasonerSpec::default(),
        })
        .await
        .unwrap();
    assert_eq!(d.subtasks.len(), 3, "{:?}", d.subtasks);
    assert_eq!(d.status, vec![false; 3]);
    assert!(
        d.subtasks[1]
            .candidate_types
            .contains(&"Television".to_string()),
        "{:?}",
        d.subtasks[1]
    );
    assert!(
        d.subtasks[2]
            .candidate_types
            .iter()
            .any(|t| t == "Bed" || t == "Sofa"),
        "{:?}",
        d.subtasks[2]
    );
    assert_eq!(d.usage.backend, "embedded");
}

fn object(id: u64, class: &str, x: f64, z: f64) -> ObjectMemoryEntry {
    ObjectMemoryEntry {
        object_id: id,
        object_class: class.into(),
        center_xz: [x, z],
        bbox_xz: [x - 0.3, z - 0.3, x + 0.3, z + 0.3],
        center_y: 0.5,
        score: 1.0,
        observations: 1,
        first_seen_step: 0,
        last_seen_step: 0,
    }
}

fn context(subtasks: &[&str], objects: Vec<ObjectMemoryEntry>) -> EpisodeContext {
    EpisodeContext {
        instruction: subtasks.join(", then "),
        subtasks: subtasks
            .iter()
            .enumerate()
            .map(|(i, s)| Subtask::new(i as u32, *s))
            .collect(),
        status: vec![false; subtasks.len()],
        object_memory: objects,
        pose: Some(AgentPose::new(0.0, 0.0, 0.0)),
        ..EpisodeContext::default()
    }
}

fn request(c: EpisodeContext) -> LocateRequest {
    LocateRequest {
        episode_id: "e".into(),
        reasoner: ReasonerSpec::default(),
        context: Some(c),
        do_not_select: vec![],
    }
}

#[tokio::test]
async fn locate_picks_a_remembered_object_that_fits_and_avoids_loops() {
    let b = model_or_skip!();
    let objects = vec![
        object(1, "Fridge", 3.0, 0.0),
        object(2, "Toilet", -2.0, 4.0),
        object(3, "Sofa", 1.0, 2.0),
    ];
    let c = context(&["I need to use the restroom"], objects.clone());
    let a = b.locate(request(c.clone())).await.unwrap();
    match &a.decision {
        LocateDecision::Target(t) => {
            assert_eq!(t.object_class, "Toilet", "{}", a.reason);
            assert_eq!(t.position, [-2.0, 4.0]);
        }
        other => panic!("{other:?}"),
    }
    // Two consecutive failures on the toilet: it is not selected again.
    let mut looped = c.clone();
    for step in [5, 6] {
        looped.target_memory.push(TargetMemoryEntry {
            target_object: "Toilet".into(),
            object_id: Some(2),
            position_xz: [-2.0, 4.0],
            feedback: TargetFeedback::Obstructed,
            subtask_index: 0,
            step,
        });
    }
    let a = b.locate(request(looped)).await.unwrap();
    assert!(
        !matches!(&a.decision, LocateDecision::Target(t) if t.object_id == Some(2)),
        "{a:?}"
    );
}

#[tokio::test]
async fn a_subtask_whose_candidate_was_reached_comes_after_the_others() {
    let b = model_or_skip!();
    let mut c = context(
        &[
            "I need to use the toilet",
            "somewhere soft to put my feet up",
        ],
        vec![
            object(2, "Toilet", -2.0, 4.0),
            object(5, "Toilet", 1.0, 1.0),
            object(3, "Footstool", 2.0, 3.0),
        ],
    );
    c.subtasks[0].candidate_types = vec!["Toilet".into(), "Sink".into(), "Bathtub".into()];
    c.subtasks[1].candidate_types = vec!["Footstool".into(), "Sofa".into(), "ArmChair".into()];
    // Nothing reached yet: the toilet nearby fits its subtask best.
    let a = b.locate(request(c.clone())).await.unwrap();
    assert_eq!(a.subtask_index, 0, "{}", a.reason);
    assert!(
        matches!(&a.decision, LocateDecision::Target(t) if t.object_id == Some(5)),
        "{a:?}"
    );
    // Toilet #2 was reached for subtask 0 and StatusMLLM did not confirm it: subtask 1's
    // footstool comes first, though the other toilet fits subtask 0 better.
    let reached = TargetMemoryEntry {
        target_object: "Toilet".into(),
        object_id: Some(2),
        position_xz: [-2.0, 4.0],
        feedback: TargetFeedback::Success,
        subtask_index: 0,
        step: 9,
    };
    let mut deferred = c.clone();
    deferred.target_memory.push(reached.clone());
    let a = b.locate(request(deferred)).await.unwrap();
    assert_eq!(a.subtask_index, 1, "{}", a.reason);
    assert!(
        matches!(&a.decision, LocateDecision::Target(t) if t.object_class == "Footstool"),
        "{a:?}"
    );
    // With no footstool known, exploration is for subtask 1, not the deferred subtask 0...
    let mut exploring = c.clone();
    exploring.object_memory.retain(|o| o.object_id == 2);
    exploring.target_memory.push(reached.clone());
    let a = b.locate(request(exploring)).await.unwrap();
    assert!(matches!(a.decision, LocateDecision::Explore(_)), "{a:?}");
    assert_eq!(a.subtask_index, 1, "{}", a.reason);
    // ... and once subtask 1 is done, the deferred subtask's other toilet is chosen.
    let mut last = c;
    last.status[1] = true;
    last.target_memory.push(reached);
    let a = b.locate(request(last)).await.unwrap();
    assert_eq!(a.subtask_index, 0, "{}", a.reason);
    assert!(
        matches!(&a.decision, LocateDecision::Target(t) if t.object_id == Some(5)),
        "{a:?}"
    );
}

#[tokio::test]
async fn locate_explores_the_least_visited_direction_when_nothing_fits() {
    let b = model_or_skip!();
    // Only kitchen things seen, all towards +x (yaw 90); the agent faces +z.
    let mut c = context(
        &["I need to use the restroom"],
        vec![
            object(1, "Fridge", 3.0, 0.0),
            object(2, "Toaster", 3.0, 0.5),
        ],
    );
    c.target_memory.push(TargetMemoryEntry {
        target_object: "explore".into(),
        object_id: None,
        position_xz: [0.0, 2.0],
        feedback: TargetFeedback::Success,
        subtask_index: 0,
        step: 3,
    });
    let a = b.locate(request(c)).await.unwrap();
    match a.decision {
        LocateDecision::Explore(e) => {
            // Not ahead (+z, visited), not +x (objects seen): the nearest free sector to the
            // heading is 315 (or 45).
            assert!(
                e.yaw_deg == 315.0 || e.yaw_deg == 45.0,
                "{e:?} {}",
                a.reason
            );
            assert!(e.position.is_some());
        }
        other => panic!("{other:?}: {}", a.reason),
    }
}

/// A StatusMLLM request on `context` judging `frame`, with the default reasoner.
fn status_request(context: &EpisodeContext, frame: Frame) -> StatusRequest {
    StatusRequest {
        episode_id: "e".into(),
        reasoner: ReasonerSpec::default(),
        context: Some(context.clone()),
        frame,
        success_distance_m: None,
    }
}

fn frame_with(class: &str, depth: f32) -> Frame {
    let (w, h) = (30u32, 30u32);
    let n = (w * h) as usize;
    let mut instance = vec![1u32; n];
    let mut depth_m = vec![4.0f32; n];
    for row in 10..25usize {
        for col in 8..22usize {
            instance[row * w as usize + col] = 5;
            depth_m[row * w as usize + col] = depth;
        }
    }
    Frame {
        width: w,
        height: h,
        rgb: vec![90; n * 3],
        depth_m,
        instance,
        instance_types: BTreeMap::from([(1, "Wall".to_string()), (5, class.to_string())]),
        intrinsics: Intrinsics::from_hfov(w, h, 90.0),
        world_from_camera: Isometry3::identity(),
        agent_pose: AgentPose::new(0.0, 0.0, 0.0),
    }
}

#[tokio::test]
async fn status_completes_a_subtask_only_when_a_fitting_object_is_close() {
    let b = model_or_skip!();
    let c = context(
        &["make a hot cup of coffee", "sit down and watch a film"],
        vec![],
    );
    let judge = |class: &str, depth: f32| status_request(&c, frame_with(class, depth));
    let near = b.update_status(judge("Television", 1.0)).await.unwrap();
    assert_eq!(near.completed_subtask, Some(1), "{}", near.reason);
    assert_eq!(near.status, vec![false, true]);
    let far = b.update_status(judge("Television", 3.5)).await.unwrap();
    assert_eq!(far.completed_subtask, None, "{}", far.reason);
    let unrelated = b.update_status(judge("Plunger", 1.0)).await.unwrap();
    assert_eq!(unrelated.completed_subtask, None, "{}", unrelated.reason);
    assert_eq!(unrelated.status, vec![false, false]);
}

#[tokio::test]
async fn status_judges_within_the_request_s_success_distance() {
    let b = model_or_skip!();
    let c = context(&["sit down and watch a film"], vec![]);
    // A television 1.8 m away: beyond the default 1.5 m, within a run's ε_dis of 2 m.
    let mut request = status_request(&c, frame_with("Television", 1.8));
    let default = b.update_status(request.clone()).await.unwrap();
    assert_eq!(default.completed_subtask, None, "{}", default.reason);
    request.success_distance_m = Some(2.0);
    let wider = b.update_status(request.clone()).await.unwrap();
    assert_eq!(wider.completed_subtask, Some(0), "{}", wider.reason);
    assert!(wider.reason.contains("within 2.00 m"), "{}", wider.reason);
    for bad in [0.0, -1.0, f64::NAN, 25.0] {
        request.success_distance_m = Some(bad);
        let e = b.update_status(request.clone()).await.unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument, "{bad}: {e:?}");
        assert!(e.message.contains("success_distance_m"), "{}", e.message);
    }
}

#[tokio::test]
async fn status_completes_every_subtask_one_view_satisfies() {
    let b = model_or_skip!();
    let c = context(
        &["make a hot cup of coffee", "sit down and watch a film"],
        vec![],
    );
    // A television on the left half and a mug on the right, both 1 m away.
    let mut frame = frame_with("Television", 1.0);
    frame.instance_types.insert(6, "Mug".to_string());
    for row in 10..25usize {
        for col in 22..29usize {
            frame.instance[row * 30 + col] = 6;
            frame.depth_m[row * 30 + col] = 1.0;
        }
    }
    let both = b
        .update_status(status_request(&c, frame.clone()))
        .await
        .unwrap();
    assert_eq!(both.status, vec![true, true], "{}", both.reason);
    assert!(both.completed_subtask.is_some(), "{}", both.reason);
    // With the coffee already made, the same view completes only the film.
    let mut later = c.clone();
    later.status = vec![true, false];
    let film = b
        .update_status(status_request(&later, frame))
        .await
        .unwrap();
    assert_eq!(film.completed_subtask, Some(1), "{}", film.reason);
    assert_eq!(film.status, vec![true, true]);
}

/// A 300 × 300 frame with a `side`-pixel square of `class` at `depth` metres.
fn frame_with_small(class: &str, side: usize, depth: f32) -> Frame {
    let (w, h) = (300u32, 300u32);
    let n = (w * h) as usize;
    let mut f = frame_with(class, depth);
    f.width = w;
    f.height = h;
    f.rgb = vec![90; n * 3];
    f.instance = vec![1u32; n];
    f.depth_m = vec![4.0f32; n];
    for row in 200..200 + side {
        for col in 150..150 + side {
            f.instance[row * w as usize + col] = 5;
            f.depth_m[row * w as usize + col] = depth;
        }
    }
    f.intrinsics = Intrinsics::from_hfov(w, h, 90.0);
    f
}

#[tokio::test]
async fn status_confirms_a_subtask_only_with_its_best_fitting_type() {
    let b = model_or_skip!();
    let c = context(&["sit down and watch a film"], vec![]);
    let judge = |class: &str| status_request(&c, frame_with(class, 1.0));
    // BreakLLM lists a laptop among the film's candidates (second, after the television),
    // but only the best fit confirms the subtask: at a laptop the agent keeps looking.
    let laptop = b.update_status(judge("Laptop")).await.unwrap();
    assert_eq!(laptop.completed_subtask, None, "{}", laptop.reason);
    let tv = b.update_status(judge("Television")).await.unwrap();
    assert_eq!(tv.completed_subtask, Some(0), "{}", tv.reason);
}

#[tokio::test]
async fn status_sees_a_small_object_close_by_but_not_a_speck() {
    let b = model_or_skip!();
    let c = context(&["have a piece of fruit for a snack"], vec![]);
    let judge = |side: usize| status_request(&c, frame_with_small("Apple", side, 1.2));
    // An 8 cm apple 1.2 m away spans about 10 pixels: 64 pixels here.
    let apple = b.update_status(judge(8)).await.unwrap();
    assert_eq!(apple.completed_subtask, Some(0), "{}", apple.reason);
    // Four pixels are below the detection floor (0.0005 of the image, 45 pixels).
    let speck = b.update_status(judge(2)).await.unwrap();
    assert_eq!(speck.completed_subtask, None, "{}", speck.reason);
}

/// The repository's data directory.
fn data_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

/// The distinct sub-demands of a dataset split, with their ground truth (read here, by the
/// test, never by the backend).
fn split_demands(split: &str) -> Option<Vec<tpmddn_decision::eval::DemandCase>> {
    let text = std::fs::read_to_string(data_dir().join("tpmddn-v1").join(format!("{split}.jsonl")))
        .ok()?;
    let mut seen = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for line in text.lines().skip(1) {
        let v: serde_json::Value = serde_json::from_str(line).ok()?;
        for s in v["subtasks"].as_array()? {
            let id = s["demand_id"].as_str()?.to_string();
            if seen.insert(id) {
                out.push(tpmddn_decision::eval::DemandCase {
                    demand: s["text"].as_str()?.to_string(),
                    objects: s["object_types"]
                        .as_array()?
                        .iter()
                        .filter_map(|o| o.as_str().map(String::from))
                        .collect(),
                });
            }
        }
    }
    Some(out)
}

#[tokio::test]
async fn locate_on_the_test_split_sub_demands() {
    let b = model_or_skip!();
    let Some(cases) = split_demands("test") else {
        skip_note("data/tpmddn-v1/test.jsonl is absent (`tpmddn dataset generate`)");
        return;
    };
    let types: Vec<String> = b.index().types().to_vec();
    let s = tpmddn_decision::eval::eval_demands(b, &ReasonerSpec::default(), &types, &cases)
        .await
        .unwrap();
    // Recorded, not tuned: the backend never sees these labels.
    note(&format!(
        "embedded LocateLLM on the test split's {} sub-demands: top-1 {:.3}, recall@3 {:.3}",
        s.count, s.top1, s.recall_at_3
    ));
    assert!(s.count >= 50, "{}", s.count);
    // Chance is about 1/109 per guess; the backend must be far above it.
    assert!(s.top1 > 0.3, "top-1 {}", s.top1);
    assert!(s.recall_at_3 > 0.5, "recall@3 {}", s.recall_at_3);
}

#[test]
fn clause_parser_counts_subtasks_on_the_test_split() {
    let path = data_dir().join("tpmddn-v1").join("test.jsonl");
    let Ok(text) = std::fs::read_to_string(&path) else {
        skip_note(&format!("{} is absent", path.display()));
        return;
    };
    let (mut right, mut total) = (0usize, 0usize);
    for line in text.lines().skip(1) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let expected = v["subtasks"].as_array().unwrap().len();
        let got =
            tpmddn_decision::clauses::split_instruction(v["instruction"].as_str().unwrap()).len();
        total += 1;
        right += usize::from(got == expected);
    }
    let accuracy = right as f64 / total as f64;
    note(&format!(
        "clause parser on the test split: subtask count accuracy {accuracy:.3} over {total} instructions"
    ));
    assert!(accuracy > 0.8, "{accuracy}");
}
