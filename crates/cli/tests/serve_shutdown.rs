//! `tpmddn serve` stops on SIGTERM: every server of the process (gRPC, REST, metrics) and its
//! workers stop together, and the process exits 0.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Starts `tpmddn serve ARGS...`; returns it once it has printed `wait_for` lines that contain
/// `listening on`.
fn start(args: &[&str], wait_for: usize) -> Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .arg("serve")
        .args(args)
        .env_remove("TPMDDN_SIMULATOR_URL")
        .env_remove("TPMDDN_MAPPING_URL")
        .env_remove("TPMDDN_DECISION_URL")
        .env_remove("TPMDDN_PLANNER_URL")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the binary starts");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = BufReader::new(stdout).lines();
    let mut seen = 0;
    while seen < wait_for {
        let line = lines.next().expect("a listening line").expect("text");
        if line.contains("listening on") {
            seen += 1;
        }
    }
    std::thread::spawn(move || for _ in lines {});
    child
}

/// Sends SIGTERM and waits (at most 60 s) for the exit status.
fn terminate(mut child: Child) -> std::process::ExitStatus {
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
    let child = start(
        &[
            "planner",
            "--listen",
            "127.0.0.1:0",
            "--metrics-listen",
            "127.0.0.1:0",
        ],
        2,
    );
    let status = terminate(child);
    assert!(status.success(), "{status:?}");
}

#[test]
fn sigterm_stops_the_orchestrator_its_servers_and_workers_and_exits_0() {
    let model = tpmddn_decision::default_model_dir();
    if let Err(e) = tpmddn_decision::ModelFiles::in_dir(&model) {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install the embedding model: {e}"
        );
        eprintln!("SKIPPED: the embedding model is not installed ({e})");
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let db_url = format!("sqlite://{}?mode=rwc", dir.path().join("bank.db").display());
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1");
    let child = start(
        &[
            "orchestrator",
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
        2,
    );
    let status = terminate(child);
    assert!(status.success(), "{status:?}");
}
