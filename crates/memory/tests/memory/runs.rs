//! The run store suite ([`RunStore`]), run on both backends: SQLite always (a real file), and
//! Postgres when `DATABASE_URL` is a `postgres://` URL (`.ci/postgres.sh` starts one); else the
//! Postgres half prints SKIPPED.

use std::time::{SystemTime, UNIX_EPOCH};

use tpmddn_core::runs::{EpisodeResultRow, NewRun, RunState, RunStore};
use tpmddn_core::{CoreError, ErrorKind};
use tpmddn_memory::{Dialect, SqlMemoryBank};

/// A prefix that no other run (or concurrent test) uses, for ids in a shared database.
fn unique(tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    format!("{tag}-{}-{nanos}", std::process::id())
}

fn new_run(run_id: &str, request_id: &str) -> NewRun {
    NewRun {
        run_id: run_id.into(),
        request_id: request_id.into(),
        label: "label".into(),
        spec_json: r#"{"spec":1}"#.into(),
        request_json: r#"{"request":1}"#.into(),
        episodes_json: r#"["a","b"]"#.into(),
        episodes_total: 4,
        submitter: "token:0123".into(),
    }
}

fn result(
    run_id: &str,
    episode_id: &str,
    repeat: u32,
    ordinal: u32,
    json: &str,
) -> EpisodeResultRow {
    EpisodeResultRow {
        run_id: run_id.into(),
        episode_id: episode_id.into(),
        repeat,
        ordinal,
        result_json: json.into(),
        failed: false,
        finished_ms: 0,
    }
}

