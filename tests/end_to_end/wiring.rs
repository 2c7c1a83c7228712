//! AWMSystem through both wirings: every service in process, and every service as a real gRPC
//! server on 127.0.0.1:0 with the orchestrator talking to gRPC clients. The same episodes give
//! the same records both ways; the in-process run keeps its state in the memory bank.
//!
//! Needs the embedded reasoner's model files (`tpmddn models install`, which `.ci/run` runs);
//! without them the tests say so and skip, except under CI where that is a failure.

use std::path::PathBuf;
use std::sync::Arc;

use tpmddn_app::{LocalConfig, local_services};
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, LocateAnswer, LocateLlm, LocateRequest, Reasoner,
    StatusAnswer, StatusMllm, StatusRequest,
};
use tpmddn_core::memory::TargetMemoryEntry;
use tpmddn_core::runs::RunStore;
use tpmddn_core::{Action, CoreError, ErrorKind};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::agent::Services;
use tpmddn_orchestrator::api::RunManager;
use tpmddn_orchestrator::api::grpc::episodes_router;
use tpmddn_orchestrator::executor::{EpisodeSelection, RunExecutor, RunSpec, Tempo};
use tpmddn_orchestrator::runner::Executor;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::episodes_client::EpisodesClient;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

use crate::support::{model_dir, serve, served_simulator, spawn_stack, sqlite_url, val_dataset};

const EPISODES: usize = 4;

/// The local services over a fresh SQLite bank `memory.db` in `dir`.
async fn memory_db_services(dir: &tempfile::TempDir, model_dir: PathBuf) -> Services {
    local_services(&LocalConfig {
        database_url: sqlite_url(dir, "memory.db"),
        model_dir,
        noise_seed: 0,
        type_oracle: None,
    })
    .await
    .expect("services start")
}

