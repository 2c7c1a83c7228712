//! The run workers take episodes round robin across submitters (and a submitter's oldest run
//! first), so a huge run does not hold back a later small run of someone else; submitters are
//! told apart by a hash of their bearer token, else their address; a submitter's unfinished
//! runs are capped; a resumed run keeps its submitter and its turn; cancelling abandons every
//! episode in progress. Real servers on 127.0.0.1:0 over a real SQLite file, with a test double
//! of the executor whose episodes end when the test hands out permits (no timing is asserted).

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use crate::run_double::{
    TestDoubleExecutor, grpc_client, http, random_run, servers_with, store_at, test_settings,
    wait_for, wait_started, wait_terminal,
};
use tokio::sync::Semaphore;
use tpmddn_core::runs::{RunState, RunStore};
use tpmddn_orchestrator::api::grpc::request_to_wire;
use tpmddn_orchestrator::api::model::SubmitRun;
use tpmddn_orchestrator::api::rest::rest_router;
use tpmddn_orchestrator::api::{RunManager, RunSettings, Submitter};
use tpmddn_proto::v1 as pb;

/// `episodes` episodes of split `test`, once each, labelled `label`.
fn labelled(label: &str, episodes: usize) -> SubmitRun {
    let mut r = random_run((0..episodes).map(|i| format!("ep-{i}")).collect(), 1);
    r.label = label.into();
    r
}

/// Submits `body` over REST with `token` as a bearer token; the run's id.
async fn rest_submit_as(base: &str, token: &str, body: &SubmitRun) -> String {
    let response = http()
        .post(format!("{base}/v1/runs"))
        .bearer_auth(token)
        .json(body)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status().as_u16(), 200);
    let run: serde_json::Value = response.json().await.unwrap();
    run["run_id"].as_str().unwrap().to_string()
}

/// Submits `body` over gRPC with `token` (if any) as a bearer token.
async fn grpc_submit_as(
    client: &mut pb::episodes_client::EpisodesClient<tonic::transport::Channel>,
    token: Option<&str>,
    body: &SubmitRun,
) -> Result<pb::Run, tonic::Status> {
    let mut request = tonic::Request::new(request_to_wire(body));
    if let Some(token) = token {
        request
            .metadata_mut()
            .insert("authorization", format!("Bearer {token}").parse().unwrap());
    }
    client
        .submit_run(request)
        .await
        .map(tonic::Response::into_inner)
}

fn one_worker() -> RunSettings {
    RunSettings {
        workers: 1,
        ..test_settings()
    }
}

#[tokio::test]
async fn with_one_worker_a_later_small_run_of_another_submitter_goes_between_a_huge_ones_episodes()
{
    let gate = Arc::new(Semaphore::new(0));
    let mut executor = TestDoubleExecutor::new(200);
    executor.gate = Some(Arc::clone(&gate));
    let started = Arc::clone(&executor.started);
    let s = servers_with(Arc::new(executor), one_worker()).await;
    let base = format!("http://{}", s.rest);
    let a = rest_submit_as(&base, "token-of-a", &labelled("A", 200)).await;
    // A's first episode is in progress (waiting for a permit) when B submits.
    wait_started(&started, 1).await;
    let b = rest_submit_as(&base, "token-of-b", &labelled("B", 3)).await;
    // Six episode runs end: A's first, then B's three each after one of A's.
    gate.add_permits(6);
    let b_done = wait_for(&s.manager, &b, "B's end", |r| r.state.is_terminal()).await;
    assert_eq!(b_done.state, RunState::Succeeded);
    assert_eq!(b_done.episodes_done, 3);
    let a_now = s.manager.get(&a, false).await.unwrap();
    assert_eq!(a_now.state, RunState::Running);
    assert_eq!(a_now.episodes_done, 3, "A has 197 of 200 to go");
    let order: Vec<String> = started
        .lock()
        .unwrap()
        .iter()
        .take(6)
        .map(|(label, _, _)| label.clone())
        .collect();
    assert_eq!(order, ["A", "B", "A", "B", "A", "B"]);
    s.manager.cancel(&a).await.unwrap();
}

