//! A failed episode is never counted as success: a run whose every episode ran ends
//! `succeeded`, one with some failed episodes `degraded`, one with more than the threshold of
//! them `failed` (its error saying how many and their most common cause); a transient failure
//! is retried and does not count; a resumed run counts the failures stored before. Over REST
//! and gRPC, with a test double of the executor that fails chosen episodes.

use std::collections::HashSet;
use std::sync::Arc;

use crate::run_double::{
    TestDoubleExecutor, grpc_client, http, random_run, servers, servers_with, store_at,
    test_settings, wait_for, wait_terminal,
};
use tokio::sync::Semaphore;
use tpmddn_core::runs::RunState;
use tpmddn_orchestrator::api::grpc::request_to_wire;
use tpmddn_orchestrator::api::model::SubmitRun;
use tpmddn_orchestrator::api::{RunManager, RunSettings, Submitter};
use tpmddn_proto::v1 as pb;

fn episodes(ids: &[&str]) -> SubmitRun {
    random_run(ids.iter().map(|s| s.to_string()).collect(), 1)
}

fn set(ids: &[&str]) -> HashSet<String> {
    ids.iter().map(|s| s.to_string()).collect()
}

#[tokio::test]
async fn runs_end_succeeded_degraded_or_failed_by_how_many_episodes_failed() {
    let mut executor = TestDoubleExecutor::new(10);
    executor.fail_always = set(&["ep-7", "ep-8"]);
    executor.error_record_always = set(&["ep-6"]);
    let attempts = Arc::clone(&executor.attempts);
    let s = servers(executor).await;
    let base = format!("http://{}", s.rest);
    let http = http();
    let mut client = grpc_client(s.grpc).await;

    // Over REST: none failed; one of four.
    let mut ids = Vec::new();
    for body in [
        episodes(&["ep-0", "ep-1", "ep-2", "ep-3"]),
        episodes(&["ep-0", "ep-1", "ep-2", "ep-7"]),
    ] {
        let run: serde_json::Value = http
            .post(format!("{base}/v1/runs"))
            .json(&body)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        ids.push(run["run_id"].as_str().unwrap().to_string());
    }
    // Over gRPC: three of four (two that could not run, one that an error ended).
    let failing = client
        .submit_run(request_to_wire(&episodes(&[
            "ep-6", "ep-7", "ep-8", "ep-0",
        ])))
        .await
        .unwrap()
        .into_inner();
    ids.push(failing.run_id.clone());

    let runs: Vec<pb::Run> = {
        let mut out = Vec::new();
        for id in &ids {
            out.push(wait_terminal(&mut client, id).await);
        }
        out
    };
    assert_eq!(runs[0].state, pb::RunState::Succeeded as i32);
    assert_eq!(runs[0].episodes_failed, 0);
    assert_eq!(runs[1].state, pb::RunState::Degraded as i32);
    assert_eq!(runs[1].episodes_failed, 1);
    assert_eq!(runs[1].episodes_done, 4);
    assert!(runs[1].error.is_none());
    assert_eq!(runs[2].state, pb::RunState::Failed as i32);
    assert_eq!(runs[2].episodes_failed, 3);
    let error = runs[2].error.as_ref().unwrap();
    assert_eq!(error.kind, "Unavailable");
    assert!(
        error.message.starts_with("3 of 4 episode runs failed"),
        "{}",
        error.message
    );
    assert!(
        error.message.ends_with("of 2: the simulator is down"),
        "{}",
        error.message
    );
    // Each failed episode was tried twice, in each run.
    let attempts = attempts.lock().unwrap().clone();
    assert_eq!(attempts["ep-7"], 4);
    assert_eq!(attempts["ep-8"], 2);
    assert_eq!(attempts["ep-6"], 2);
    assert_eq!(attempts["ep-3"], 1);

    // REST shows the same, and filters by the new state.
    let degraded: serde_json::Value = http
        .get(format!("{base}/v1/runs/{}", ids[1]))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(degraded["state"], "degraded");
    assert_eq!(degraded["episodes_failed"], 1);
    let failed: serde_json::Value = http
        .get(format!("{base}/v1/runs/{}", ids[2]))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(failed["state"], "failed");
    assert_eq!(failed["error"]["code"], "Unavailable");
    let listed: serde_json::Value = http
        .get(format!("{base}/v1/runs?states=degraded"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let listed: Vec<&str> = listed["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run_id"].as_str().unwrap())
        .collect();
    assert_eq!(listed, [ids[1].as_str()]);
    let listed = client
        .list_runs(pb::ListRunsRequest {
            states: vec![pb::RunState::Degraded as i32],
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.runs.len(), 1);
    assert_eq!(listed.runs[0].run_id, ids[1]);
    // Degraded is terminal: a watch gives the run and ends.
    let mut stream = client
        .watch_run(pb::WatchRunRequest {
            run_id: ids[1].clone(),
            include_steps: false,
        })
        .await
        .unwrap()
        .into_inner();
    let first = stream.message().await.unwrap().unwrap();
    assert!(matches!(
        first.event,
        Some(pb::run_event::Event::Run(ref r)) if r.state == pb::RunState::Degraded as i32
    ));
    assert!(stream.message().await.unwrap().is_none());
}

#[tokio::test]
async fn a_transient_failure_is_retried_and_the_run_succeeds() {
    let mut executor = TestDoubleExecutor::new(4);
    executor.fail_first_attempt = set(&["ep-1"]);
    executor.error_record_first_attempt = set(&["ep-2"]);
    let attempts = Arc::clone(&executor.attempts);
    let s = servers(executor).await;
    let mut client = grpc_client(s.grpc).await;
    let run = client
        .submit_run(request_to_wire(&episodes(&[
            "ep-0", "ep-1", "ep-2", "ep-3",
        ])))
        .await
        .unwrap()
        .into_inner();
    let done = wait_terminal(&mut client, &run.run_id).await;
    assert_eq!(done.state, pb::RunState::Succeeded as i32);
    assert_eq!(done.episodes_failed, 0);
    assert!(
        done.episodes
            .iter()
            .all(|e| e.stop_reason != pb::StopReason::Error as i32)
    );
    let attempts = attempts.lock().unwrap().clone();
    assert_eq!(attempts["ep-1"], 2, "retried after an error");
    assert_eq!(attempts["ep-2"], 2, "retried after a record an error ended");
    assert_eq!(attempts["ep-0"], 1);
    assert_eq!(done.metrics.unwrap().episodes, 4, "every episode scored");
}

#[tokio::test]
async fn the_failed_episode_threshold_decides_between_degraded_and_failed() {
    for (threshold, want) in [(0.0, RunState::Failed), (1.0, RunState::Degraded)] {
        let mut executor = TestDoubleExecutor::new(4);
        executor.fail_always = set(&["ep-0", "ep-1", "ep-2"]);
        let settings = RunSettings {
            failed_episode_threshold: threshold,
            ..test_settings()
        };
        let s = servers_with(Arc::new(executor), settings).await;
        let run = s
            .manager
            .submit(
                episodes(&["ep-0", "ep-1", "ep-2", "ep-3"]),
                &Submitter::anonymous(),
            )
            .await
            .unwrap();
        let done = wait_for(&s.manager, &run.run_id, "the end", |r| {
            r.state.is_terminal()
        })
        .await;
        assert_eq!(done.state, want, "threshold {threshold}");
        assert_eq!(done.episodes_failed, 3);
    }
    // Out of range thresholds are refused at start.
    let dir = tempfile::tempdir().unwrap();
    let store = store_at(&dir.path().join("t.db")).await;
    for bad in [-0.1, 1.5, f64::NAN] {
        let settings = RunSettings {
            failed_episode_threshold: bad,
            ..test_settings()
        };
        let e = RunManager::start_with(
            store.clone(),
            Arc::new(TestDoubleExecutor::new(1)),
            settings,
        )
        .await
        .unwrap_err();
        assert!(
            e.message.starts_with("failed episode threshold"),
            "{}",
            e.message
        );
    }
    let e = RunManager::start_with(
        store,
        Arc::new(TestDoubleExecutor::new(1)),
        RunSettings {
            workers: 0,
            ..test_settings()
        },
    )
    .await
    .unwrap_err();
    assert!(e.message.starts_with("run workers"), "{}", e.message);
}

#[tokio::test]
async fn a_resumed_run_counts_the_failures_stored_before_the_restart() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("resume.db");
    let one_worker = RunSettings {
        workers: 1,
        ..test_settings()
    };
    // First process: ep-1 fails (twice), ep-0 ends, then the worker is held on ep-2.
    let gate = Arc::new(Semaphore::new(3));
    let mut first = TestDoubleExecutor::new(4);
    first.fail_always = set(&["ep-1"]);
    first.gate = Some(gate);
    let store = store_at(&path).await;
    let manager = RunManager::start_with(store.clone(), Arc::new(first), one_worker.clone())
        .await
        .unwrap();
    let run = manager
        .submit(
            episodes(&["ep-1", "ep-0", "ep-2", "ep-3"]),
            &Submitter::anonymous(),
        )
        .await
        .unwrap();
    wait_for(&manager, &run.run_id, "two episodes", |r| {
        r.episodes_done == 2
    })
    .await;
    manager.shutdown().await;
    drop(manager);
    store.close().await;

    // Second process: nothing fails, but the stored failure still counts.
    let store = store_at(&path).await;
    let manager = RunManager::start_with(store, Arc::new(TestDoubleExecutor::new(4)), one_worker)
        .await
        .unwrap();
    let done = wait_for(&manager, &run.run_id, "the end", |r| r.state.is_terminal()).await;
    assert_eq!(done.state, RunState::Degraded);
    assert_eq!(done.episodes_failed, 1);
    assert_eq!(done.episodes_done, 4);
    assert_eq!(done.metrics.unwrap().metrics.errors, 1);
}

#[tokio::test]
async fn a_drain_lets_the_episode_in_progress_finish_takes_no_other_and_the_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("drain.db");
    let one_worker = RunSettings {
        workers: 1,
        ..test_settings()
    };
    let gate = Arc::new(Semaphore::new(0));
    let mut first = TestDoubleExecutor::new(4);
    first.gate = Some(Arc::clone(&gate));
    let started = Arc::clone(&first.started);
    let store = store_at(&path).await;
    let manager = RunManager::start_with(store.clone(), Arc::new(first), one_worker.clone())
        .await
        .unwrap();
    let run = manager
        .submit(
            episodes(&["ep-0", "ep-1", "ep-2", "ep-3"]),
            &Submitter::anonymous(),
        )
        .await
        .unwrap();
    crate::run_double::wait_started(&started, 1).await;
    // The signal comes while ep-0 is in progress; it then ends within the grace.
    let draining = {
        let manager = manager.clone();
        tokio::spawn(async move { manager.drain(std::time::Duration::from_secs(60)).await })
    };
    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    gate.add_permits(10);
    assert_eq!(draining.await.unwrap(), 0, "an episode run was cut");
    let drained = manager.get(&run.run_id, false).await.unwrap();
    assert_eq!(
        drained.episodes_done, 1,
        "the episode in progress was stored"
    );
    assert_eq!(drained.state, RunState::Running);
    assert_eq!(
        started.lock().unwrap().len(),
        1,
        "another episode was taken"
    );
    drop(manager);
    store.close().await;

    let store = store_at(&path).await;
    let manager = RunManager::start_with(store, Arc::new(TestDoubleExecutor::new(4)), one_worker)
        .await
        .unwrap();
    let done = wait_for(&manager, &run.run_id, "the end", |r| r.state.is_terminal()).await;
    assert_eq!(done.state, RunState::Succeeded);
    assert_eq!(done.episodes_done, 4);
}