fn spec(method: Method) -> RunSpec {
    let mut s = RunSpec::split("val", method);
    s.selection = EpisodeSelection::Dataset {
        split: "val".into(),
        episode_ids: Vec::new(),
        limit: EPISODES as u32,
    };
    s
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn awm_runs_in_process_with_its_state_in_the_memory_bank() {
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let services = memory_db_services(&dir, model_dir).await;
    let bank = services.bank.clone();
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(val_dataset(), engine.clone(), engine, services, "t/");
    let awm = spec(Method::Awm);
    let ids = executor.resolve(&awm).await.expect("resolves");
    assert_eq!(ids.len(), EPISODES);
    let mut awm_found = 0;
    let mut random_found = 0;
    for id in &ids {
        let out = executor.run_one(&awm, id, 0, None).await.expect("runs");
        let run = &out.run;
        let rec = &run.record;
        assert!(rec.error.is_none(), "{id}: {:?}", rec.error);
        assert!(rec.steps <= rec.max_steps);
        // The trajectory is complete and numbered, and agrees with the evaluator's actions.
        assert_eq!(run.steps.len() as u32, rec.steps, "{id}");
        for (i, s) in run.steps.iter().enumerate() {
            assert_eq!(s.step, i as u32 + 1);
            assert_eq!(s.action, rec.actions[i]);
            assert_ne!(s.tempo, Tempo::Unspecified);
        }
        // BreakLLM's subtasks, the target memory and the trajectory are in the memory bank.
        let key = format!("t/awm/{id}#0");
        let subtasks = bank.subtasks(&key).await.expect("subtasks stored");
        assert_eq!(subtasks.len(), run.subtasks.len());
        assert!(!subtasks.is_empty());
        // The bank keeps what the agent sensed (its start frame); the run shows the house's.
        let targets = bank.targets(&key).await.expect("targets stored");
        let start = [rec.start_pose.x, rec.start_pose.z];
        let in_house: Vec<_> = targets
            .iter()
            .map(|t| TargetMemoryEntry {
                position_xz: [t.position_xz[0] + start[0], t.position_xz[1] + start[1]],
                ..t.clone()
            })
            .collect();
        assert_eq!(in_house, run.targets);
        let steps = bank.trajectory(&key).await.expect("trajectory stored");
        assert_eq!(steps.len(), run.steps.len());
        assert!(!bank.objects(&key, &[]).await.expect("objects").is_empty());
        // Reasoner calls were made and logged.
        assert!(run.usage.calls >= 2);
        assert!(!bank.reasoner_calls(&key).await.expect("calls").is_empty());
        awm_found += rec.subtasks.iter().filter(|s| s.found).count();
        let random = executor
            .run_one(&spec(Method::Random), id, 0, None)
            .await
            .expect("random runs");
        random_found += random
            .run
            .record
            .subtasks
            .iter()
            .filter(|s| s.found)
            .count();
        assert_eq!(random.run.steps.len() as u32, random.run.record.steps);
    }
    assert!(
        awm_found >= 2 * random_found + 2,
        "AWMSystem found {awm_found} subtasks, random {random_found}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_runs_are_refused_before_anything_runs() {
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let services = memory_db_services(&dir, model_dir).await;
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(val_dataset(), engine.clone(), engine, services, "t/");
    let mut s = spec(Method::Awm);
    s.selection = EpisodeSelection::Dataset {
        split: "nope".into(),
        episode_ids: Vec::new(),
        limit: 0,
    };
    let e = executor.resolve(&s).await.expect_err("unknown split");
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("nope"));
    s.selection = EpisodeSelection::Dataset {
        split: "val".into(),
        episode_ids: vec!["val-9999".into()],
        limit: 0,
    };
    assert_eq!(
        executor
            .resolve(&s)
            .await
            .expect_err("unknown episode")
            .kind,
        ErrorKind::NotFound
    );
    let mut s = spec(Method::Awm);
    s.segmenter = "yolo".into();
    assert_eq!(
        executor.resolve(&s).await.expect_err("segmenter").kind,
        ErrorKind::InvalidArgument
    );
    let mut s = spec(Method::Awm);
    s.repeats = 0;
    assert_eq!(
        executor.resolve(&s).await.expect_err("repeats").kind,
        ErrorKind::InvalidArgument
    );
}

/// Every service as a gRPC server on port 0 over one SQLite memory bank; the orchestrator's
/// agents talk to gRPC clients. The records equal the in-process run's.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_wiring_gives_the_in_process_results() {
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let dataset = val_dataset();
    let houses = Arc::new(SimulatorEngine::default());

    // In process.
    let local = local_services(&LocalConfig {
        database_url: sqlite_url(&dir, "local.db"),
        model_dir: model_dir.clone(),
        noise_seed: 0,
        type_oracle: None,
    })
    .await
    .expect("services start");
    let in_process = Executor::new(dataset.clone(), houses.clone(), houses.clone(), local, "a/");

    // Over gRPC: the simulator, mapping, decision and planner servers, one shared bank file.
    let url = sqlite_url(&dir, "shared.db");
    let stack = spawn_stack(&url, model_dir).await;
    let over_grpc = Arc::new(Executor::new(
        dataset,
        stack.simulator,
        houses,
        stack.services,
        "b/",
    ));

    let mut in_process_awm = Vec::new();
    for method in [Method::Awm, Method::MoDdnLike] {
        let s = spec(method);
        for id in in_process.resolve(&s).await.expect("resolves") {
            let a = in_process
                .run_one(&s, &id, 0, None)
                .await
                .expect("in process");
            let b = over_grpc
                .run_one(&s, &id, 0, None)
                .await
                .expect("over gRPC");
            let (ra, rb) = (&a.run.record, &b.run.record);
            assert!(rb.error.is_none(), "{id}: {:?}", rb.error);
            assert_eq!(ra.actions, rb.actions, "{method} {id}: actions differ");
            assert_eq!(ra.subtasks, rb.subtasks, "{method} {id}");
            assert_eq!((ra.success, ra.isr, ra.ispl), (rb.success, rb.isr, rb.ispl));
            assert_eq!(a.run.steps, b.run.steps);
            assert_eq!(a.run.targets, b.run.targets);
            assert_eq!(a.run.usage.calls, b.run.usage.calls);
            if method == Method::Awm {
                in_process_awm.push(a.run);
            }
        }
    }

    // The same episodes submitted through the episodes API (gRPC), the orchestrator driving
    // the gRPC services: the same results.
    let store: Arc<dyn RunStore> = Arc::new(SqlMemoryBank::connect(&url).await.expect("bank"));
    let manager = RunManager::start(store, over_grpc).await.expect("manager");
    let api = serve(episodes_router(manager).await.expect("episodes router").0).await;
    let mut client = EpisodesClient::connect(api).await.expect("episodes client");
    let run = client
        .submit_run(pb::SubmitRunRequest {
            episodes: Some(pb::submit_run_request::Episodes::Dataset(
                pb::DatasetSelection {
                    split: "val".into(),
                    episode_ids: vec![],
                    limit: EPISODES as u32,
                },
            )),
            agent: Some(pb::AgentSpec {
                method: "awm".into(),
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .expect("submitted")
        .into_inner();
    let done = succeeded_run(&mut client, &run.run_id).await;
    assert_eq!(done.episodes.len(), EPISODES);
    for (wire, local) in done.episodes.iter().zip(&in_process_awm) {
        let l = &local.record;
        assert_eq!(wire.episode_id, l.episode_id);
        assert_eq!(
            (wire.success, wire.steps),
            (l.success, l.steps),
            "{}",
            l.episode_id
        );
        assert!((wire.isr - l.isr).abs() < 1e-12 && (wire.ispl - l.ispl).abs() < 1e-12);
        let trajectory = client
            .get_trajectory(pb::GetTrajectoryRequest {
                run_id: run.run_id.clone(),
                episode_id: l.episode_id.clone(),
                repeat: 0,
            })
            .await
            .expect("trajectory")
            .into_inner();
        let actions: Vec<i32> = trajectory.steps.iter().map(|s| s.action).collect();
        let expected: Vec<i32> = l
            .actions
            .iter()
            .map(|&a| pb::Action::from(a) as i32)
            .collect();
        assert_eq!(actions, expected, "{}", l.episode_id);
    }
}

/// A custom episode (an instruction and its goals in a generated house) runs and is scored;
/// malformed ones are refused before anything runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn custom_episodes_run_in_generated_houses() {
    use tpmddn_core::scene::SceneSource;
    use tpmddn_orchestrator::executor::{CustomEpisode, CustomGoal};
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let services = memory_db_services(&dir, model_dir).await;
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(val_dataset(), engine.clone(), engine, services, "c/");
    let custom = CustomEpisode {
        instruction: "First, sit down somewhere soft to read; then put my groceries in the cold."
            .into(),
        scene: SceneSource::Generated {
            seed: 11,
            rooms: Some(4),
            asset_split: Some("test".into()),
        },
        start_pose: None,
        start_seed: 3,
        goals: vec![
            CustomGoal {
                text: "sit down somewhere soft to read".into(),
                object_types: vec!["Sofa".into(), "ArmChair".into(), "Bed".into()],
            },
            CustomGoal {
                text: "put my groceries in the cold".into(),
                object_types: vec!["Fridge".into()],
            },
        ],
    };
    let mut s = spec(Method::Awm);
    s.selection = EpisodeSelection::Custom(custom.clone());
    assert_eq!(
        executor.resolve(&s).await.expect("resolves"),
        vec!["custom".to_string()]
    );
    let out = executor.run_one(&s, "custom", 0, None).await.expect("runs");
    let rec = &out.run.record;
    assert!(rec.error.is_none(), "{:?}", rec.error);
    assert_eq!(rec.subtasks.len(), 2);
    assert!(rec.steps >= 1 && rec.steps <= 50);
    assert_eq!(out.run.steps.len() as u32, rec.steps);
    // The same request twice: the same episode (the start is drawn from start_seed).
    let again = executor.run_one(&s, "custom", 0, None).await.expect("runs");
    assert_eq!(again.run.record.start_pose, rec.start_pose);

    let refused = |c: CustomEpisode| {
        let mut s = spec(Method::Awm);
        s.selection = EpisodeSelection::Custom(c);
        s
    };
    let mut no_goals = custom.clone();
    no_goals.goals.clear();
    let e = executor
        .resolve(&refused(no_goals))
        .await
        .expect_err("no goals");
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    let mut absent = custom.clone();
    absent.goals[1].object_types = vec!["Toaster".into(), "NoSuchType".into()];
    absent.goals[0].object_types = vec!["NoSuchType".into()];
    let e = executor
        .resolve(&refused(absent))
        .await
        .expect_err("absent types");
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("goals[0]"), "{}", e.message);
    // iTHOR rooms are houses too (see `custom_episodes_run_in_house_json_and_ithor_rooms`): a
    // kitchen has no seat, an unknown room is not found.
    let mut ithor = custom.clone();
    ithor.scene = SceneSource::Ithor {
        scene: "FloorPlan1".into(),
    };
    let e = executor
        .resolve(&refused(ithor))
        .await
        .expect_err("no seat");
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("goals[0]"), "{}", e.message);
    let mut ghost = custom;
    ghost.scene = SceneSource::Ithor {
        scene: "FloorPlan999".into(),
    };
    let e = executor
        .resolve(&refused(ghost))
        .await
        .expect_err("no room");
    assert_eq!(e.kind, ErrorKind::NotFound);
    assert!(e.message.contains("FloorPlan999"), "{}", e.message);
}

/// The name of the house JSON of [`small_house_json`]: the house id in records.
const HOUSE_NAME: &str = "small-house.json";

/// A small house in the AI2-THOR house JSON schema: the generator's 3-room house of seed 11
/// (a living room with a sofa, a kitchen with a fridge, a bedroom), serialized.
fn small_house_json() -> String {
    use tpmddn_simulator::catalogue::AssetSplit;
    use tpmddn_simulator::generator::{GeneratorConfig, generate_house};
    let config = GeneratorConfig {
        rooms: Some(3),
        asset_split: Some(AssetSplit::Test),
    };
    let house = generate_house(11, &config, Catalogue::embedded()).expect("the house generates");
    serde_json::to_string(&house).expect("the house serializes")
}

fn house_json_custom(json: String) -> tpmddn_orchestrator::executor::CustomEpisode {
    use tpmddn_core::scene::SceneSource;
    use tpmddn_orchestrator::executor::{CustomEpisode, CustomGoal};
    CustomEpisode {
        instruction: "First, sit down somewhere soft; then put my groceries in the cold.".into(),
        scene: SceneSource::HouseJson {
            name: HOUSE_NAME.into(),
            json,
        },
        start_pose: None,
        start_seed: 5,
        goals: vec![
            CustomGoal {
                text: "sit down somewhere soft".into(),
                object_types: vec!["Sofa".into(), "ArmChair".into()],
            },
            CustomGoal {
                text: "put my groceries in the cold".into(),
                object_types: vec!["Fridge".into()],
            },
        ],
    }
}

fn oracle_spec(custom: tpmddn_orchestrator::executor::CustomEpisode) -> RunSpec {
    let mut s = spec(Method::Oracle);
    s.selection = EpisodeSelection::Custom(custom);
    s.max_steps = Some(200);
    s
}

/// A custom episode in a house given as house JSON, and one in an iTHOR room, run and are
/// scored in process and over the gRPC simulator (the oracle finds every subtask: SR 100),
/// also when submitted through the episodes API; a dataset episode's house lends its start.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn custom_episodes_run_in_house_json_and_ithor_rooms() {
    use tpmddn_core::scene::SceneSource;
    use tpmddn_orchestrator::executor::CustomGoal;
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let services = memory_db_services(&dir, model_dir).await;
    let dataset = val_dataset();
    let houses = Arc::new(SimulatorEngine::default());
    let in_process = Executor::new(
        dataset.clone(),
        houses.clone(),
        houses.clone(),
        services.clone(),
        "j/",
    );
    let simulator = served_simulator().await;
    let over_grpc = Arc::new(Executor::new(
        dataset.clone(),
        simulator,
        houses.clone(),
        services,
        "k/",
    ));

    let json = small_house_json();
    let house_json = house_json_custom(json.clone());
    let mut ithor = house_json_custom(String::new());
    ithor.scene = SceneSource::Ithor {
        scene: "FloorPlan1".into(),
    };
    ithor.goals = vec![
        CustomGoal {
            text: "put my groceries in the cold".into(),
            object_types: vec!["Fridge".into()],
        },
        CustomGoal {
            text: "make me a hot breakfast drink".into(),
            object_types: vec!["CoffeeMachine".into(), "Kettle".into()],
        },
    ];
    for (custom, house_id, rooms) in [(&house_json, HOUSE_NAME, 3), (&ithor, "FloorPlan1", 1)] {
        let s = oracle_spec(custom.clone());
        let episode = in_process
            .custom_episode(custom, s.max_steps)
            .expect("the episode is made");
        assert_eq!(episode.house.house_id, house_id);
        assert_eq!(episode.house.rooms, rooms);
        assert_eq!(episode.house.scene_source(), custom.scene);
        let mut records = Vec::new();
        for executor in [&in_process, over_grpc.as_ref()] {
            assert_eq!(
                executor.resolve(&s).await.expect("resolves"),
                vec!["custom".to_string()]
            );
            let out = executor.run_one(&s, "custom", 0, None).await.expect("runs");
            let rec = out.run.record;
            assert!(rec.error.is_none(), "{house_id}: {:?}", rec.error);
            assert_eq!(rec.house_id, house_id);
            assert_eq!(rec.start_pose, episode.start_pose);
            assert_eq!(rec.subtasks.len(), 2);
            assert!(
                rec.success && rec.subtasks.iter().all(|t| t.found),
                "{house_id}: the oracle failed: {:?}",
                rec.subtasks
            );
            assert!((rec.isr - 1.0).abs() < 1e-12);
            assert!(rec.steps >= 3 && rec.steps <= 200, "{}", rec.steps);
            assert_eq!(out.run.steps.len() as u32, rec.steps);
            records.push(rec);
        }
        assert_eq!(records[0].actions, records[1].actions, "{house_id}");
        assert_eq!(records[0].subtasks, records[1].subtasks, "{house_id}");
    }

    // A dataset episode's house, its start pose unless one is given.
    let first = dataset.split("val").expect("val").episodes[0].clone();
    let mut borrowed = house_json_custom(String::new());
    borrowed.scene = SceneSource::Episode {
        split: "val".into(),
        episode_id: first.episode_id.clone(),
    };
    borrowed.goals = first
        .subtasks
        .iter()
        .map(|t| CustomGoal {
            text: t.text.clone(),
            object_types: t.object_types.clone(),
        })
        .collect();
    let episode = in_process
        .custom_episode(&borrowed, None)
        .expect("the episode is made");
    assert_eq!(episode.house, first.house);
    assert_eq!(episode.start_pose, first.start_pose);
    borrowed.scene = SceneSource::Episode {
        split: "val".into(),
        episode_id: "val-9999".into(),
    };
    let e = in_process
        .custom_episode(&borrowed, None)
        .expect_err("no such episode");
    assert_eq!(e.kind, ErrorKind::NotFound);

    // Through the episodes API (gRPC), the orchestrator on the gRPC simulator.
    let store: Arc<dyn RunStore> = Arc::new(
        SqlMemoryBank::connect(&sqlite_url(&dir, "runs.db"))
            .await
            .expect("bank"),
    );
    let manager = RunManager::start(store, over_grpc).await.expect("manager");
    let api = serve(episodes_router(manager).await.expect("episodes router").0).await;
    let mut client = EpisodesClient::connect(api).await.expect("episodes client");
    let run = client
        .submit_run(house_json_request(HOUSE_NAME, &json))
        .await
        .expect("submitted")
        .into_inner();
    let done = succeeded_run(&mut client, &run.run_id).await;
    assert_eq!(done.episodes.len(), 1);
    let wire = &done.episodes[0];
    assert_eq!(wire.house_id, HOUSE_NAME);
    assert!(wire.success, "{wire:?}");
    let metrics = done.metrics.expect("metrics");
    assert_eq!(metrics.episodes, 1);
    assert!((metrics.sr - 1.0).abs() < 1e-12, "SR {}", metrics.sr);
    assert_eq!((metrics.subtasks, metrics.subtasks_found), (2, 2));
}

