//! `tpmddn participants add | revoke | list` on a SQLite memory bank: a token is printed once
//! and never listed, a taken name or a name with a bidirectional override is refused, a
//! revoked participant is listed as revoked.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

/// Runs `tpmddn participants ARGS... --database-url URL` on the bank in `dir`.
fn participants(dir: &Path, args: &[&str]) -> Output {
    let url = format!("sqlite://{}?mode=rwc", dir.join("bank.db").display());
    Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .arg("participants")
        .args(args)
        .args(["--database-url", &url])
        .env_remove("TPMDDN_DATABASE_URL")
        .output()
        .expect("the binary runs")
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `add NAME --json`: the token it printed.
fn add(dir: &Path, name: &str) -> String {
    let out = participants(dir, &["add", name, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert_eq!(text.lines().count(), 1, "one line: {text}");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["participant"], name);
    let token = v["token"].as_str().unwrap().to_string();
    assert_eq!(v.as_object().unwrap().len(), 2, "{text}");
    token
}

fn list_json(dir: &Path) -> (String, Vec<Value>) {
    let out = participants(dir, &["list", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let v: Value = serde_json::from_str(&text).unwrap();
    (text, v["participants"].as_array().unwrap().clone())
}

#[test]
fn add_prints_a_token_once_and_list_never_shows_it() {
    let dir = tempfile::tempdir().unwrap();
    let token = add(dir.path(), "Équipe ナビ");
    assert_eq!(token.len(), 67, "{token}");
    assert!(token.starts_with("tp-"), "{token}");
    assert!(token[3..].bytes().all(|b| b.is_ascii_hexdigit()), "{token}");
    let other = add(dir.path(), "another team");
    assert_ne!(token, other);

    let (text, listed) = list_json(dir.path());
    let names: Vec<&str> = listed
        .iter()
        .map(|p| p["participant"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["another team", "Équipe ナビ"]);
    assert!(listed.iter().all(|p| p["revoked_ms"].is_null()), "{text}");
    assert!(listed.iter().all(|p| p["created_ms"].is_i64()), "{text}");
    let human = participants(dir.path(), &["list"]);
    assert!(human.status.success(), "{}", stderr(&human));
    for shown in [text, stdout(&human)] {
        assert!(!shown.contains("tp-"), "no token listed: {shown}");
        assert!(!shown.contains(&token[3..]), "no token listed: {shown}");
        assert!(
            !shown.contains(&tpmddn_core::arena::token_hash(&token)),
            "no hash listed: {shown}"
        );
    }
    assert!(stdout(&human).contains("Équipe ナビ"));

    // Without --json, the token is printed with a word to keep it secret.
    let out = participants(dir.path(), &["add", "third"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("secret"), "{text}");
    let printed: Vec<&str> = text
        .split_whitespace()
        .filter(|w| w.starts_with("tp-") && w.len() == 67)
        .collect();
    assert_eq!(printed.len(), 1, "{text}");
}

#[test]
fn a_taken_name_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    add(dir.path(), "team-a");
    let out = participants(dir.path(), &["add", "team-a", "--json"]);
    assert!(!out.status.success());
    assert!(
        stdout(&out).is_empty(),
        "no token printed: {}",
        stdout(&out)
    );
    let err = stderr(&out);
    assert!(err.contains("team-a") && err.contains("exists"), "{err}");
    assert_eq!(list_json(dir.path()).1.len(), 1);
}

#[test]
fn a_name_with_a_bidirectional_override_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = participants(dir.path(), &["add", "evil\u{202E}rohtua", "--json"]);
    assert!(!out.status.success());
    assert!(
        stdout(&out).is_empty(),
        "no token printed: {}",
        stdout(&out)
    );
    let err = stderr(&out);
    assert!(err.contains("U+202E"), "{err}");
    assert!(list_json(dir.path()).1.is_empty());
}

#[test]
fn a_revoked_participant_is_listed_as_revoked() {
    let dir = tempfile::tempdir().unwrap();
    add(dir.path(), "leaving");
    add(dir.path(), "staying");
    let out = participants(dir.path(), &["revoke", "leaving", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let revoked: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(revoked["participant"], "leaving");
    assert!(revoked["revoked_ms"].is_i64(), "{revoked}");

    let (text, listed) = list_json(dir.path());
    let by_name = |n: &str| {
        listed
            .iter()
            .find(|p| p["participant"] == n)
            .unwrap()
            .clone()
    };
    assert_eq!(
        by_name("leaving")["revoked_ms"],
        revoked["revoked_ms"],
        "{text}"
    );
    assert!(by_name("staying")["revoked_ms"].is_null(), "{text}");
    let human = stdout(&participants(dir.path(), &["list"]));
    let line = |n: &str| {
        human
            .lines()
            .find(|l| l.starts_with(n))
            .unwrap_or_default()
            .to_string()
    };
    assert!(line("leaving").trim_end().ends_with('Z'), "{human}");
    assert!(line("staying").trim_end().ends_with('-'), "{human}");

    let out = participants(dir.path(), &["revoke", "nobody"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("nobody"), "{}", stderr(&out));
}
