//! A fault test: `tpmddn serve orchestrator` runs AWMSystem with MASMap behind `tpmddn serve
//! mapping` (its own process, on the same SQLite memory bank); the mapping service is killed
//! (SIGKILL) mid-run and started again on the same port a second later. The run must end
//! `succeeded` with every episode scored once and none recorded as an error: calls that could
//! not reach the mapping service are retried with backoff, and an episode cut by the kill is
//! run again from its start.
//!
//! Needs the embedded reasoner's model files (the decision modules run in the orchestrator);
//! without them the test says so and skips, except under CI where that is a failure.
//!
//! And the orchestrator refuses at start a mapping service that works on another memory bank
//! (each episode's state would be split between two banks), which `tpmddn health` names.

use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::{first_episode_done, model_installed, root, run_state, start, submit_awm_val};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::episodes_client::EpisodesClient;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_survives_the_mapping_service_killed_and_restarted() {
    if !model_installed() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let db_url = format!("sqlite://{}?mode=rwc", dir.path().join("bank.db").display());
    let episodes = 10;

    let (mut mapping, mapping_addr) = start(
        "mapping",
        &["--listen", "127.0.0.1:0", "--database-url", &db_url],
    );
    let data = root().join("data/tpmddn-v1");
    let mapping_url = format!("http://{mapping_addr}");
    let (_orchestrator, addr) = start(
        "orchestrator",
        &[
            "--listen",
            "127.0.0.1:0",
            "--http-listen",
            "127.0.0.1:0",
            "--database-url",
            &db_url,
            "--mapping",
            &mapping_url,
            "--data",
            data.to_str().expect("a UTF-8 path"),
        ],
    );
    let mut client = EpisodesClient::connect(format!("http://{addr}"))
        .await
        .expect("client");
    let run = submit_awm_val(&mut client, episodes, "").await;

    // Kill the mapping service once an episode is recorded, and start it again a second later
    // on the same port.
    let before = first_episode_done(&mut client, &run.run_id).await;
    mapping.0.kill().expect("SIGKILL");
    let _ = mapping.0.wait();
    assert!(
        before.episodes_done < episodes,
        "the run ended before the kill; nothing was tested"
    );
    tokio::time::sleep(Duration::from_secs(1)).await;
    let (_mapping, again) = start(
        "mapping",
        &["--listen", &mapping_addr, "--database-url", &db_url],
    );
    assert_eq!(again, mapping_addr);

    let deadline = Instant::now() + Duration::from_secs(600);
    let after = loop {
        let r = run_state(&mut client, &run.run_id).await;
        if r.state != pb::RunState::Queued as i32 && r.state != pb::RunState::Running as i32 {
            break r;
        }
        assert!(Instant::now() < deadline, "the run did not end");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    let errors: Vec<String> = after
        .episodes
        .iter()
        .filter_map(|e| {
            e.error
                .as_ref()
                .map(|d| format!("{}: {} {}", e.episode_id, d.kind, d.message))
        })
        .collect();
    assert!(errors.is_empty(), "episodes recorded as errors: {errors:?}");
    assert_eq!(
        after.state,
        pb::RunState::Succeeded as i32,
        "{:?}",
        after.error
    );
    assert_eq!(after.episodes_done, episodes);
    let mut ids: Vec<&str> = after
        .episodes
        .iter()
        .map(|e| e.episode_id.as_str())
        .collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(
        ids.len(),
        episodes as usize,
        "an episode is missing or twice"
    );
}

#[test]
fn the_orchestrator_refuses_a_mapping_service_on_another_bank() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bank = |name: &str| format!("sqlite://{}?mode=rwc", dir.path().join(name).display());
    let (_mapping, mapping_addr) = start(
        "mapping",
        &["--listen", "127.0.0.1:0", "--database-url", &bank("a.db")],
    );
    let health = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args(["health", "--addr", &mapping_addr])
        .output()
        .expect("health runs");
    assert!(health.status.success());
    let said = String::from_utf8_lossy(&health.stdout);
    assert!(said.contains("SERVING"), "{said}");
    assert!(said.contains("memory bank bank-"), "{said}");

    let data = root().join("data/tpmddn-v1");
    let refused = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args([
            "serve",
            "orchestrator",
            "--listen",
            "127.0.0.1:0",
            "--http-listen",
            "127.0.0.1:0",
            "--database-url",
            &bank("b.db"),
            "--mapping",
            &format!("http://{mapping_addr}"),
            "--data",
            data.to_str().expect("a UTF-8 path"),
        ])
        .env_remove("TPMDDN_DECISION_URL")
        .output()
        .expect("the orchestrator runs");
    assert!(!refused.status.success(), "it started");
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(
        why.contains("the mapping service at") && why.contains("works on memory bank bank-"),
        "{why}"
    );
    assert!(
        !String::from_utf8_lossy(&refused.stdout).contains("listening on"),
        "it listened before refusing"
    );
}