#[allow(deprecated)] // ring without post-quantum key exchange is fine for plain-HTTP tests
fn http() -> reqwest::Client {
    let _ = rustls::crypto::ring::default_provider().install_default();
    reqwest::Client::new()
}

/// A SubmitRun of the oracle on one custom episode in the house JSON `json` named `name`.
fn house_json_request(name: &str, json: &str) -> pb::SubmitRunRequest {
    pb::SubmitRunRequest {
        episodes: Some(pb::submit_run_request::Episodes::Custom(
            pb::CustomEpisode {
                instruction: "First, sit down somewhere soft; then put my groceries in the cold."
                    .into(),
                scene: Some(pb::SceneSource {
                    source: Some(pb::scene_source::Source::HouseJson(pb::HouseJson {
                        name: name.into(),
                        json: json.into(),
                    })),
                }),
                start_pose: None,
                start_seed: 5,
                goals: vec![
                    pb::SubtaskGoal {
                        text: "sit down somewhere soft".into(),
                        object_types: vec!["Sofa".into(), "ArmChair".into()],
                    },
                    pb::SubtaskGoal {
                        text: "put my groceries in the cold".into(),
                        object_types: vec!["Fridge".into()],
                    },
                ],
            },
        )),
        agent: Some(pb::AgentSpec {
            method: "oracle".into(),
            ..Default::default()
        }),
        max_steps: Some(200),
        ..Default::default()
    }
}