async fn suite(store: &SqlMemoryBank) {
    let p = unique(match store.dialect() {
        Dialect::Sqlite => "sqlite",
        Dialect::Postgres => "pg",
    });
    let id = format!("{p}-run");

    // Create, and idempotency by request id.
    let (row, created) = store
        .create_run(new_run(&id, &format!("{p}-key")))
        .await
        .unwrap();
    assert!(created);
    assert_eq!(row.state, RunState::Queued);
    assert_eq!(row.episodes_total, 4);
    assert_eq!(row.episodes_done, 0);
    assert_eq!(row.summary_json, "");
    assert_eq!(row.submitter, "token:0123");
    assert_eq!(row.episodes_failed, 0);
    assert!(row.started_ms.is_none() && row.finished_ms.is_none());
    // The run is found by its idempotency key, and only by a used one.
    assert_eq!(
        store
            .run_by_request_id(&format!("{p}-key"))
            .await
            .unwrap()
            .as_ref(),
        Some(&row)
    );
    assert_eq!(
        store
            .run_by_request_id(&format!("{p}-unused"))
            .await
            .unwrap(),
        None
    );
    let (again, created) = store
        .create_run(new_run(&format!("{p}-other"), &format!("{p}-key")))
        .await
        .unwrap();
    assert!(!created);
    assert_eq!(again, row);
    assert_eq!(
        store.get_run(&format!("{p}-other")).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    // A duplicate run id is AlreadyExists; runs without a key never collide.
    let dup = store.create_run(new_run(&id, "")).await.unwrap_err();
    assert_eq!(dup.kind, ErrorKind::AlreadyExists, "{}", dup.message);
    assert!(
        store
            .create_run(new_run(&format!("{p}-nokey1"), ""))
            .await
            .unwrap()
            .1
    );
    assert!(
        store
            .create_run(new_run(&format!("{p}-nokey2"), ""))
            .await
            .unwrap()
            .1
    );

    // State moves, conditional on the current state.
    let (r, moved) = store
        .set_run_state(&id, RunState::Running, None, &[RunState::Queued])
        .await
        .unwrap();
    assert!(moved);
    assert_eq!(r.state, RunState::Running);
    let started = r.started_ms.unwrap();
    let (r, moved) = store
        .set_run_state(&id, RunState::Running, None, &[RunState::Queued])
        .await
        .unwrap();
    assert!(!moved);
    assert_eq!(r.started_ms, Some(started));

    // Episode results: a repeated put replaces, never duplicates.
    assert_eq!(
        store
            .put_episode_result(result(&id, "b", 0, 2, "{\"v\":1}"))
            .await
            .unwrap(),
        1
    );
    assert_eq!(
        store
            .put_episode_result(result(&id, "a", 0, 0, "{\"v\":2}"))
            .await
            .unwrap(),
        2
    );
    assert_eq!(
        store
            .put_episode_result(result(&id, "a", 1, 1, "{\"v\":3}"))
            .await
            .unwrap(),
        3
    );
    assert_eq!(
        store
            .put_episode_result(result(&id, "a", 0, 0, "{\"v\":4}"))
            .await
            .unwrap(),
        3
    );
    let all = store.episode_results(&id).await.unwrap();
    assert!(all.iter().all(|r| !r.failed));
    assert_eq!(
        all.iter()
            .map(|r| (r.episode_id.as_str(), r.repeat, r.result_json.as_str()))
            .collect::<Vec<_>>(),
        [
            ("a", 0, "{\"v\":4}"),
            ("a", 1, "{\"v\":3}"),
            ("b", 0, "{\"v\":1}")
        ]
    );
    assert!(all.iter().all(|r| r.finished_ms > 0));
    let one = store.episode_result(&id, "a", 1).await.unwrap();
    assert_eq!(one.result_json, "{\"v\":3}");
    assert_eq!(
        store.episode_result(&id, "a", 7).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(store.get_run(&id).await.unwrap().episodes_done, 3);
    assert_eq!(store.get_run(&id).await.unwrap().episodes_failed, 0);
    // Failed results are counted; a replaced one counts as it is now.
    let mut failed = result(&id, "b", 1, 3, "{\"v\":5}");
    failed.failed = true;
    assert_eq!(store.put_episode_result(failed.clone()).await.unwrap(), 4);
    let r = store.get_run(&id).await.unwrap();
    assert_eq!((r.episodes_done, r.episodes_failed), (4, 1));
    assert!(store.episode_result(&id, "b", 1).await.unwrap().failed);
    failed.failed = false;
    store.put_episode_result(failed.clone()).await.unwrap();
    assert_eq!(store.get_run(&id).await.unwrap().episodes_failed, 0);
    failed.failed = true;
    store.put_episode_result(failed).await.unwrap();
    assert_eq!(store.get_run(&id).await.unwrap().episodes_failed, 1);
    store.set_run_summary(&id, "{\"sr\":0.5}").await.unwrap();

    // A terminal move sets finished_ms and the error.
    let (r, moved) = store
        .set_run_state(
            &id,
            RunState::Failed,
            Some(&CoreError::unavailable("broke")),
            &[],
        )
        .await
        .unwrap();
    assert!(moved);
    assert_eq!(r.state, RunState::Failed);
    assert_eq!(r.error, Some(CoreError::unavailable("broke")));
    assert_eq!(store.get_run(&id).await.unwrap().error, r.error);
    assert!(r.finished_ms.is_some());
    assert_eq!(r.summary_json, "{\"sr\":0.5}");
    assert_eq!(r.started_ms, Some(started));

    // Degraded is a state like the others (terminal), and ids past the bound are refused
    // before any query, naming the field.
    let (r, moved) = store
        .set_run_state(&id, RunState::Degraded, None, &[RunState::Failed])
        .await
        .unwrap();
    assert!(moved);
    assert_eq!(r.state, RunState::Degraded);
    assert_eq!(store.get_run(&id).await.unwrap().state, RunState::Degraded);
    let long = "r".repeat(129);
    let e = store.get_run(&long).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.starts_with("run_id:"), "{}", e.message);
    let mut too_long_key = new_run(&format!("{p}-longkey"), &"k".repeat(129));
    let e = store.create_run(too_long_key.clone()).await.unwrap_err();
    assert!(e.message.starts_with("request_id:"), "{}", e.message);
    too_long_key.request_id.clear();
    too_long_key.submitter = "s".repeat(257);
    let e = store.create_run(too_long_key).await.unwrap_err();
    assert!(e.message.starts_with("submitter:"), "{}", e.message);

    // Unknown runs are NotFound and write nothing.
    let ghost = format!("{p}-ghost");
    for e in [
        store.get_run(&ghost).await.map(|_| ()).unwrap_err(),
        store
            .set_run_state(&ghost, RunState::Running, None, &[])
            .await
            .map(|_| ())
            .unwrap_err(),
        store.set_run_summary(&ghost, "{}").await.unwrap_err(),
        store
            .put_episode_result(result(&ghost, "a", 0, 0, "{}"))
            .await
            .map(|_| ())
            .unwrap_err(),
        store.episode_results(&ghost).await.map(|_| ()).unwrap_err(),
        store
            .episode_result(&ghost, "a", 0)
            .await
            .map(|_| ())
            .unwrap_err(),
    ] {
        assert_eq!(e.kind, ErrorKind::NotFound, "{}", e.message);
    }
    assert_eq!(
        store.get_run("").await.unwrap_err().kind,
        ErrorKind::InvalidArgument
    );
}

/// Listing on a database of its own (pages, filters, newest first).
async fn listing(store: &SqlMemoryBank) {
    let p = unique("list");
    let ids: Vec<String> = (0..5).map(|i| format!("{p}-{i}")).collect();
    for id in &ids {
        store.create_run(new_run(id, "")).await.unwrap();
    }
    store
        .set_run_state(&ids[1], RunState::Succeeded, None, &[])
        .await
        .unwrap();
    store
        .set_run_state(&ids[3], RunState::Cancelled, None, &[])
        .await
        .unwrap();
    let mut seen = Vec::new();
    let mut token = String::new();
    loop {
        let page = store.list_runs(&[], 2, &token).await.unwrap();
        assert!(page.runs.len() <= 2);
        seen.extend(page.runs.into_iter().map(|r| r.run_id));
        if page.next_page_token.is_empty() {
            break;
        }
        token = page.next_page_token;
    }
    let mine: Vec<&String> = seen.iter().filter(|id| id.starts_with(&p)).collect();
    let newest_first: Vec<&String> = ids.iter().rev().collect();
    assert_eq!(mine, newest_first);
    let ended = store
        .list_runs(&[RunState::Succeeded, RunState::Cancelled], 0, "")
        .await
        .unwrap();
    let ended: Vec<&str> = ended
        .runs
        .iter()
        .map(|r| r.run_id.as_str())
        .filter(|id| id.starts_with(&p))
        .collect();
    assert_eq!(ended, [ids[3].as_str(), ids[1].as_str()]);
    assert_eq!(
        store.list_runs(&[], 0, "nonsense").await.unwrap_err().kind,
        ErrorKind::InvalidArgument
    );
    let degraded = store.list_runs(&[RunState::Degraded], 0, "").await.unwrap();
    assert!(degraded.runs.iter().all(|r| r.state == RunState::Degraded));
}

/// A page stops before the run that would take its stored JSON past MAX_RUN_PAGE_BYTES (but
/// holds at least one run), and the next page goes on from there: every run once.
async fn pages_are_bounded_in_bytes(store: &SqlMemoryBank) {
    let p = unique("bytes");
    // Three runs of 3 MiB of request each: at most two fit in 8 MiB.
    let big = format!("{{\"pad\":\"{}\"}}", "x".repeat(3 * 1024 * 1024));
    let ids: Vec<String> = (0..3).map(|i| format!("{p}-{i}")).collect();
    for id in &ids {
        let mut run = new_run(id, "");
        run.request_json = big.clone();
        run.label = p.clone();
        store.create_run(run).await.unwrap();
    }
    let first = store.list_runs(&[], 10, "").await.unwrap();
    assert_eq!(first.runs.len(), 2, "two runs of 3 MiB fit in a page");
    assert!(!first.next_page_token.is_empty());
    let second = store
        .list_runs(&[], 10, &first.next_page_token)
        .await
        .unwrap();
    let mine: Vec<&str> = first
        .runs
        .iter()
        .chain(second.runs.iter())
        .map(|r| r.run_id.as_str())
        .filter(|id| id.starts_with(&p))
        .collect();
    assert_eq!(mine, [ids[2].as_str(), ids[1].as_str(), ids[0].as_str()]);
    // A page size past the largest is clamped, not an error.
    assert!(store.list_runs(&[], 100_000, "").await.is_ok());
}

#[tokio::test]
async fn sqlite_passes_the_run_store_suite() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("runs.db");
    let url = format!("sqlite://{}", path.display());
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    suite(&store).await;
    listing(&store).await;
    pages_are_bounded_in_bytes(&store).await;
    store.close().await;
    // Reopened, everything is there.
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    let mut runs = 0;
    let mut token = String::new();
    loop {
        let page = store.list_runs(&[], 0, &token).await.unwrap();
        runs += page.runs.len();
        if page.next_page_token.is_empty() {
            break;
        }
        token = page.next_page_token;
    }
    assert!(runs >= 11, "{runs}");
}

