//! Every field of the episodes API is bounded, over REST and gRPC alike: a field past its bound
//! is 400 / INVALID_ARGUMENT with a message that starts with the field's path, and nothing is
//! stored; repeated episode ids run once; unknown reasoner backends and segmenters are refused
//! at submit, listing the known ones. Real servers on 127.0.0.1:0 over a real SQLite file.

use std::sync::Arc;

use crate::run_double::{TestDoubleExecutor, grpc_client, http, random_run, servers, servers_with};
use tpmddn_bench::episode::Dataset;
use tpmddn_orchestrator::api::grpc::request_to_wire;
use tpmddn_orchestrator::api::model::{
    CustomEpisodeBody, HouseJson, ReasonerBody, SceneSourceBody, SubmitRun, SubtaskGoal,
};
use tpmddn_orchestrator::runner::Executor;
use tpmddn_planner::AffordancePlanner;
use tpmddn_proto::v1 as pb;
use tpmddn_simulator::SimulatorEngine;

use crate::support::NoReasoner;

/// Submits `body` over REST; the status and the error body.
async fn rest_submit(base: &str, body: &SubmitRun) -> (u16, serde_json::Value) {
    let response = http()
        .post(format!("{base}/v1/runs"))
        .json(body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or_default())
}

fn custom(change: impl FnOnce(&mut CustomEpisodeBody)) -> SubmitRun {
    let mut c = CustomEpisodeBody {
        instruction: "find a seat".into(),
        scene: Some(SceneSourceBody::default()),
        goals: vec![SubtaskGoal {
            text: "a seat".into(),
            object_types: vec!["Sofa".into()],
        }],
        ..Default::default()
    };
    change(&mut c);
    SubmitRun {
        dataset: None,
        custom: Some(c),
        ..random_run(Vec::new(), 1)
    }
}

/// The requests past a bound, and the start of the message each gets.
fn out_of_bounds() -> Vec<(SubmitRun, &'static str)> {
    let mut cases = Vec::new();
    let mut r = random_run(Vec::new(), 0);
    r.repeats = u32::MAX;
    cases.push((r, "repeats: at most 100, got 4294967295"));
    cases.push((
        random_run(vec!["ep-0".to_string(); 200_000], 1),
        "dataset.episode_ids: at most 10000 items, got 200000",
    ));
    cases.push((
        random_run(vec!["ep-0".into(), "e".repeat(129)], 1),
        "dataset.episode_ids[1]: at most 128 bytes, got 129",
    ));
    let mut r = random_run(Vec::new(), 1);
    r.dataset.as_mut().unwrap().limit = 10_001;
    cases.push((r, "dataset.limit: at most 10000, got 10001"));
    let mut r = random_run(Vec::new(), 1);
    r.label = "l".repeat(300);
    cases.push((r, "label: at most 256 bytes, got 300"));
    let mut r = random_run(Vec::new(), 1);
    r.request_id = "k".repeat(129);
    cases.push((r, "request_id: at most 128 bytes, got 129"));
    let mut r = random_run(Vec::new(), 1);
    r.max_steps = Some(10_001);
    cases.push((r, "max_steps: at most 10000, got 10001"));
    let mut r = random_run(Vec::new(), 1);
    r.agent.method = "m".repeat(257);
    cases.push((r, "agent.method: at most 256 bytes"));
    let mut r = random_run(Vec::new(), 1);
    r.agent.segmenter = "s".repeat(257);
    cases.push((r, "agent.segmenter: at most 256 bytes"));
    let mut r = random_run(Vec::new(), 1);
    r.agent.policy = "p".repeat(257);
    cases.push((r, "agent.policy: at most 256 bytes"));
    let mut r = random_run(Vec::new(), 1);
    r.agent.reasoner = Some(ReasonerBody {
        backend: "b".repeat(257),
        model: "m".into(),
        ..Default::default()
    });
    cases.push((r, "agent.reasoner.backend: at most 256 bytes"));
    let mut r = random_run(Vec::new(), 1);
    r.agent.reasoner = Some(ReasonerBody {
        model: "m".repeat(257),
        ..Default::default()
    });
    cases.push((r, "agent.reasoner.model: at most 256 bytes"));
    cases.push((
        custom(|c| c.instruction = "i".repeat(8 * 1024 + 1)),
        "custom.instruction: at most 8192 bytes",
    ));
    cases.push((
        custom(|c| c.goals = vec![c.goals[0].clone(); 33]),
        "custom.goals: at most 32 items, got 33",
    ));
    cases.push((
        custom(|c| c.goals[0].text = "t".repeat(8 * 1024 + 1)),
        "custom.goals[0].text: at most 8192 bytes",
    ));
    cases.push((
        custom(|c| c.goals[0].object_types = vec!["Sofa".into(); 65]),
        "custom.goals[0].object_types: at most 64 items, got 65",
    ));
    cases
}

