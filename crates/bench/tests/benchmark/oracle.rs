//! The reference agents through the evaluator: the oracle scores SR = ISR = 100% in exactly
//! its planned number of steps; the random agent is reproducible.

use std::sync::Arc;

use tpmddn_bench::agents::{OracleAgent, RandomAgent};
use tpmddn_bench::episode::{Episode, Split};
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_bench::generate::{SPLIT_NAMES, split_path};
use tpmddn_bench::record::StopReason;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

fn evaluator(engine: &Arc<SimulatorEngine>) -> Evaluator {
    Evaluator::new(engine.clone(), engine.clone(), EvalSettings::default()).unwrap()
}

async fn oracle_is_perfect(episodes: &[Episode]) {
    let engine = Arc::new(SimulatorEngine::default());
    let eval = evaluator(&engine);
    let mut oracle = OracleAgent::new(engine.clone());
    let report = eval.run(&mut oracle, episodes, 0, &mut |_| {}).await;
    for r in &report.records {
        let ep = episodes
            .iter()
            .find(|e| e.episode_id == r.episode_id)
            .unwrap();
        assert_eq!(r.error, None, "{}", r.episode_id);
        assert!(r.success, "{} failed: {r:?}", r.episode_id);
        assert_eq!(r.stop_reason, StopReason::AllDone);
        assert_eq!(r.steps, ep.oracle_steps, "{}", r.episode_id);
        assert!(r.ispl > 0.0 && r.ispl <= 1.0);
    }
    assert_eq!(report.metrics.episodes as usize, episodes.len());
    assert_eq!(report.metrics.sr, 1.0);
    assert_eq!(report.metrics.isr, 1.0);
    assert_eq!(engine.session_count(), 0, "sessions are closed");
}

#[tokio::test]
async fn the_oracle_completes_every_mini_episode() {
    for split in crate::common::mini_splits() {
        oracle_is_perfect(&split.episodes).await;
    }
}

/// Every episode of every committed split.
#[tokio::test]
async fn the_oracle_completes_every_committed_episode() {
    let dir = crate::common::committed_dir();
    if !split_path(&dir, "test").exists() {
        eprintln!("data/tpmddn-v1 is absent; skipping");
        return;
    }
    for name in SPLIT_NAMES {
        let split = Split::load(
            &split_path(&dir, name),
            Catalogue::embedded().object_types(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        oracle_is_perfect(&split.episodes).await;
    }
}
#[tokio::test]
async fn the_random_agent_is_seeded_and_respects_the_budget() {
    let split = crate::common::mini_splits().remove(2);
    let engine = Arc::new(SimulatorEngine::default());
    let eval = evaluator(&engine);
    let a = eval
        .run(&mut RandomAgent::new(7), &split.episodes, 0, &mut |_| {})
        .await;
    let b = eval
        .run(&mut RandomAgent::new(7), &split.episodes, 0, &mut |_| {})
        .await;
    let c = eval
        .run(&mut RandomAgent::new(8), &split.episodes, 0, &mut |_| {})
        .await;
    let actions = |r: &tpmddn_bench::EvalReport| {
        r.records
            .iter()
            .map(|x| x.actions.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(actions(&a), actions(&b));
    assert_ne!(actions(&a), actions(&c));
    for r in &a.records {
        assert!(r.error.is_none());
        assert!(r.steps <= 50 && r.steps == r.actions.len() as u32);
        assert!(r.success || r.steps == 50);
    }
}

#[tokio::test]
async fn a_dataset_that_does_not_match_the_house_is_an_error_record() {
    let mut split = crate::common::mini_splits().remove(2);
    let ep = &mut split.episodes[0];
    ep.subtasks[0].objects[0].id += 1000;
    let engine = Arc::new(SimulatorEngine::default());
    let eval = evaluator(&engine);
    let report = eval
        .run(
            &mut OracleAgent::new(engine.clone()),
            &split.episodes[..1],
            0,
            &mut |_| {},
        )
        .await;
    assert_eq!(report.metrics.errors, 1);
    let err = report.records[0].error.as_deref().unwrap();
    assert!(err.contains("does not match this simulator"), "{err}");
    assert_eq!(engine.session_count(), 0);
}

#[tokio::test]
async fn a_replayed_oracle_trajectory_scores_the_same_and_a_short_one_gives_up() {
    use std::collections::BTreeMap;
    use tpmddn_bench::agents::{Decision, ReplayAgent};
    let split = crate::common::mini_splits().remove(2);
    let engine = Arc::new(SimulatorEngine::default());
    let eval = evaluator(&engine);
    let oracle = eval
        .run(
            &mut OracleAgent::new(engine.clone()),
            &split.episodes,
            0,
            &mut |_| {},
        )
        .await;
    let mut actions: BTreeMap<String, Vec<Decision>> = oracle
        .records
        .iter()
        .map(|r| {
            (
                r.episode_id.clone(),
                r.actions.iter().map(|a| Decision::act(*a)).collect(),
            )
        })
        .collect();
    let replay = eval
        .run(
            &mut ReplayAgent::new(actions.clone()),
            &split.episodes,
            0,
            &mut |_| {},
        )
        .await;
    assert_eq!(replay.metrics.sr, 1.0);
    for (a, b) in oracle.records.iter().zip(&replay.records) {
        assert_eq!(a.subtasks, b.subtasks);
        assert_eq!(a.steps, b.steps);
    }
    // Drop the final Done of the first episode: it stops short.
    let first = split.episodes[0].episode_id.clone();
    actions.get_mut(&first).unwrap().pop();
    let short = eval
        .run(
            &mut ReplayAgent::new(actions),
            &split.episodes[..1],
            0,
            &mut |_| {},
        )
        .await;
    assert_eq!(short.records[0].stop_reason, StopReason::GaveUp);
    assert!(!short.records[0].success);
}

#[test]
fn the_dataset_resolves_episodes_for_the_simulator() {
    use tpmddn_bench::Dataset;
    use tpmddn_core::ports::EpisodeResolver;
    use tpmddn_core::scene::SceneSource;
    let splits = crate::common::mini_splits();
    let ep = splits[2].episodes[1].clone();
    let d = Dataset::new(splits);
    let (source, pose) = d.resolve("test", &ep.episode_id).unwrap();
    assert_eq!(pose, ep.start_pose);
    assert!(matches!(source, SceneSource::Generated { seed, .. } if seed == ep.house.seed));
    let err = d.resolve("test", "nope").unwrap_err();
    assert_eq!(err.kind, tpmddn_core::ErrorKind::NotFound);
    assert_eq!(
        d.resolve("dev", "x").unwrap_err().kind,
        tpmddn_core::ErrorKind::NotFound
    );
}

#[tokio::test]
async fn a_simulator_with_the_dataset_opens_sessions_by_episode() {
    use tpmddn_bench::Dataset;
    use tpmddn_core::ports::Simulator;
    use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
    let splits = crate::common::mini_splits();
    let ep = splits[2].episodes[0].clone();
    let engine = SimulatorEngine::default().with_episodes(Arc::new(Dataset::new(splits)));
    let info = engine
        .create_session(SessionSpec {
            scene: SceneSource::Episode {
                split: "test".into(),
                episode_id: ep.episode_id.clone(),
            },
            agent: AgentConfig::default(),
            start_pose: None,
            start_seed: 0,
        })
        .await
        .unwrap();
    assert_eq!(info.house_id, ep.house.house_id);
    assert_eq!(info.pose, ep.start_pose);
}
