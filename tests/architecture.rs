//! The architecture's dependency rules (ARCHITECTURE.md, "The dependency rules"), checked on
//! `cargo metadata`: which workspace crate may depend on which, and which crates may carry
//! transport or SQL. A new workspace crate fails here until it is given its rule.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// Each workspace crate and the workspace crates its normal (not dev, not build) dependencies
/// may name; `None`: any (the composition root, the binary and these tests).
const ALLOWED: &[(&str, Option<&[&str]>)] = &[
    ("tpmddn-core", Some(&[])),
    ("tpmddn-proto", Some(&["tpmddn-core"])),
    ("tpmddn-memory", Some(&["tpmddn-core"])),
    ("tpmddn-simulator", Some(&["tpmddn-core"])),
    ("tpmddn-bench", Some(&["tpmddn-core", "tpmddn-simulator"])),
    ("tpmddn-mapping", Some(&["tpmddn-core"])),
    ("tpmddn-decision", Some(&["tpmddn-core"])),
    ("tpmddn-planner", Some(&["tpmddn-core"])),
    (
        "tpmddn-api",
        Some(&["tpmddn-core", "tpmddn-bench", "tpmddn-proto"]),
    ),
    (
        "tpmddn-orchestrator",
        Some(&["tpmddn-core", "tpmddn-bench", "tpmddn-proto", "tpmddn-api"]),
    ),
    (
        "tpmddn-leaderboard",
        Some(&["tpmddn-core", "tpmddn-bench", "tpmddn-proto", "tpmddn-api"]),
    ),
    (
        "tpmddn-arena",
        Some(&["tpmddn-core", "tpmddn-bench", "tpmddn-proto", "tpmddn-api"]),
    ),
    ("tpmddn-app", None),
    ("tpmddn-cli", None),
    ("tpmddn-tests", None),
];

/// Crates that serve or speak a wire protocol; the domain, the world and AWMSystem's services
/// stay free of them (transport lives in `proto`, `api` and the servers).
const TRANSPORT: &[&str] = &["tonic", "prost", "axum", "hyper", "hyper-util", "tower"];

/// Crates kept free of transport.
const NO_TRANSPORT: &[&str] = &[
    "tpmddn-core",
    "tpmddn-bench",
    "tpmddn-memory",
    "tpmddn-simulator",
    "tpmddn-mapping",
    "tpmddn-decision",
    "tpmddn-planner",
];

/// The only crate that writes SQL.
const SQL_CRATE: &str = "tpmddn-memory";

/// Each workspace package's normal dependencies, by package name.
fn workspace_dependencies() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let metadata: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let packages = metadata["packages"].as_array().expect("a package list");
    packages
        .iter()
        .map(|p| {
            let name = p["name"].as_str().expect("a package name").to_string();
            let deps = p["dependencies"]
                .as_array()
                .expect("a dependency list")
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().expect("a dependency name").to_string())
                .collect();
            (name, deps)
        })
        .collect()
}

#[test]
fn every_workspace_crate_depends_only_on_the_crates_its_rule_allows() {
    let packages = workspace_dependencies();
    let rules: BTreeMap<&str, Option<&[&str]>> = ALLOWED.iter().copied().collect();
    let mut broken = Vec::new();
    for (name, deps) in &packages {
        let Some(rule) = rules.get(name.as_str()) else {
            broken.push(format!("{name} has no rule in tests/architecture.rs"));
            continue;
        };
        let Some(allowed) = rule else { continue };
        for dep in deps.iter().filter(|d| packages.contains_key(*d)) {
            if !allowed.contains(&dep.as_str()) {
                broken.push(format!("{name} depends on {dep}"));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "dependency rules broken:\n{}",
        broken.join("\n")
    );
}

#[test]
fn transport_and_sql_stay_in_their_crates() {
    let packages = workspace_dependencies();
    let mut broken = Vec::new();
    for (name, deps) in &packages {
        if NO_TRANSPORT.contains(&name.as_str()) {
            for dep in deps.iter().filter(|d| TRANSPORT.contains(&d.as_str())) {
                broken.push(format!("{name} depends on {dep} (transport)"));
            }
        }
        if name != SQL_CRATE && deps.contains("sqlx") {
            broken.push(format!(
                "{name} depends on sqlx (only {SQL_CRATE} writes SQL)"
            ));
        }
    }
    assert!(
        broken.is_empty(),
        "dependency rules broken:\n{}",
        broken.join("\n")
    );
}

#[test]
fn the_rules_name_only_crates_of_the_workspace() {
    let packages = workspace_dependencies();
    let stale: Vec<&str> = ALLOWED
        .iter()
        .map(|(name, _)| *name)
        .filter(|name| !packages.contains_key(*name))
        .collect();
    assert!(
        stale.is_empty(),
        "rules for crates that do not exist: {stale:?}"
    );
}
