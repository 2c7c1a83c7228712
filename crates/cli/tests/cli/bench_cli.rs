//! `tpmddn bench` as a process: the `--json` numbers the issue names, the settings the report
//! says it ran with, and out-of-range input refused before anything runs.
//!
//! Needs the embedded reasoner's model files (the services start in process); without them
//! the test says so and skips, except under CI where that is a failure.

use std::path::PathBuf;
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bench(args: &[&str], out: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .arg("bench")
        .args(args)
        .arg("--data")
        .arg(root().join("data/tpmddn-v1"))
        .arg("--out")
        .arg(out)
        .env_remove("TPMDDN_DATABASE_URL")
        .output()
        .expect("the binary runs")
}

fn model_installed() -> bool {
    match tpmddn_decision::ModelFiles::in_dir(tpmddn_decision::default_model_dir()) {
        Ok(_) => true,
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must install the embedding model: {e}"
            );
            eprintln!("SKIPPED: the embedding model is not installed ({e})");
            false
        }
    }
}

#[test]
fn bench_prints_the_table_numbers_and_the_settings_it_ran_with() {
    if !model_installed() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report");
    let run = bench(
        &[
            "--split",
            "val",
            "--methods",
            "random,oracle",
            "--episodes",
            "2",
            "--no-pictures",
            "--json",
            "--n-waypoint",
            "3",
            "--max-steps",
            "40",
        ],
        &out,
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let methods = v["methods"].as_array().unwrap();
    let names: Vec<&str> = methods
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["random", "oracle"]);
    for m in methods {
        for key in [
            "sr",
            "isr",
            "ispl",
            "seconds_per_episode",
            "reasoner_calls_per_episode",
        ] {
            assert!(m[key].is_number(), "{key} of {m}");
        }
        assert_eq!(m["episodes"], 2);
    }
    // The oracle reads the ground truth and finds every subtask: SR, ISR 100 %.
    assert_eq!(methods[1]["sr"], 100.0);
    assert_eq!(methods[1]["isr"], 100.0);
    assert!(methods[1]["stl"].as_f64().unwrap() > 0.0);
    assert_eq!(v["settings"]["n_waypoint"], 3);
    assert_eq!(v["settings"]["max_steps"], 40);
    assert_eq!(v["settings"]["n_tolerance"], 2);
    assert_eq!(v["settings"]["success_distance_m"], 1.5);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("**Not the paper's settings: Len_max 40, n_waypoint 3.**"),
        "{md}"
    );
    let episodes = std::fs::read_to_string(out.join("episodes/oracle.jsonl")).unwrap();
    assert_eq!(episodes.lines().count(), 2);
}

#[test]
fn bench_refuses_bad_input_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 9] = [
        (&["--split", "nope"], "unknown split \"nope\""),
        (&["--methods", "awm,nope"], "unknown method \"nope\""),
        (&["--n-waypoint", "0"], "n_waypoint must be in 1..=1000"),
        (&["--n-block", "0"], "n_block must be in 1..=1000"),
        (&["--tau-obs", "9"], "tau_obs_m must be in [0, 5] metres"),
        (&["--n-tolerance", "0"], "n_tolerance must be at least 1"),
        (
            &["--success-distance=-1"],
            "success_distance_m must be in (0, 20] metres",
        ),
        (&["--repeats", "0"], "repeats must be at least 1"),
        (&["--episodes", "0"], "--episodes must be at least 1"),
    ];
    for (i, (args, message)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("case-{i}"));
        let run = bench(args, &out);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(message), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}