/// Bad house JSON in a custom episode is INVALID_ARGUMENT over the episodes API (gRPC and
/// REST), its message naming what is wrong, and no run is made.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_house_json_is_refused_over_the_api() {
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let services = memory_db_services(&dir, model_dir).await;
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Arc::new(Executor::new(
        val_dataset(),
        engine.clone(),
        engine,
        services,
        "b/",
    ));
    let store: Arc<dyn RunStore> = Arc::new(
        SqlMemoryBank::connect(&sqlite_url(&dir, "runs.db"))
            .await
            .expect("bank"),
    );
    let manager = RunManager::start(store, executor).await.expect("manager");
    let api = serve(
        episodes_router(manager.clone())
            .await
            .expect("episodes router")
            .0,
    )
    .await;
    let mut client = EpisodesClient::connect(api).await.expect("episodes client");

    let good = small_house_json();
    let mut ghost: serde_json::Value = serde_json::from_str(&good).expect("house JSON");
    ghost["objects"][0]["assetId"] = "Ghost_42".into();
    let mut wrong_type: serde_json::Value = serde_json::from_str(&good).expect("house JSON");
    wrong_type["rooms"][0]["floorPolygon"] = "square".into();
    let (wrong_type, ghost) = (wrong_type.to_string(), ghost.to_string());
    // (house JSON, what the message must name)
    let cases: [(&str, &str); 5] = [
        ("{\"rooms\": [", "custom.scene.house_json"),
        ("", "custom.scene.house_json.json is empty"),
        ("[1, 2, 3]", HOUSE_NAME),
        (&wrong_type, "rooms[0].floorPolygon"),
        (&ghost, "Ghost_42"),
    ];
    for (json, needle) in cases {
        let e = client
            .submit_run(house_json_request(HOUSE_NAME, json))
            .await
            .expect_err("bad house JSON");
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{needle}: {e:?}");
        assert!(e.message().contains(needle), "{needle}: {}", e.message());
    }
    // Goals the (good) house cannot satisfy.
    let mut absent = house_json_request(HOUSE_NAME, &good);
    if let Some(pb::submit_run_request::Episodes::Custom(c)) = &mut absent.episodes {
        c.goals[1].object_types = vec!["Toilet".into(), "NoSuchType".into()];
    }
    let e = client.submit_run(absent).await.expect_err("absent types");
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().contains("goals[1]"), "{}", e.message());

    // REST: 400 with the same message.
    let rest =
        tpmddn_api::spawn_rest_on_loopback(tpmddn_orchestrator::api::rest::rest_router(manager))
            .await
            .expect("a loopback port");
    let body = serde_json::json!({
        "custom": {
            "instruction": "sit down somewhere soft",
            "scene": {"house_json": {"name": HOUSE_NAME, "json": ghost}},
            "goals": [{"text": "sit down somewhere soft", "object_types": ["Sofa"]}]
        },
        "agent": {"method": "oracle"}
    });
    let r = http()
        .post(format!("http://{rest}/v1/runs"))
        .json(&body)
        .send()
        .await
        .expect("REST answers");
    assert_eq!(r.status(), 400);
    let e: serde_json::Value = r.json().await.expect("JSON error");
    assert_eq!(e["code"], "InvalidArgument", "{e}");
    assert!(
        e["message"].as_str().unwrap_or("").contains("Ghost_42"),
        "{e}"
    );

    // Nothing was started.
    let runs = client
        .list_runs(pb::ListRunsRequest::default())
        .await
        .expect("list runs")
        .into_inner();
    assert!(runs.runs.is_empty(), "{:?}", runs.runs);
}