#[tokio::test]
async fn with_two_workers_over_grpc_a_later_small_run_still_finishes_early() {
    let gate = Arc::new(Semaphore::new(0));
    let mut executor = TestDoubleExecutor::new(200);
    executor.gate = Some(Arc::clone(&gate));
    let started = Arc::clone(&executor.started);
    let completed = Arc::clone(&executor.total_completed);
    let s = servers_with(Arc::new(executor), test_settings()).await;
    let mut client = grpc_client(s.grpc).await;
    let a = grpc_submit_as(&mut client, Some("token-of-a"), &labelled("A", 200))
        .await
        .unwrap();
    // Both workers are on A's episodes when B submits.
    wait_started(&started, 2).await;
    let b = grpc_submit_as(&mut client, Some("token-of-b"), &labelled("B", 3))
        .await
        .unwrap();
    // Hand out permits one by one (the next once the last was used) until B ends.
    let completed = Arc::clone(&completed);
    let mut handed = 0;
    loop {
        let run = s.manager.get(&b.run_id, false).await.unwrap();
        if run.state.is_terminal() {
            assert_eq!(run.state, RunState::Succeeded);
            break;
        }
        if completed.load(Ordering::SeqCst) >= handed && handed < 50 {
            gate.add_permits(1);
            handed += 1;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    // B's 3 episodes went at most one after each of A's: A ended at most 6 of its 200.
    let a_now = s.manager.get(&a.run_id, false).await.unwrap();
    assert!(a_now.episodes_done <= 6, "A did {}", a_now.episodes_done);
    assert!(handed <= 10, "{handed} permits");
    s.manager.cancel(&a.run_id).await.unwrap();
}

#[tokio::test]
async fn submitters_are_a_token_hash_else_the_peer_address_else_anonymous() {
    let s = servers_with(Arc::new(TestDoubleExecutor::new(2)), test_settings()).await;
    // REST with a token: its hash, never the token.
    let by_token = rest_submit_as(
        &format!("http://{}", s.rest),
        "very-secret-token",
        &labelled("t", 1),
    )
    .await;
    let row = s.store.get_run(&by_token).await.unwrap();
    assert!(row.submitter.starts_with("token:"), "{}", row.submitter);
    assert!(!row.submitter.contains("secret"));
    assert!(!row.request_json.contains("secret"));
    assert_eq!(
        row.submitter,
        Submitter::of(Some(b"Bearer very-secret-token"), None).as_str()
    );
    // gRPC with the same token: the same submitter; without one: the peer address.
    let mut client = grpc_client(s.grpc).await;
    let same = grpc_submit_as(&mut client, Some("very-secret-token"), &labelled("t", 1))
        .await
        .unwrap();
    assert_eq!(
        s.store.get_run(&same.run_id).await.unwrap().submitter,
        row.submitter
    );
    let by_peer = grpc_submit_as(&mut client, None, &labelled("p", 1))
        .await
        .unwrap();
    assert_eq!(
        s.store.get_run(&by_peer.run_id).await.unwrap().submitter,
        "ip:127.0.0.1"
    );
    // REST without a token: the peer address (every REST server of tpmddn_api gives it)...
    let response = http()
        .post(format!("http://{}/v1/runs", s.rest))
        .json(&labelled("p", 1))
        .send()
        .await
        .unwrap();
    let run: serde_json::Value = response.json().await.unwrap();
    let id = run["run_id"].as_str().unwrap();
    assert_eq!(s.store.get_run(id).await.unwrap().submitter, "ip:127.0.0.1");
    // ...and anonymous when no peer is known (the router called directly).
    use tower::ServiceExt;
    let request = axum::http::Request::post("/v1/runs")
        .header("content-type", "application/json")
        .body(axum::body::Body::from(
            serde_json::to_string(&labelled("n", 1)).unwrap(),
        ))
        .unwrap();
    let response = rest_router(s.manager.clone())
        .oneshot(request)
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    let body = axum::body::to_bytes(response.into_body(), 1 << 20)
        .await
        .unwrap();
    let run: serde_json::Value = serde_json::from_slice(&body).unwrap();
    let id = run["run_id"].as_str().unwrap();
    assert_eq!(s.store.get_run(id).await.unwrap().submitter, "anonymous");
}

#[tokio::test]
async fn a_submitter_past_its_unfinished_run_cap_is_resource_exhausted_and_others_are_not() {
    let gate = Arc::new(Semaphore::new(0));
    let mut executor = TestDoubleExecutor::new(3);
    executor.gate = Some(Arc::clone(&gate));
    let settings = RunSettings {
        max_runs_per_submitter: 2,
        ..test_settings()
    };
    let s = servers_with(Arc::new(executor), settings).await;
    let mut client = grpc_client(s.grpc).await;
    let mut keyed = labelled("a", 1);
    keyed.request_id = "key-1".into();
    let first = grpc_submit_as(&mut client, Some("a"), &keyed)
        .await
        .unwrap();
    grpc_submit_as(&mut client, Some("a"), &labelled("a", 1))
        .await
        .unwrap();
    let e = grpc_submit_as(&mut client, Some("a"), &labelled("a", 1))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::ResourceExhausted, "{e:?}");
    assert!(e.message().contains("2 unfinished runs"), "{}", e.message());
    // Over REST: 429.
    let response = http()
        .post(format!("http://{}/v1/runs", s.rest))
        .bearer_auth("a")
        .json(&labelled("a", 1))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status().as_u16(), 429);
    let body: serde_json::Value = response.json().await.unwrap();
    assert_eq!(body["code"], "ResourceExhausted");
    // Repeating a used request id still answers with that run; another submitter is served.
    let again = grpc_submit_as(&mut client, Some("a"), &keyed)
        .await
        .unwrap();
    assert_eq!(again.run_id, first.run_id);
    grpc_submit_as(&mut client, Some("b"), &labelled("b", 1))
        .await
        .unwrap();
    // Once a run ends, the submitter may submit again.
    gate.add_permits(1_000);
    wait_terminal(&mut client, &first.run_id).await;
    for _ in 0..1000 {
        if grpc_submit_as(&mut client, Some("a"), &labelled("a", 1))
            .await
            .is_ok()
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("the submitter was not served after its runs ended");
}

#[tokio::test]
async fn a_resumed_run_keeps_its_submitter_and_its_turn() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("resume.db");
    // First process: one worker, held on A's first episode.
    let gate = Arc::new(Semaphore::new(0));
    let mut first = TestDoubleExecutor::new(10);
    first.gate = Some(Arc::clone(&gate));
    let started = Arc::clone(&first.started);
    let store = store_at(&path).await;
    let manager = RunManager::start_with(store.clone(), Arc::new(first), one_worker())
        .await
        .unwrap();
    let a = manager
        .submit(labelled("A", 10), &Submitter::of(Some(b"Bearer a"), None))
        .await
        .unwrap();
    wait_started(&started, 1).await;
    let b = manager
        .submit(labelled("B", 3), &Submitter::of(Some(b"Bearer b"), None))
        .await
        .unwrap();
    gate.add_permits(2); // A's first, then B's first
    wait_for(&manager, &b.run_id, "B's first episode", |r| {
        r.episodes_done == 1
    })
    .await;
    manager.shutdown().await;
    drop(manager);
    store.close().await;

    // Second process, on the same file.
    let second = TestDoubleExecutor::new(10);
    let started = Arc::clone(&second.started);
    let store = store_at(&path).await;
    let b_row = store.get_run(&b.run_id).await.unwrap();
    assert_eq!(
        b_row.submitter,
        Submitter::of(Some(b"Bearer b"), None).as_str()
    );
    let manager = RunManager::start_with(store.clone(), Arc::new(second), one_worker())
        .await
        .unwrap();
    let a_done = wait_for(&manager, &a.run_id, "A's end", |r| r.state.is_terminal()).await;
    let b_done = wait_for(&manager, &b.run_id, "B's end", |r| r.state.is_terminal()).await;
    assert_eq!(a_done.state, RunState::Succeeded);
    assert_eq!(b_done.state, RunState::Succeeded);
    assert_eq!(a_done.episodes.len(), 10);
    assert_eq!(b_done.episodes.len(), 3);
    // B's two left went between A's, not after all of them; nothing ran twice.
    let order: Vec<(String, String)> = started
        .lock()
        .unwrap()
        .iter()
        .map(|(l, e, _)| (l.clone(), e.clone()))
        .collect();
    let b_positions: Vec<usize> = order
        .iter()
        .enumerate()
        .filter(|(_, (l, _))| l == "B")
        .map(|(i, _)| i)
        .collect();
    assert_eq!(b_positions, [1, 3], "{order:?}");
    assert_eq!(order[0], ("A".to_string(), "ep-1".to_string()));
    // What the first process stored (A's ep-0, B's ep-0) is not run again; the rest once.
    let mut ran = order.clone();
    ran.sort();
    let mut want: Vec<(String, String)> = (1..10)
        .map(|i| ("A".to_string(), format!("ep-{i}")))
        .chain((1..3).map(|i| ("B".to_string(), format!("ep-{i}"))))
        .collect();
    want.sort();
    assert_eq!(ran, want);
}