#[tokio::test]
async fn sqlite_in_memory_run_store_works_too() {
    let store = SqlMemoryBank::connect("sqlite::memory:").await.unwrap();
    suite(&store).await;
    listing(&store).await;
}

#[tokio::test]
async fn postgres_passes_the_run_store_suite() {
    let url = match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres://") || u.starts_with("postgresql://") => u,
        _ => {
            println!(
                "SKIPPED: postgres half of the run store suite (set DATABASE_URL=postgres://...; \
                 .ci/postgres.sh starts a throwaway server)"
            );
            return;
        }
    };
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    assert_eq!(store.dialect(), Dialect::Postgres);
    suite(&store).await;
    listing(&store).await;
}

/// A database of migration 4 (runs without submitters, states without `degraded`) is
/// migrated with every run and result kept, results with stop reason `error` counted as
/// failed, and takes the new state and columns afterwards.
#[tokio::test]
async fn a_run_store_of_migration_4_is_migrated_keeping_every_row() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}?mode=rwc", dir.path().join("old.db").display());
    migration_4_case(&url, tpmddn_memory::migrations::SQLITE).await;
}

/// The same on a fresh Postgres database (made beside the one `DATABASE_URL` names).
#[tokio::test]
async fn a_postgres_run_store_of_migration_4_is_migrated_keeping_every_row() {
    let url = match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres://") || u.starts_with("postgresql://") => u,
        _ => {
            println!("SKIPPED: postgres migration test (set DATABASE_URL=postgres://...)");
            return;
        }
    };
    sqlx::any::install_default_drivers();
    let name = unique("m4").replace('-', "_");
    let admin = sqlx::AnyPool::connect(&url).await.unwrap();
    sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
        .execute(&admin)
        .await
        .unwrap();
    let (base, _) = url.rsplit_once('/').unwrap();
    migration_4_case(
        &format!("{base}/{name}"),
        tpmddn_memory::migrations::POSTGRES,
    )
    .await;
}

