//! AWMSystem enters the Arena by the door outside agents take (`tpmddn arena run`): it senses
//! only what the Arena sends, and the Arena scores it. Played so, it gives every episode the
//! same actions and record as `tpmddn bench --methods awm` run in process on the same episodes
//! and seed.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use tpmddn_app::arena::{ArenaSettings, arena};
use tpmddn_app::entrant::{arena_client, enter, entrant_agent};
use tpmddn_app::{LocalConfig, Port, local_services, open_bank, open_participants};
use tpmddn_bench::record::EpisodeRecord;
use tpmddn_core::arena::EvaluationStore;
use tpmddn_core::arena::{new_token, token_hash};
use tpmddn_core::memory::MemoryBank;
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::executor::{EpisodeSelection, RunSpec};
use tpmddn_orchestrator::runner::Executor;
use tpmddn_proto::v1 as pb;
use tpmddn_simulator::SimulatorEngine;

use crate::support::{model_dir, serve, sqlite_url, val_dataset};

/// Episodes compared.
const EPISODES: usize = 10;

async fn services(url: String, model_dir: PathBuf) -> tpmddn_orchestrator::agent::Services {
    local_services(&LocalConfig {
        database_url: url,
        model_dir,
        noise_seed: 0,
        type_oracle: None,
    })
    .await
    .expect("services start")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn awm_through_the_arena_plays_and_scores_as_awm_in_process() {
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    // The Arena over its own bank, with a participant.
    let arena_url = sqlite_url(&dir, "arena.db");
    let served = arena(ArenaSettings {
        database_url: arena_url.clone(),
        data: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/tpmddn-v1"),
        simulator: Port::Local(()),
        step_deadline: Duration::from_secs(60),
        resume_grace: Duration::from_secs(60),
    })
    .await
    .expect("the arena starts");
    let token = new_token().expect("a token");
    open_participants(&arena_url)
        .await
        .expect("participants")
        .add_participant("entrant", &token_hash(&token), 0)
        .await
        .expect("participant added");
    let address = serve(tonic::transport::Server::builder().add_routes(served.grpc.routes)).await;

    let ids: Vec<String> = (0..EPISODES).map(|i| format!("val-{i:04}")).collect();
    let spec = RunSpec {
        selection: EpisodeSelection::Dataset {
            split: "val".into(),
            episode_ids: ids.clone(),
            limit: 0,
        },
        ..RunSpec::split("val", Method::Awm)
    };

    // Through the Arena, the method's services over a bank of their own.
    let entrant_services = services(sqlite_url(&dir, "entrant.db"), model_dir.clone()).await;
    let entrant_bank: Arc<dyn MemoryBank> = entrant_services.bank.clone();
    // Two episodes at once, each played by an agent of its own.
    let agents = (0..2)
        .map(|_| entrant_agent(&spec, entrant_services.clone()).expect("an awm agent"))
        .collect();
    let mut client = arena_client(&address).await.expect("connects");
    let mut started = None;
    let played = enter(
        &mut client,
        &token,
        pb::StartEvaluationRequest {
            split: "val".into(),
            episode_ids: ids.clone(),
            agent_name: "awm".into(),
            ..Default::default()
        },
        agents,
        &mut |ev| started = Some(ev.evaluation_id.clone()),
        &mut |_| {},
    )
    .await
    .expect("the evaluation is played");
    let evaluation_id = started.expect("the evaluation started");
    assert_eq!(played.evaluation.state(), pb::EvaluationState::Done);
    assert_eq!(played.records.len(), EPISODES);
    let arena_bank = open_bank(&arena_url).await.expect("the arena's bank");
    let stored: Vec<EpisodeRecord> = arena_bank
        .evaluation_episodes(&evaluation_id)
        .await
        .expect("the evaluation's episodes are stored")
        .iter()
        .map(|e| serde_json::from_str(&e.record_json).expect("a stored record"))
        .collect();
    assert_eq!(stored.len(), EPISODES);
    // The entrant's bank holds its episodes under the Arena's prefix, as a run's would.
    assert!(
        !entrant_bank
            .objects(&format!("arena/awm/{}#0", ids[0]), &[])
            .await
            .expect("objects")
            .is_empty()
    );

    // In process, as `tpmddn bench --methods awm` runs it.
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(
        val_dataset(),
        engine.clone(),
        engine,
        services(sqlite_url(&dir, "bench.db"), model_dir).await,
        "bench/",
    );
    let mut found = 0;
    for id in &ids {
        let bench = executor
            .run_one(&spec, id, 0, None)
            .await
            .expect("runs")
            .run
            .record;
        assert!(bench.error.is_none(), "{id}: {:?}", bench.error);
        let through = played
            .records
            .iter()
            .find(|r| r.episode_id == *id)
            .expect("the Arena sent its record");
        let arena = stored
            .iter()
            .find(|e| e.episode_id == *id)
            .expect("stored episode");
        assert_eq!(arena.actions, bench.actions, "{id}: the actions");
        assert_eq!(arena.steps, bench.steps, "{id}");
        assert_eq!(arena.success, bench.success, "{id}");
        assert_eq!(arena.stop_reason, bench.stop_reason, "{id}");
        assert_eq!(arena.isr, bench.isr, "{id}");
        assert_eq!(arena.ispl, bench.ispl, "{id}");
        assert_eq!(arena.path_length_m, bench.path_length_m, "{id}");
        assert_eq!(arena.panoramas, bench.panoramas, "{id}");
        assert_eq!(
            arena.subtasks, bench.subtasks,
            "{id}: the subtasks' outcomes"
        );
        // What the Arena sent the agent at the end agrees with what it stored.
        assert_eq!(
            (through.steps, through.success),
            (arena.steps, arena.success)
        );
        found += bench.subtasks.iter().filter(|s| s.found).count();
    }
    assert!(found > 0, "the comparison covers found subtasks");
}
