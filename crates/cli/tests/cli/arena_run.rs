//! `tpmddn arena run` against `tpmddn serve arena` as processes: AWMSystem plays two val
//! episodes at once as an Arena client and prints the aggregate as `tpmddn bench --json` does; a
//! revoked token, an unknown episode and the oracle are refused with the reason.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

use crate::common::{model_installed, root, start};

fn bank_url(dir: &Path) -> String {
    format!("sqlite://{}?mode=rwc", dir.join("arena.db").display())
}

fn tpmddn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .args(args)
        .env_remove("TPMDDN_DATABASE_URL")
        .env_remove("TPMDDN_TOKEN")
        .output()
        .expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn awm_plays_through_the_arena_and_bad_requests_are_refused() {
    if !model_installed() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let url = bank_url(dir.path());
    let data = root().join("data/tpmddn-v1");
    let (_server, addr) = start(
        "arena",
        &[
            "--listen",
            "127.0.0.1:0",
            "--database-url",
            &url,
            "--data",
            data.to_str().unwrap(),
        ],
    );
    let added = tpmddn(&[
        "participants",
        "add",
        "team",
        "--json",
        "--database-url",
        &url,
    ]);
    assert!(added.status.success(), "{}", text(&added.stderr));
    let token: Value = serde_json::from_slice(&added.stdout).unwrap();
    let token = token["token"].as_str().unwrap().to_string();
    let server = format!("http://{addr}");
    let run = |extra: &[&str], token: &str| {
        let mut args = vec![
            "arena", "run", "--server", &server, "--token", token, "--split", "val",
        ];
        args.extend_from_slice(extra);
        tpmddn(&args)
    };

    let out = run(
        &[
            "--method",
            "awm",
            "--episodes",
            "2",
            "--concurrency",
            "2",
            "--json",
        ],
        &token,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["sr", "isr", "ispl"] {
        let pct = v[key].as_f64().unwrap_or(-1.0);
        assert!((0.0..=100.0).contains(&pct), "{key}: {v}");
    }
    assert!(v["stl"].is_null() || v["stl"].as_f64().is_some(), "{v}");
    let episodes = v["episodes"].as_array().unwrap();
    let mut ids: Vec<&str> = episodes
        .iter()
        .map(|e| e["episode_id"].as_str().unwrap())
        .collect();
    ids.sort_unstable();
    assert_eq!(ids, ["val-0000", "val-0001"]);
    assert!(episodes.iter().all(|e| e["steps"].as_u64().unwrap() > 0));
    assert_eq!(v["participant"], "team");
    assert_eq!(v["agent"], "awm");
    assert!(v["evaluation_id"].as_str().unwrap().starts_with("ev-"));

    let oracle = run(&["--method", "oracle", "--episodes", "1"], &token);
    assert!(!oracle.status.success());
    assert!(
        text(&oracle.stderr).contains("ground truth"),
        "{}",
        text(&oracle.stderr)
    );

    let unknown = run(&["--method", "random", "--episode-ids", "val-9999"], &token);
    assert!(!unknown.status.success());
    assert!(
        text(&unknown.stderr).contains("val-9999"),
        "{}",
        text(&unknown.stderr)
    );

    let revoked = tpmddn(&["participants", "revoke", "team", "--database-url", &url]);
    assert!(revoked.status.success(), "{}", text(&revoked.stderr));
    let refused = run(&["--method", "random", "--episodes", "1"], &token);
    assert!(!refused.status.success());
    let err = text(&refused.stderr).to_lowercase();
    assert!(
        err.contains("token") || err.contains("unauthenticated"),
        "{err}"
    );
}
