//! The episodes API end to end: real gRPC and REST servers on 127.0.0.1:0 over a
//! [`RunManager`] on a real SQLite file, driving a deterministic test double of the
//! `RunExecutor` port (`run_double`; it stands in for the agents, which have their own tests).

use std::collections::HashMap;
use std::sync::atomic::AtomicUsize;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::run_double::{
    TestDoubleExecutor, dataset_request, grpc_client, http, random_run, rest_body, servers,
    store_at, test_settings, wait_terminal,
};
use tpmddn_core::runs::{RunState, RunStore};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::api::model::RunEventKind;
use tpmddn_orchestrator::api::{RunManager, Submitter};
use tpmddn_proto::v1 as pb;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

// ---------------------------------------------------------------------------------------------
// gRPC.

#[tokio::test]
async fn grpc_submit_watch_get_list_trajectory_and_top_down() {
    // Slow enough that the watch usually starts before the first episode ends.
    let mut executor = TestDoubleExecutor::new(3);
    executor.delay_ms = 20;
    let s = servers(executor).await;
    let mut client = grpc_client(s.grpc).await;

    let run = client
        .submit_run(dataset_request(0, 2, "grpc-key-1"))
        .await
        .unwrap()
        .into_inner();
    assert!(run.run_id.starts_with("run-"), "{}", run.run_id);
    assert_eq!(run.episodes_total, 6);
    let request = run.request.clone().unwrap();
    assert_eq!(request.label, "grpc run");
    assert_eq!(request.agent.unwrap().method, "random");

    // Watch with steps until the stream ends.
    let mut stream = client
        .watch_run(pb::WatchRunRequest {
            run_id: run.run_id.clone(),
            include_steps: true,
        })
        .await
        .unwrap()
        .into_inner();
    let mut events = Vec::new();
    while let Some(e) = tokio::time::timeout(Duration::from_secs(10), stream.message())
        .await
        .expect("watch timed out")
        .unwrap()
    {
        events.push(e);
    }
    use pb::run_event::Event;
    assert!(
        matches!(events[0].event, Some(Event::Run(_))),
        "{:?}",
        events[0]
    );
    assert!(
        events.windows(2).all(|w| w[0].sequence < w[1].sequence),
        "sequences must increase"
    );
    assert!(
        events
            .iter()
            .all(|e| e.run_id == run.run_id && e.at.is_some())
    );
    let last = events.last().unwrap();
    match &last.event {
        Some(Event::Run(r)) => assert_eq!(r.state, pb::RunState::Succeeded as i32),
        other => panic!("last event {other:?}"),
    }
    // Either the watch began before the first episode ended (all six seen) or later.
    let finished = events
        .iter()
        .filter(|e| matches!(e.event, Some(Event::EpisodeFinished(_))))
        .count();
    let first_done = match &events[0].event {
        Some(Event::Run(r)) => r.episodes_done as usize,
        _ => unreachable!(),
    };
    assert_eq!(finished + first_done, 6, "{events:?}");
    if first_done == 0 {
        let steps = events
            .iter()
            .filter(|e| matches!(e.event, Some(Event::EpisodeStep(_))))
            .count();
        assert_eq!(steps, 18);
        assert!(
            events
                .iter()
                .any(|e| matches!(e.event, Some(Event::EpisodeStarted(_))))
        );
        assert!(
            events
                .iter()
                .any(|e| matches!(e.event, Some(Event::Status(_))))
        );
    }

    // GetRun with episodes: records in run order, metrics over them.
    let got = wait_terminal(&mut client, &run.run_id).await;
    assert_eq!(got.episodes_done, 6);
    assert!(got.started_at.is_some() && got.finished_at.is_some());
    let order: Vec<(String, u32)> = got
        .episodes
        .iter()
        .map(|e| (e.episode_id.clone(), e.repeat))
        .collect();
    assert_eq!(
        order,
        [
            ("ep-0".to_string(), 0),
            ("ep-0".to_string(), 1),
            ("ep-1".to_string(), 0),
            ("ep-1".to_string(), 1),
            ("ep-2".to_string(), 0),
            ("ep-2".to_string(), 1)
        ]
    );
    let m = got.metrics.unwrap();
    assert_eq!(m.episodes, 6);
    assert!((m.sr - 4.0 / 6.0).abs() < 1e-12, "{}", m.sr);
    assert_eq!(m.stl, Some(3.0));
    assert_eq!(m.usage.unwrap().calls, 12);
    assert_eq!(got.episodes[0].stop_reason, pb::StopReason::AllDone as i32);
    // The tempo times reach the wire (the fake executor spends 0.25 s in slow tempo).
    assert_eq!(got.episodes[0].slow_tempo_s, 0.25);
    assert_eq!(got.episodes[0].fast_tempo_s, 0.0);

    // Idempotent submit: the same key gives the same run.
    let again = client
        .submit_run(dataset_request(0, 2, "grpc-key-1"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(again.run_id, run.run_id);
    assert_eq!(again.state, pb::RunState::Succeeded as i32);

    // List.
    let second = client
        .submit_run(dataset_request(1, 1, ""))
        .await
        .unwrap()
        .into_inner();
    wait_terminal(&mut client, &second.run_id).await;
    let list = client
        .list_runs(pb::ListRunsRequest {
            states: vec![pb::RunState::Succeeded as i32],
            page_size: 1,
            page_token: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(list.runs.len(), 1);
    assert_eq!(list.runs[0].run_id, second.run_id, "newest first");
    assert!(list.runs[0].episodes.is_empty());
    let page2 = client
        .list_runs(pb::ListRunsRequest {
            states: vec![],
            page_size: 1,
            page_token: list.next_page_token.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(page2.runs[0].run_id, run.run_id);
    assert!(page2.next_page_token.is_empty());

    // Trajectory and top-down picture.
    let t = client
        .get_trajectory(pb::GetTrajectoryRequest {
            run_id: run.run_id.clone(),
            episode_id: "ep-1".into(),
            repeat: 1,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(t.steps.len(), 3);
    assert_eq!(t.house_id, "house-ep-1");
    assert_eq!(t.steps[0].action, pb::Action::MoveAhead as i32);
    assert_eq!(t.steps[0].tempo, pb::Tempo::Slow as i32);
    assert_eq!(t.status_events.len(), 1);
    assert_eq!(t.subtasks[0].text, "find a seat");
    assert_eq!(t.record.unwrap().repeat, 1);
    let picture = client
        .get_top_down(pb::GetTopDownRequest {
            run_id: run.run_id.clone(),
            episode_id: "ep-0".into(),
            repeat: 0,
            max_side_px: 8,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(picture.png[..8], PNG_SIGNATURE);
    assert_eq!((picture.width, picture.height), (8, 8));

    let caps = client
        .get_capabilities(pb::GetCapabilitiesRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(caps.methods[0].name, "random");
    assert_eq!(caps.reasoner_backends, ["embedded"]);
}

#[tokio::test]
async fn grpc_bad_input_is_invalid_argument_or_not_found() {
    let s = servers(TestDoubleExecutor::new(3)).await;
    let mut client = grpc_client(s.grpc).await;
    let e = client
        .get_run(pb::GetRunRequest {
            run_id: "run-nope".into(),
            include_episodes: false,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound, "{e:?}");
    let e = client
        .cancel_run(pb::CancelRunRequest {
            run_id: "run-nope".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let e = client
        .watch_run(pb::WatchRunRequest {
            run_id: "run-nope".into(),
            include_steps: false,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);

    // The executor rejects the split: nothing is stored.
    let mut bad = dataset_request(0, 1, "bad-key");
    if let Some(pb::submit_run_request::Episodes::Dataset(d)) = &mut bad.episodes {
        d.split = "nope".into();
    }
    let e = client.submit_run(bad).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    assert!(e.message().contains("nope"), "{}", e.message());
    let list = client
        .list_runs(pb::ListRunsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(list.runs.is_empty(), "a rejected run was stored");

    // No episodes, unknown method, unknown episode.
    let mut none = dataset_request(0, 1, "");
    none.episodes = None;
    assert_eq!(
        client.submit_run(none).await.unwrap_err().code(),
        tonic::Code::InvalidArgument
    );
    let mut method = dataset_request(0, 1, "");
    method.agent = Some(pb::AgentSpec {
        method: "teleport".into(),
        ..Default::default()
    });
    assert_eq!(
        client.submit_run(method).await.unwrap_err().code(),
        tonic::Code::InvalidArgument
    );
    let mut ghost = dataset_request(0, 1, "");
    if let Some(pb::submit_run_request::Episodes::Dataset(d)) = &mut ghost.episodes {
        d.episode_ids = vec!["ep-99".into()];
    }
    assert_eq!(
        client.submit_run(ghost).await.unwrap_err().code(),
        tonic::Code::NotFound
    );
    let e = client
        .list_runs(pb::ListRunsRequest {
            page_token: "garbage".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    let e = client
        .get_trajectory(pb::GetTrajectoryRequest {
            run_id: "run-nope".into(),
            episode_id: "ep-0".into(),
            repeat: 0,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
}

// ---------------------------------------------------------------------------------------------
// REST.

/// Reads a server-sent event stream to its end: (event type, data JSON) pairs.
async fn read_sse(response: reqwest::Response) -> Vec<(String, serde_json::Value)> {
    let mut response = response;
    let mut text = String::new();
    while let Some(chunk) = tokio::time::timeout(Duration::from_secs(10), response.chunk())
        .await
        .expect("SSE timed out")
        .unwrap()
    {
        text.push_str(std::str::from_utf8(&chunk).unwrap());
    }
    let mut out = Vec::new();
    for block in text.split("\n\n") {
        let mut event = String::new();
        let mut data = String::new();
        for line in block.lines() {
            if let Some(v) = line.strip_prefix("event:") {
                event = v.trim().to_string();
            } else if let Some(v) = line.strip_prefix("data:") {
                data.push_str(v.trim_start());
            }
        }
        if !event.is_empty() {
            out.push((event, serde_json::from_str(&data).unwrap()));
        }
    }
    out
}

#[tokio::test]
async fn rest_submit_events_get_list_trajectory_top_down_and_errors() {
    let s = servers(TestDoubleExecutor::new(4)).await;
    let base = format!("http://{}", s.rest);
    let http = http();

    let run: serde_json::Value = http
        .post(format!("{base}/v1/runs"))
        .json(&rest_body(3, 1, "rest-key"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = run["run_id"].as_str().unwrap().to_string();
    assert_eq!(run["episodes_total"], 3);
    assert_eq!(run["request"]["agent"]["method"], "random");
    assert_eq!(run["request"]["agent"]["planner"]["tau_obs_m"], 0.3);
    assert!(run["created_at"].as_str().unwrap().ends_with('Z'));

    // Server-sent events to the end of the run.
    let response = http
        .get(format!("{base}/v1/runs/{id}/events"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    assert!(
        response.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/event-stream")
    );
    let events = read_sse(response).await;
    assert_eq!(events[0].0, "run");
    let (kind, last) = events.last().unwrap();
    assert_eq!(kind, "run");
    assert_eq!(last["run"]["state"], "succeeded");
    let seqs: Vec<u64> = events
        .iter()
        .map(|(_, e)| e["sequence"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
    assert!(
        events.iter().all(|(k, _)| k != "episode_step"),
        "steps only with include_steps"
    );
    let first_done = events[0].1["run"]["episodes_done"].as_u64().unwrap() as usize;
    let finished = events
        .iter()
        .filter(|(k, _)| k == "episode_finished")
        .count();
    assert_eq!(first_done + finished, 3);

    // Get with episodes.
    let got: serde_json::Value = http
        .get(format!("{base}/v1/runs/{id}?include_episodes=true"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(got["state"], "succeeded");
    assert_eq!(got["episodes_done"], 3);
    assert_eq!(got["episodes"].as_array().unwrap().len(), 3);
    assert_eq!(got["episodes"][1]["episode_id"], "ep-1");
    assert_eq!(got["episodes"][1]["usage"]["calls"], 2);
    assert_eq!(got["episodes"][1]["slow_tempo_s"], 0.25);
    assert_eq!(got["metrics"]["episodes"], 3);
    assert_eq!(got["metrics"]["usage"]["calls"], 6);

    // Idempotent submit.
    let again: serde_json::Value = http
        .post(format!("{base}/v1/runs"))
        .json(&rest_body(3, 1, "rest-key"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(again["run_id"], id.as_str());

    // List, filtered.
    let list: serde_json::Value = http
        .get(format!(
            "{base}/v1/runs?states=succeeded,failed&page_size=10"
        ))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(list["runs"].as_array().unwrap().len(), 1);
    assert_eq!(list["runs"][0]["run_id"], id.as_str());
    assert_eq!(list["next_page_token"], "");
    let none: serde_json::Value = http
        .get(format!("{base}/v1/runs?states=queued"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(none["runs"].as_array().unwrap().is_empty());

    // Trajectory and PNG.
    let t: serde_json::Value = http
        .get(format!("{base}/v1/runs/{id}/episodes/ep-2/0/trajectory"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(t["steps"].as_array().unwrap().len(), 3);
    assert_eq!(t["record"]["success"], true);
    assert_eq!(t["start_pose"]["x"], 1.0);
    let png = http
        .get(format!(
            "{base}/v1/runs/{id}/episodes/ep-2/0/topdown.png?max_side_px=4"
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(png.status(), 200);
    assert_eq!(png.headers()["content-type"], "image/png");
    assert_eq!(png.headers()["x-metres-per-pixel"], "0.1");
    let bytes = png.bytes().await.unwrap();
    assert_eq!(bytes[..8], PNG_SIGNATURE);

    // Capabilities and the OpenAPI document.
    let caps: serde_json::Value = http
        .get(format!("{base}/v1/capabilities"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(caps["methods"][0]["name"], "random");
    let doc: serde_json::Value = http
        .get(format!("{base}/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    for path in [
        "/v1/runs",
        "/v1/runs/{id}",
        "/v1/runs/{id}:cancel",
        "/v1/runs/{id}/events",
        "/v1/runs/{id}/episodes/{episode_id}/{repeat}/trajectory",
        "/v1/runs/{id}/episodes/{episode_id}/{repeat}/topdown.png",
        "/v1/capabilities",
    ] {
        assert!(
            doc["paths"].get(path).is_some(),
            "openapi.json lacks {path}"
        );
    }

    // `/v1/runs/{id}` (GET) and `/v1/runs/{id}:cancel` (POST) share a route; a method a path
    // does not serve is 405 with that path's own Allow, as the document lists them.
    for (method, path, allow) in [
        (reqwest::Method::OPTIONS, "/v1/runs/run-x", "GET,HEAD"),
        (reqwest::Method::POST, "/v1/runs/run-x", "GET,HEAD"),
        (reqwest::Method::OPTIONS, "/v1/runs/run-x:cancel", "POST"),
    ] {
        let r = http
            .request(method.clone(), format!("{base}{path}"))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 405, "{method} {path}");
        assert_eq!(r.headers()["allow"], allow, "{method} {path}");
    }

    // Errors: JSON with the table's status.
    let check = |r: reqwest::Response, status: u16, code: &'static str| async move {
        assert_eq!(r.status(), status);
        let e: serde_json::Value = r.json().await.unwrap();
        assert_eq!(e["code"], code, "{e}");
        assert!(!e["message"].as_str().unwrap().is_empty());
    };
    check(
        http.get(format!("{base}/v1/runs/run-nope"))
            .send()
            .await
            .unwrap(),
        404,
        "NotFound",
    )
    .await;
    check(
        http.post(format!("{base}/v1/runs/run-nope:cancel"))
            .send()
            .await
            .unwrap(),
        404,
        "NotFound",
    )
    .await;
    check(
        http.get(format!("{base}/v1/runs/{id}/episodes/ep-9/0/trajectory"))
            .send()
            .await
            .unwrap(),
        404,
        "NotFound",
    )
    .await;
    check(
        http.get(format!("{base}/v1/runs/{id}/episodes/ep-0/x/trajectory"))
            .send()
            .await
            .unwrap(),
        400,
        "InvalidArgument",
    )
    .await;
    let mut bad = rest_body(1, 1, "");
    bad["dataset"]["split"] = "nope".into();
    check(
        http.post(format!("{base}/v1/runs"))
            .json(&bad)
            .send()
            .await
            .unwrap(),
        400,
        "InvalidArgument",
    )
    .await;
    check(
        http.post(format!("{base}/v1/runs"))
            .header("content-type", "application/json")
            .body("{not json")
            .send()
            .await
            .unwrap(),
        400,
        "InvalidArgument",
    )
    .await;
    check(
        http.get(format!("{base}/v1/runs?states=done"))
            .send()
            .await
            .unwrap(),
        400,
        "InvalidArgument",
    )
    .await;
    check(
        http.get(format!("{base}/v1/nothing")).send().await.unwrap(),
        404,
        "NotFound",
    )
    .await;
}

#[tokio::test]
async fn cancel_stops_a_run_between_episodes_over_rest_and_grpc() {
    let mut executor = TestDoubleExecutor::new(40);
    executor.delay_ms = 30;
    let s = servers(executor).await;
    let base = format!("http://{}", s.rest);
    let http = http();
    let run: serde_json::Value = http
        .post(format!("{base}/v1/runs"))
        .json(&rest_body(0, 1, ""))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = run["run_id"].as_str().unwrap().to_string();
    assert_eq!(run["episodes_total"], 40);
    // Let it start, then cancel with the custom-method form.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let cancelled: serde_json::Value = http
        .post(format!("{base}/v1/runs/{id}:cancel"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(cancelled["state"], "cancelled");
    assert!(cancelled["finished_at"].is_string());
    // It stays cancelled and stops running episodes.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut client = grpc_client(s.grpc).await;
    let a = wait_terminal(&mut client, &id).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    let b = wait_terminal(&mut client, &id).await;
    assert_eq!(a.state, pb::RunState::Cancelled as i32);
    assert_eq!(
        a.episodes_done, b.episodes_done,
        "episodes ran after cancel"
    );
    assert!(a.episodes_done < 40);
    // Cancelling again (either form, either transport) returns it unchanged.
    let again: serde_json::Value = http
        .post(format!("{base}/v1/runs/{id}/cancel"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(again["state"], "cancelled");
    let g = client
        .cancel_run(pb::CancelRunRequest { run_id: id.clone() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(g.state, pb::RunState::Cancelled as i32);
    // A watch of a finished run gives its state and ends.
    let mut stream = client
        .watch_run(pb::WatchRunRequest {
            run_id: id.clone(),
            include_steps: false,
        })
        .await
        .unwrap()
        .into_inner();
    let first = stream.message().await.unwrap().unwrap();
    assert!(
        matches!(first.event, Some(pb::run_event::Event::Run(ref r)) if r.state == pb::RunState::Cancelled as i32)
    );
    assert!(stream.message().await.unwrap().is_none());

    // Cancelling a succeeded run leaves it succeeded.
    let small = client
        .submit_run(dataset_request(1, 1, ""))
        .await
        .unwrap()
        .into_inner();
    let done = wait_terminal(&mut client, &small.run_id).await;
    assert_eq!(done.state, pb::RunState::Succeeded as i32);
    let c = client
        .cancel_run(pb::CancelRunRequest {
            run_id: small.run_id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(c.state, pb::RunState::Succeeded as i32);
    drop(s.manager);
}

#[tokio::test]
async fn a_failing_episode_is_retried_once_then_recorded_and_the_run_ends_degraded() {
    let mut executor = TestDoubleExecutor::new(3);
    executor.fail_episode = Some("ep-1".into());
    let attempts = Arc::clone(&executor.attempts);
    let s = servers(executor).await;
    let mut client = grpc_client(s.grpc).await;
    let run = client
        .submit_run(dataset_request(0, 1, ""))
        .await
        .unwrap()
        .into_inner();
    let got = wait_terminal(&mut client, &run.run_id).await;
    assert_eq!(got.state, pb::RunState::Degraded as i32, "1 of 3 failed");
    assert_eq!(got.episodes_done, 3);
    assert_eq!(got.episodes_failed, 1);
    assert!(got.error.is_none(), "degraded is not failed");
    assert_eq!(attempts.lock().unwrap()["ep-1"], 2, "one retry");
    assert_eq!(attempts.lock().unwrap()["ep-2"], 1);
    let failed = &got.episodes[1];
    assert_eq!(failed.episode_id, "ep-1");
    assert_eq!(failed.stop_reason, pb::StopReason::Error as i32);
    let cause = &failed.error.as_ref().unwrap().message;
    assert!(cause.contains("simulator is down"), "{cause}");
    // The cause keeps its kind on the wire: the service was unavailable, not the server broken.
    assert_eq!(failed.error.as_ref().unwrap().kind, "Unavailable");
    let m = got.metrics.unwrap();
    assert_eq!(m.episodes, 2, "the failed episode is not scored");
}

/// A watcher that joins at any moment of a run counts every episode exactly once: either in
/// its first event's `episodes_done` or as an `episode_finished` event after it (CI once saw
/// one episode in both, when a watcher read the run between the episode being stored and
/// announced).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_watcher_counts_each_episode_once_whenever_it_joins() {
    let dir = tempfile::tempdir().unwrap();
    let store = store_at(&dir.path().join("watch.db")).await;
    let manager = RunManager::start_with(
        store,
        Arc::new(TestDoubleExecutor::new(20)),
        test_settings(),
    )
    .await
    .unwrap();
    let run = manager
        .submit(random_run(Vec::new(), 3), &Submitter::anonymous())
        .await
        .unwrap();
    let total = 60;
    let mut watchers = Vec::new();
    loop {
        let mut rx = manager.watch(&run.run_id, false).await.unwrap();
        watchers.push(tokio::spawn(async move {
            let mut events = Vec::new();
            while let Some(e) = rx.recv().await {
                events.push(e);
            }
            events
        }));
        if manager
            .get(&run.run_id, false)
            .await
            .unwrap()
            .state
            .is_terminal()
        {
            break;
        }
        tokio::task::yield_now().await;
    }
    assert!(watchers.len() > 1, "the run ended before a second watcher");
    for (i, watcher) in watchers.into_iter().enumerate() {
        let events = watcher.await.unwrap();
        let RunEventKind::Run(first) = &events[0].event else {
            panic!(
                "watcher {i}: the first event is not the run: {:?}",
                events[0]
            );
        };
        let finished = events
            .iter()
            .filter(|e| matches!(e.event, RunEventKind::EpisodeFinished(_)))
            .count();
        assert_eq!(
            first.episodes_done as usize + finished,
            total,
            "watcher {i} joined at {} episodes done and saw {finished} finish",
            first.episodes_done
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Restart safety.

#[tokio::test]
async fn a_restarted_manager_resumes_runs_with_every_episode_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("restart.db").display());
    restart_case(&url).await;
}

#[tokio::test]
async fn a_restarted_manager_resumes_runs_on_postgres_too() {
    let url = match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres://") || u.starts_with("postgresql://") => u,
        _ => {
            println!(
                "SKIPPED: postgres restart test (set DATABASE_URL=postgres://...; \
                 .ci/postgres.sh starts a throwaway server)"
            );
            return;
        }
    };
    restart_case(&url).await;
}

/// Kills a manager mid-run and starts another on the same database (`url`).
async fn restart_case(url: &str) {
    let open = || async { Arc::new(SqlMemoryBank::connect(url).await.unwrap()) };
    let completed = Arc::new(Mutex::new(HashMap::new()));
    let total_completed = Arc::new(AtomicUsize::new(0));

    // First process: two workers block once 4 of 5 × 2 episode runs ended (the one that
    // started as the fourth ended may end too, a fifth).
    let first = TestDoubleExecutor {
        episodes: 5,
        block_after: Some(4),
        completed: Arc::clone(&completed),
        total_completed: Arc::clone(&total_completed),
        ..Default::default()
    };
    let store = open().await;
    let manager = RunManager::start(store.clone(), Arc::new(first))
        .await
        .unwrap();
    let anyone = Submitter::anonymous();
    let run = manager
        .submit(random_run(Vec::new(), 2), &anyone)
        .await
        .unwrap();
    let queued = manager
        .submit(random_run(vec!["ep-3".into()], 0), &anyone)
        .await
        .unwrap();
    for _ in 0..1000 {
        if store.get_run(&run.run_id).await.unwrap().episodes_done >= 4 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    tokio::time::sleep(Duration::from_millis(50)).await;
    let row = store.get_run(&run.run_id).await.unwrap();
    assert!(
        (4..=5).contains(&row.episodes_done),
        "the double blocks after 4: {}",
        row.episodes_done
    );
    assert_eq!(row.state, RunState::Running);
    // The submitter's later run waits for its older one (both workers are on the older).
    let waiting = store.get_run(&queued.run_id).await.unwrap();
    assert_eq!(waiting.state, RunState::Queued);
    assert_eq!(waiting.submitter, "anonymous");
    // The process dies.
    manager.shutdown().await;
    drop(manager);
    store.close().await;

    // Second process on the same file.
    let second = TestDoubleExecutor {
        episodes: 5,
        completed: Arc::clone(&completed),
        total_completed: Arc::clone(&total_completed),
        ..Default::default()
    };
    let store = open().await;
    let manager = RunManager::start(store.clone(), Arc::new(second))
        .await
        .unwrap();
    let mut done = None;
    for _ in 0..1000 {
        let r = manager.get(&queued.run_id, true).await.unwrap();
        if r.state.is_terminal() {
            done = Some(r);
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let later = done.expect("the queued run did not finish after the restart");
    assert_eq!(later.state, RunState::Succeeded);
    assert_eq!(later.episodes.len(), 1);
    let resumed = manager.get(&run.run_id, true).await.unwrap();
    assert_eq!(resumed.state, RunState::Succeeded);
    assert_eq!(resumed.episodes_done, 10);
    let keys: Vec<(String, u32)> = resumed
        .episodes
        .iter()
        .map(|e| (e.record.episode_id.clone(), e.record.repeat))
        .collect();
    let expected: Vec<(String, u32)> = (0..5)
        .flat_map(|i| (0..2).map(move |r| (format!("ep-{i}"), r)))
        .collect();
    assert_eq!(keys, expected, "every episode once, in run order");
    // Each episode run completed exactly once across both processes (ep-3 repeat 0 twice:
    // once in each run).
    let completed = completed.lock().unwrap();
    for (key, n) in completed.iter() {
        let want = if key == &("ep-3".to_string(), 0) {
            2
        } else {
            1
        };
        assert_eq!(*n, want, "{key:?} ran {n} times");
    }
    assert_eq!(completed.len(), 10);
    assert_eq!(resumed.metrics.unwrap().metrics.episodes, 10);
}