/// The run `run_id` once it has ended (polled every 100 ms for up to 120 s), checked to have
/// succeeded, with its episodes.
async fn succeeded_run(
    client: &mut EpisodesClient<tonic::transport::Channel>,
    run_id: &str,
) -> pb::Run {
    for _ in 0..1200 {
        let r = client
            .get_run(pb::GetRunRequest {
                run_id: run_id.to_string(),
                include_episodes: true,
            })
            .await
            .expect("get run")
            .into_inner();
        if r.state != pb::RunState::Queued as i32 && r.state != pb::RunState::Running as i32 {
            assert_eq!(r.state, pb::RunState::Succeeded as i32, "{:?}", r.error);
            return r;
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    panic!("run {run_id} did not end within 120 s");
}

/// The embedded reasoner, except that StatusMLLM rejects every arrival (and keeps the ε_dis
/// each request named).
struct RejectingStatus(Arc<dyn Reasoner>, std::sync::Mutex<Vec<Option<f64>>>);

#[async_trait::async_trait]
impl BreakLlm for RejectingStatus {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        self.0.decompose(request).await
    }
}

#[async_trait::async_trait]
impl LocateLlm for RejectingStatus {
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        self.0.locate(request).await
    }
}

#[async_trait::async_trait]
impl StatusMllm for RejectingStatus {
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        if let Ok(mut seen) = self.1.lock() {
            seen.push(request.success_distance_m);
        }
        let status = request
            .context
            .as_ref()
            .map(|c| c.status.clone())
            .unwrap_or_default();
        Ok(StatusAnswer {
            completed_subtask: None,
            reason: "rejected (test)".into(),
            status,
            usage: Default::default(),
        })
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn awm_stops_at_every_arrival_whatever_status_mllm_says() {
    let Some(model_dir) = model_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let mut services = memory_db_services(&dir, model_dir).await;
    let rejecting = Arc::new(RejectingStatus(
        services.reasoner.clone(),
        std::sync::Mutex::new(Vec::new()),
    ));
    services.reasoner = rejecting.clone();
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(val_dataset(), engine.clone(), engine, services, "t/");
    let mut awm = spec(Method::Awm);
    // A run's ε_dis reaches StatusMLLM (the evaluator and the fast tempo use it too).
    awm.success_distance_m = Some(1.75);
    // ... and the planner, whose plans end within it less the last move's rounding.
    let agent = executor.agent_settings(&awm, 0);
    assert_eq!(agent.fast_radius_m, 1.75);
    assert!((agent.planner.goal_radius_m - 1.6).abs() < 1e-12);
    let ids = executor.resolve(&awm).await.expect("resolves");
    let (mut judged, mut credited) = (0, 0);
    for id in &ids {
        let run = executor.run_one(&awm, id, 0, None).await.expect("runs").run;
        // Every judgement is made where the agent stops: the next action is Done.
        for j in &run.status_events {
            assert_eq!(j.completed_subtask, None);
            let next = run.steps.iter().find(|s| s.step == j.step + 1);
            assert_eq!(
                next.map(|s| s.action),
                Some(Action::Done),
                "{id}: judgement at step {} is not followed by Done",
                j.step
            );
        }
        judged += run.status_events.len();
        credited += run.record.subtasks.iter().filter(|s| s.found).count();
    }
    // With every arrival rejected the agent keeps looking, and its Dones are still scored.
    assert!(judged >= ids.len(), "{judged} judgements");
    assert!(credited >= 2, "{credited} subtasks credited");
    let seen = rejecting.1.lock().expect("not poisoned").clone();
    assert_eq!(seen.len(), judged);
    assert!(seen.iter().all(|d| *d == Some(1.75)), "{seen:?}");
}
