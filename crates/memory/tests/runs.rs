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
    assert!(row.started_ms.is_none() && row.finished_ms.is_none());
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
}

#[tokio::test]
async fn sqlite_passes_the_run_store_suite() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("runs.db");
    let url = format!("sqlite://{}", path.display());
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    suite(&store).await;
    listing(&store).await;
    store.close().await;
    // Reopened, everything is there.
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    let page = store.list_runs(&[], 0, "").await.unwrap();
    assert!(page.runs.len() >= 8, "{}", page.runs.len());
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
