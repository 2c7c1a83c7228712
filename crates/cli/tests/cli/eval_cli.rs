//! The evaluator through a real gRPC simulator (the same scores as in process), and the
//! `tpmddn dataset stats` and `tpmddn eval` commands on the committed dataset.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;

use tpmddn_bench::Split;
use tpmddn_bench::agents::{OracleAgent, RandomAgent};
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_bench::generate::split_path;
use tpmddn_proto::SimulatorClient;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1")
}

fn test_split() -> Option<Split> {
    let path = split_path(&data_dir(), "test");
    if !path.exists() {
        eprintln!("data/tpmddn-v1 is absent; skipping");
        return None;
    }
    Some(Split::load(&path, Catalogue::embedded().object_types()).unwrap())
}

#[tokio::test]
async fn the_evaluator_scores_the_same_through_grpc() {
    let Some(split) = test_split() else { return };
    let episodes = &split.episodes[..6];
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(async move {
        tpmddn_proto::server::serve_simulator(
            Arc::new(SimulatorEngine::default()),
            listener,
            async {
                let _ = rx.await;
            },
        )
        .await
        .unwrap();
    });
    let remote = Arc::new(
        SimulatorClient::connect(&format!("http://{addr}"))
            .await
            .unwrap(),
    );
    // Ground truth for the oracle and the path measures stays local.
    let local = Arc::new(SimulatorEngine::default());
    let over_grpc = Evaluator::new(remote, local.clone(), EvalSettings::default()).unwrap();
    let in_process = Evaluator::new(local.clone(), local.clone(), EvalSettings::default()).unwrap();
    for (a, b) in [
        (
            over_grpc
                .run(
                    &mut OracleAgent::new(local.clone()),
                    episodes,
                    0,
                    &mut |_| {},
                )
                .await,
            in_process
                .run(
                    &mut OracleAgent::new(local.clone()),
                    episodes,
                    0,
                    &mut |_| {},
                )
                .await,
        ),
        (
            over_grpc
                .run(&mut RandomAgent::new(3), episodes, 0, &mut |_| {})
                .await,
            in_process
                .run(&mut RandomAgent::new(3), episodes, 0, &mut |_| {})
                .await,
        ),
    ] {
        assert_eq!(a.metrics.errors, 0, "{:?}", a.records[0].error);
        for (x, y) in a.records.iter().zip(&b.records) {
            assert_eq!(x.actions, y.actions);
            assert_eq!(x.subtasks, y.subtasks);
            assert_eq!(x.success, y.success);
        }
    }
    let _ = tx.send(());
}

#[test]
fn stats_and_eval_commands_print_the_table_columns() {
    if test_split().is_none() {
        return;
    }
    let bin = env!("CARGO_BIN_EXE_tpmddn");
    let out = Command::new(bin)
        .args(["dataset", "stats", "--json", "--data"])
        .arg(data_dir())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let test = v["splits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["split"] == "test")
        .unwrap();
    assert_eq!(test["episodes"], 200);
    assert_eq!(test["subtasks"], 600);
    assert!(test["houses"].as_u64().unwrap() >= 68);
    assert_eq!(test["demands_shared_with_train"], 0);

    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin)
        .args([
            "eval",
            "--agent",
            "oracle",
            "--split",
            "test",
            "--episodes",
            "8",
            "--json",
        ])
        .arg("--data")
        .arg(data_dir())
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"], 8);
    assert_eq!(v["sr"], 100.0);
    assert_eq!(v["isr"], 100.0);
    assert!(v["ispl"].as_f64().unwrap() > 0.0);
    assert!(v["stl"].as_f64().unwrap() > 0.0);
    let records = std::fs::read_to_string(dir.path().join("episodes.jsonl")).unwrap();
    assert_eq!(records.lines().count(), 8);
    let first: serde_json::Value = serde_json::from_str(records.lines().next().unwrap()).unwrap();
    assert_eq!(first["success"], true);
    assert!(dir.path().join("metrics.json").exists());

    let bad = Command::new(bin)
        .args(["eval", "--agent", "oracle", "--split", "nope", "--data"])
        .arg(data_dir())
        .output()
        .unwrap();
    assert!(!bad.status.success());
}

#[test]
fn plan_eval_on_dataset_episodes_reaches_every_subtask_without_collisions() {
    if test_split().is_none() {
        return;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args([
            "plan",
            "eval",
            "--split",
            "val",
            "--episodes",
            "3",
            "--json",
        ])
        .arg("--data")
        .arg(data_dir())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Three val episodes of three subtasks each, one task a subtask.
    assert_eq!(v["episodes"], 9);
    assert_eq!(v["collisions"], 0);
    assert!(v["reach_rate"].as_f64().unwrap() >= 0.99, "{v}");
    assert_eq!(v["dataset_split"], "val");
    let bad = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args(["plan", "eval", "--split", "nope", "--episodes", "1"])
        .arg("--data")
        .arg(data_dir())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("nope"));
}