#[tokio::test]
async fn every_submit_field_past_its_bound_is_refused_over_rest_and_grpc_naming_it() {
    let s = servers(TestDoubleExecutor::new(3)).await;
    let base = format!("http://{}", s.rest);
    let mut client = grpc_client(s.grpc).await;
    for (request, want) in out_of_bounds() {
        let (status, body) = rest_submit(&base, &request).await;
        assert_eq!(status, 400, "{want}: {body}");
        assert_eq!(body["code"], "InvalidArgument", "{want}: {body}");
        let message = body["message"].as_str().unwrap_or_default();
        assert!(
            message.starts_with(want),
            "REST: {message:?}, want {want:?}"
        );
        let e = client
            .submit_run(request_to_wire(&request))
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{want}: {e:?}");
        assert!(
            e.message().starts_with(want),
            "gRPC: {:?}, want {want:?}",
            e.message()
        );
    }
    // A house JSON past 8 MiB (gRPC only: the REST body limit is the HTTP layer's).
    let house = custom(|c| {
        c.scene = Some(SceneSourceBody {
            house_json: Some(HouseJson {
                name: String::new(),
                json: " ".repeat(8 * 1024 * 1024 + 1),
            }),
            ..Default::default()
        })
    });
    let e = client
        .submit_run(request_to_wire(&house))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(
        e.message()
            .starts_with("custom.scene.house_json.json: at most 8388608 bytes"),
        "{}",
        e.message()
    );
    // Nothing was stored.
    let list = client
        .list_runs(pb::ListRunsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(list.runs.is_empty(), "a refused run was stored");
}

#[tokio::test]
async fn repeated_episode_ids_run_once_in_the_order_of_their_first_occurrence() {
    let s = servers(TestDoubleExecutor::new(3)).await;
    let base = format!("http://{}", s.rest);
    let ids: Vec<String> = ["ep-2", "ep-0", "ep-2", "ep-1", "ep-0", "ep-2"]
        .map(String::from)
        .into();
    let (status, run) = rest_submit(&base, &random_run(ids.clone(), 1)).await;
    assert_eq!(status, 200, "{run}");
    assert_eq!(run["episodes_total"], 3);
    let mut client = grpc_client(s.grpc).await;
    let wire = client
        .submit_run(request_to_wire(&random_run(ids, 2)))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(wire.episodes_total, 6, "3 episodes × 2 repeats");
    for id in [run["run_id"].as_str().unwrap(), wire.run_id.as_str()] {
        let done = crate::run_double::wait_terminal(&mut client, id).await;
        let order: Vec<(&str, u32)> = done
            .episodes
            .iter()
            .map(|e| (e.episode_id.as_str(), e.repeat))
            .collect();
        let mut want = Vec::new();
        for e in ["ep-2", "ep-0", "ep-1"] {
            for r in 0..done.episodes.len() as u32 / 3 {
                want.push((e, r));
            }
        }
        assert_eq!(order, want);
    }
}

#[tokio::test]
async fn ids_page_sizes_tokens_and_picture_sizes_past_their_bounds_are_refused_naming_them() {
    let s = servers(TestDoubleExecutor::new(3)).await;
    let base = format!("http://{}", s.rest);
    let http = http();
    let long = "r".repeat(200);
    let cases = [
        ("GET", format!("/v1/runs/{long}"), "run_id:"),
        ("POST", format!("/v1/runs/{long}:cancel"), "run_id:"),
        ("POST", format!("/v1/runs/{long}/cancel"), "run_id:"),
        ("GET", format!("/v1/runs/{long}/events"), "run_id:"),
        (
            "GET",
            format!("/v1/runs/run-x/episodes/{long}/0/trajectory"),
            "episode_id:",
        ),
        (
            "GET",
            "/v1/runs/run-x/episodes/ep-0/0/topdown.png?max_side_px=5000".to_string(),
            "max_side_px: at most 4096",
        ),
        (
            "GET",
            "/v1/runs?page_size=5000".to_string(),
            "page_size: at most 1000, got 5000",
        ),
        (
            "GET",
            format!("/v1/runs?page_token={long}"),
            "page_token: at most 128 bytes",
        ),
        (
            "GET",
            format!("/v1/runs?states={}", "queued,".repeat(20)),
            "states: at most 64 bytes",
        ),
    ];
    for (method, path, want) in cases {
        let request = match method {
            "GET" => http.get(format!("{base}{path}")),
            _ => http.post(format!("{base}{path}")),
        };
        let response = request.send().await.unwrap();
        let status = response.status().as_u16();
        let body: serde_json::Value = response.json().await.unwrap();
        assert_eq!(status, 400, "{method} {path}: {body}");
        let message = body["message"].as_str().unwrap_or_default();
        assert!(message.starts_with(want), "{path}: {message:?}");
    }

    let mut client = grpc_client(s.grpc).await;
    let invalid = |r: Result<tonic::Response<pb::Run>, tonic::Status>, want: &str| {
        let e = r.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
        assert!(e.message().starts_with(want), "{:?}", e.message());
    };
    invalid(
        client
            .get_run(pb::GetRunRequest {
                run_id: long.clone(),
                include_episodes: false,
            })
            .await,
        "run_id:",
    );
    invalid(
        client
            .cancel_run(pb::CancelRunRequest {
                run_id: long.clone(),
            })
            .await,
        "run_id:",
    );
    let e = client
        .watch_run(pb::WatchRunRequest {
            run_id: long.clone(),
            include_steps: false,
        })
        .await
        .unwrap_err();
    assert!(e.message().starts_with("run_id:"), "{e:?}");
    let e = client
        .get_trajectory(pb::GetTrajectoryRequest {
            run_id: "run-x".into(),
            episode_id: long.clone(),
            repeat: 0,
        })
        .await
        .unwrap_err();
    assert!(e.message().starts_with("episode_id:"), "{e:?}");
    let e = client
        .get_top_down(pb::GetTopDownRequest {
            run_id: "run-x".into(),
            episode_id: "ep-0".into(),
            repeat: 0,
            max_side_px: 100_000,
        })
        .await
        .unwrap_err();
    assert!(e.message().starts_with("max_side_px:"), "{e:?}");
    for (request, want) in [
        (
            pb::ListRunsRequest {
                page_size: 1_001,
                ..Default::default()
            },
            "page_size: at most 1000",
        ),
        (
            pb::ListRunsRequest {
                page_token: long.clone(),
                ..Default::default()
            },
            "page_token:",
        ),
        (
            pb::ListRunsRequest {
                states: vec![1; 7],
                ..Default::default()
            },
            "states: at most 6 items",
        ),
    ] {
        let e = client.list_runs(request).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument);
        assert!(e.message().starts_with(want), "{:?}", e.message());
    }
    // At the bounds, the same calls are answered (an unknown run is NotFound).
    let e = client
        .get_run(pb::GetRunRequest {
            run_id: "r".repeat(128),
            include_episodes: false,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    assert!(
        client
            .list_runs(pb::ListRunsRequest {
                page_size: 1_000,
                ..Default::default()
            })
            .await
            .is_ok()
    );
}

#[tokio::test]
async fn unknown_reasoner_backends_and_segmenters_are_refused_at_submit_listing_the_known_ones() {
    let dataset = Arc::new(Dataset::new([crate::support::val_split()]));
    let services =
        crate::support::in_memory_services(Arc::new(NoReasoner), Arc::new(AffordancePlanner)).await;
    let engine = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(dataset, engine.clone(), engine, services, "limits/")
        .with_options(
            vec!["embedded".into(), "oracle-types".into()],
            vec!["ground-truth".into()],
        );
    let s = servers_with(Arc::new(executor), crate::run_double::test_settings()).await;
    let base = format!("http://{}", s.rest);
    let mut client = grpc_client(s.grpc).await;
    let mut request = random_run(Vec::new(), 1);
    request.dataset.as_mut().unwrap().split = "val".into();
    request.dataset.as_mut().unwrap().limit = 1;
    request.agent.reasoner = Some(ReasonerBody {
        backend: "gpt-17".into(),
        ..Default::default()
    });
    let (status, body) = rest_submit(&base, &request).await;
    assert_eq!(status, 400, "{body}");
    let message = body["message"].as_str().unwrap_or_default();
    assert!(
        message.starts_with("agent.reasoner.backend: unknown backend \"gpt-17\""),
        "{message}"
    );
    assert!(message.contains("embedded, oracle-types"), "{message}");
    let e = client
        .submit_run(request_to_wire(&request))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().contains("embedded, oracle-types"), "{e:?}");
    let mut segmenter = random_run(Vec::new(), 1);
    segmenter.dataset.as_mut().unwrap().split = "val".into();
    segmenter.agent.segmenter = "yolo".into();
    let (status, body) = rest_submit(&base, &segmenter).await;
    assert_eq!(status, 400, "{body}");
    let message = body["message"].as_str().unwrap_or_default();
    assert!(
        message.starts_with("agent.segmenter: unknown segmenter"),
        "{message}"
    );
    let list = client
        .list_runs(pb::ListRunsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(list.runs.is_empty(), "a refused run was stored");

    // A known backend is accepted (and the run cancelled: nothing needs to run here).
    request.agent.reasoner = Some(ReasonerBody {
        backend: "embedded".into(),
        ..Default::default()
    });
    let (status, run) = rest_submit(&base, &request).await;
    assert_eq!(status, 200, "{run}");
    let id = run["run_id"].as_str().unwrap().to_string();
    s.manager.cancel(&id).await.unwrap();
}
