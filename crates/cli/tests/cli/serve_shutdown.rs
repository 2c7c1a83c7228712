//! `tpmddn serve` stops on SIGTERM: every server of the process (gRPC, REST, metrics) and its
//! workers stop together, and the process exits 0.

use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::{Server, model_installed, root, start_with};

/// Sends SIGTERM and waits (at most 60 s) for the exit status.
fn terminate(mut server: Server) -> std::process::ExitStatus {
    let child = &mut server.0;
    let pid = child.id().to_string();
    let sent = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill runs");
    assert!(sent.success());
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the server did not stop within 60 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigterm_stops_the_planner_and_its_metrics_server_and_exits_0() {
    let (planner, _) = start_with(
        "planner",
        &["--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0"],
        1,
    );
    let status = terminate(planner);
    assert!(status.success(), "{status:?}");
}

#[test]
fn sigterm_stops_the_orchestrator_its_servers_and_workers_and_exits_0() {
    if !model_installed() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let db_url = format!("sqlite://{}?mode=rwc", dir.path().join("bank.db").display());
    let data = root().join("data/tpmddn-v1");
    let (orchestrator, _) = start_with(
        "orchestrator",
        &[
            "--listen",
            "127.0.0.1:0",
            "--http-listen",
            "127.0.0.1:0",
            "--database-url",
            &db_url,
            "--data",
            data.to_str().expect("UTF-8"),
            "--shutdown-grace",
            "5s",
        ],
        1,
    );
    let status = terminate(orchestrator);
    assert!(status.success(), "{status:?}");
}