#[tokio::test]
async fn cancel_abandons_every_episode_in_progress_and_the_workers_go_on() {
    let gate = Arc::new(Semaphore::new(0));
    let mut executor = TestDoubleExecutor::new(10);
    executor.gate = Some(Arc::clone(&gate));
    let started = Arc::clone(&executor.started);
    let s = servers_with(Arc::new(executor), test_settings()).await;
    let a = s
        .manager
        .submit(labelled("A", 10), &Submitter::anonymous())
        .await
        .unwrap();
    wait_started(&started, 2).await;
    let cancelled = s.manager.cancel(&a.run_id).await.unwrap();
    assert_eq!(cancelled.state, RunState::Cancelled);
    // The two episodes in progress are abandoned: even once they could end, none is stored.
    gate.add_permits(1_000);
    let b = s
        .manager
        .submit(labelled("B", 2), &Submitter::anonymous())
        .await
        .unwrap();
    let b_done = wait_for(&s.manager, &b.run_id, "B's end", |r| r.state.is_terminal()).await;
    assert_eq!(b_done.state, RunState::Succeeded);
    let a_now = s.manager.get(&a.run_id, true).await.unwrap();
    assert_eq!(a_now.state, RunState::Cancelled);
    assert_eq!(a_now.episodes_done, 0);
    let a_started = started
        .lock()
        .unwrap()
        .iter()
        .filter(|(l, _, _)| l == "A")
        .count();
    assert_eq!(a_started, 2, "nothing of A started after the cancel");
}