async fn migration_4_case(url: &str, embedded: &[(i64, &'static str, &'static str)]) {
    use sqlx::migrate::{Migration, MigrationType, Migrator};
    let url = url.to_string();
    sqlx::any::install_default_drivers();
    {
        let pool = sqlx::AnyPool::connect(&url).await.unwrap();
        let old = Migrator::with_migrations(
            embedded[..4]
                .iter()
                .map(|&(version, description, sql)| {
                    Migration::new(
                        version,
                        description.into(),
                        MigrationType::Simple,
                        sqlx::SqlStr::from_static(sql),
                        false,
                    )
                })
                .collect(),
        );
        old.run(&pool).await.unwrap();
        for (id, state) in [("old-a", "running"), ("old-b", "succeeded")] {
            sqlx::query(
                "INSERT INTO runs (run_id, state, label, spec_json, request_json, \
                 episodes_json, episodes_total, created_ms) \
                 VALUES ($1, $2, 'l', '{}', '{}', '[\"e\"]', 2, 1)",
            )
            .bind(id)
            .bind(state)
            .execute(&pool)
            .await
            .unwrap();
        }
        for (repeat, stop) in [(0i64, "error"), (1, "all_done")] {
            sqlx::query(
                "INSERT INTO run_episodes (run_id, episode_id, repeat_index, ordinal, \
                 result_json, finished_ms) VALUES ('old-a', 'e', $1, $1, $2, 5)",
            )
            .bind(repeat)
            .bind(format!("{{\"record\":{{\"stop_reason\":\"{stop}\"}}}}"))
            .execute(&pool)
            .await
            .unwrap();
        }
        sqlx::query("UPDATE runs SET episodes_done = 2 WHERE run_id = 'old-a'")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    let a = store.get_run("old-a").await.unwrap();
    assert_eq!(a.state, RunState::Running);
    assert_eq!((a.episodes_done, a.episodes_failed), (2, 1));
    assert_eq!(a.submitter, "");
    let results = store.episode_results("old-a").await.unwrap();
    assert_eq!(
        results.iter().map(|r| r.failed).collect::<Vec<_>>(),
        [true, false]
    );
    assert_eq!(
        store.get_run("old-b").await.unwrap().state,
        RunState::Succeeded
    );
    // Listing order (by seq) is kept, and new runs come after the old ones.
    store.create_run(new_run("new-c", "")).await.unwrap();
    let page = store.list_runs(&[], 0, "").await.unwrap();
    let ids: Vec<&str> = page.runs.iter().map(|r| r.run_id.as_str()).collect();
    assert_eq!(ids, ["new-c", "old-b", "old-a"]);
    let (r, _) = store
        .set_run_state("old-a", RunState::Degraded, None, &[])
        .await
        .unwrap();
    assert_eq!(r.state, RunState::Degraded);
}