#[tokio::test]
async fn a_drain_cuts_what_outlasts_the_grace_and_the_run_takes_it_up_again() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.db");
    let one_worker = RunSettings {
        workers: 1,
        ..test_settings()
    };
    let mut first = TestDoubleExecutor::new(2);
    first.gate = Some(Arc::new(Semaphore::new(0)));
    let started = Arc::clone(&first.started);
    let store = store_at(&path).await;
    let manager = RunManager::start_with(store.clone(), Arc::new(first), one_worker.clone())
        .await
        .unwrap();
    let run = manager
        .submit(episodes(&["ep-0", "ep-1"]), &Submitter::anonymous())
        .await
        .unwrap();
    crate::run_double::wait_started(&started, 1).await;
    let cut = manager.drain(std::time::Duration::from_millis(100)).await;
    assert_eq!(cut, 1);
    assert_eq!(
        manager.get(&run.run_id, false).await.unwrap().episodes_done,
        0
    );
    drop(manager);
    store.close().await;

    let store = store_at(&path).await;
    let manager = RunManager::start_with(store, Arc::new(TestDoubleExecutor::new(2)), one_worker)
        .await
        .unwrap();
    let done = wait_for(&manager, &run.run_id, "the end", |r| r.state.is_terminal()).await;
    assert_eq!(done.state, RunState::Succeeded);
    assert_eq!(done.episodes_done, 2);
}
