//! `tpmddn serve orchestrator` as a process: a run submitted over the episodes API survives the
//! orchestrator being killed (SIGKILL) mid-run: started again on the same memory bank, it
//! resumes the run, keeps the episodes already recorded and completes it with every episode
//! exactly once.
//!
//! Needs the embedded reasoner's model files (AWMSystem runs in process); without them the
//! test says so and skips, except under CI where that is a failure.

use std::time::{Duration, Instant};

use crate::common::{Server, first_episode_done, model_installed, root, run_state, submit_awm_val};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::episodes_client::EpisodesClient;

/// Starts the orchestrator on `db_url` and returns it with its gRPC address.
fn start(db_url: &str) -> (Server, String) {
    let data = root().join("data/tpmddn-v1");
    let (server, addr) = crate::common::start(
        "orchestrator",
        &[
            "--listen",
            "127.0.0.1:0",
            "--http-listen",
            "127.0.0.1:0",
            "--database-url",
            db_url,
            "--data",
            data.to_str().expect("a UTF-8 path"),
        ],
    );
    (server, format!("http://{addr}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_orchestrator_resumes_its_run_and_loses_nothing() {
    if !model_installed() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let db_url = format!("sqlite://{}?mode=rwc", dir.path().join("bank.db").display());
    let episodes = 3;

    let (mut first, addr) = start(&db_url);
    let mut client = EpisodesClient::connect(addr).await.expect("client");
    let run = submit_awm_val(&mut client, episodes, "restart-test").await;
    // Kill it as soon as one episode is recorded.
    let before = first_episode_done(&mut client, &run.run_id).await;
    first.0.kill().expect("SIGKILL");
    let _ = first.0.wait();
    assert!(
        before.episodes_done < episodes,
        "the run ended before the kill; nothing to resume"
    );

    let (_second, addr) = start(&db_url);
    let mut client = EpisodesClient::connect(addr).await.expect("client");
    let deadline = Instant::now() + Duration::from_secs(600);
    let after = loop {
        let r = run_state(&mut client, &run.run_id).await;
        if r.state != pb::RunState::Queued as i32 && r.state != pb::RunState::Running as i32 {
            break r;
        }
        assert!(Instant::now() < deadline, "the resumed run did not end");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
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
    assert_eq!(ids.len(), episodes as usize);
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(
        ids.len(),
        episodes as usize,
        "an episode was recorded twice"
    );
    // What was recorded before the kill is kept as it was.
    for e in &before.episodes {
        let kept = after
            .episodes
            .iter()
            .find(|a| a.episode_id == e.episode_id && a.repeat == e.repeat)
            .expect("an episode recorded before the kill is kept");
        assert_eq!(
            (kept.success, kept.steps, kept.isr),
            (e.success, e.steps, e.isr)
        );
    }
    // The same idempotency key names the same run after the restart.
    let again = submit_awm_val(&mut client, episodes, "restart-test").await;
    assert_eq!(again.run_id, run.run_id);
}
