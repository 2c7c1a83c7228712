//! The Arena's stores ([`ParticipantStore`], [`EvaluationStore`]), run on both backends: SQLite
//! always (a real file), and Postgres when `DATABASE_URL` is a `postgres://` URL
//! (`.ci/postgres.sh` starts one); else the Postgres half prints SKIPPED. Names and ids carry a
//! prefix of their own, so a shared database may hold others.

use std::time::{SystemTime, UNIX_EPOCH};

use tpmddn_core::ErrorKind;
use tpmddn_core::arena::{
    EvaluationEpisodeRow, EvaluationRow, EvaluationStore, ParticipantStore, new_token, token_hash,
};
use tpmddn_memory::{Dialect, SqlMemoryBank};

/// A prefix that no other run (or concurrent test) uses, for names in a shared database.
fn unique(store: &SqlMemoryBank, tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let dialect = match store.dialect() {
        Dialect::Sqlite => "sqlite",
        Dialect::Postgres => "pg",
    };
    format!("{dialect}-{tag}-{}-{nanos}", std::process::id())
}

async fn participants(store: &SqlMemoryBank) {
    let p = unique(store, "participants");
    let (alice, bob) = (format!("{p}-alice"), format!("{p}-bob"));
    let (alice_token, bob_token) = (new_token().unwrap(), new_token().unwrap());

    // Added out of order, listed by name.
    let b = store
        .add_participant(&bob, &token_hash(&bob_token), 2_000)
        .await
        .unwrap();
    assert_eq!(
        (b.name.as_str(), b.created_ms, b.revoked_ms),
        (&*bob, 2_000, None)
    );
    store
        .add_participant(&alice, &token_hash(&alice_token), 1_000)
        .await
        .unwrap();
    let listed: Vec<_> = store
        .list_participants()
        .await
        .unwrap()
        .into_iter()
        .filter(|x| x.name.starts_with(&p))
        .collect();
    let names: Vec<&str> = listed.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, [alice.as_str(), bob.as_str()]);
    assert_eq!(listed[1], b);

    // Each token authenticates its own participant and no other; an unknown one nobody.
    assert_eq!(
        store
            .participant_for_token(&token_hash(&alice_token))
            .await
            .unwrap()
            .as_deref(),
        Some(alice.as_str())
    );
    assert_eq!(
        store
            .participant_for_token(&token_hash(&bob_token))
            .await
            .unwrap()
            .as_deref(),
        Some(bob.as_str())
    );
    let stranger = new_token().unwrap();
    assert_eq!(
        store
            .participant_for_token(&token_hash(&stranger))
            .await
            .unwrap(),
        None
    );
    // The token itself (not its hash) authenticates nobody.
    assert_eq!(
        store.participant_for_token(&alice_token).await.unwrap(),
        None
    );

    // A taken name, or a taken hash, is AlreadyExists and changes nothing.
    let dup = store
        .add_participant(&alice, &token_hash(&stranger), 3_000)
        .await
        .unwrap_err();
    assert_eq!(dup.kind, ErrorKind::AlreadyExists, "{}", dup.message);
    assert!(dup.message.contains(&alice), "{}", dup.message);
    let dup_hash = store
        .add_participant(&format!("{p}-carol"), &token_hash(&alice_token), 3_000)
        .await
        .unwrap_err();
    assert_eq!(
        dup_hash.kind,
        ErrorKind::AlreadyExists,
        "{}",
        dup_hash.message
    );
    assert_eq!(
        store
            .participant_for_token(&token_hash(&stranger))
            .await
            .unwrap(),
        None
    );

    // Names are checked; a bad one stores nothing.
    let bidi = format!("{p}-evil\u{202E}");
    let e = store
        .add_participant(&bidi, &token_hash(&stranger), 3_000)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);
    let e = store
        .add_participant(&format!("{p}-dave"), "not a hash", 3_000)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);

    // Revoked: the token no longer authenticates, the name stays listed and taken; revoking
    // again keeps the first time.
    let revoked = store.revoke_participant(&alice, 5_000).await.unwrap();
    assert_eq!(revoked.revoked_ms, Some(5_000));
    assert_eq!(revoked.created_ms, 1_000);
    assert_eq!(
        store
            .participant_for_token(&token_hash(&alice_token))
            .await
            .unwrap(),
        None
    );
    assert_eq!(
        store
            .participant_for_token(&token_hash(&bob_token))
            .await
            .unwrap()
            .as_deref(),
        Some(bob.as_str())
    );
    let again = store.revoke_participant(&alice, 9_000).await.unwrap();
    assert_eq!(again.revoked_ms, Some(5_000));
    let listed = store.list_participants().await.unwrap();
    let a = listed.iter().find(|x| x.name == alice).unwrap();
    assert_eq!(a.revoked_ms, Some(5_000));
    let taken = store
        .add_participant(&alice, &token_hash(&new_token().unwrap()), 9_000)
        .await
        .unwrap_err();
    assert_eq!(taken.kind, ErrorKind::AlreadyExists, "{}", taken.message);

    let missing = store
        .revoke_participant(&format!("{p}-nobody"), 9_000)
        .await
        .unwrap_err();
    assert_eq!(missing.kind, ErrorKind::NotFound, "{}", missing.message);
}

fn evaluation_row(id: &str, participant: &str) -> EvaluationRow {
    EvaluationRow {
        evaluation_id: id.into(),
        participant: participant.into(),
        agent_name: "random walker".into(),
        phase: "val".into(),
        split: "val".into(),
        episode_ids: vec!["val-0003".into(), "val-0001".into(), "val-0002".into()],
        created_ms: 10_000,
        metrics_json: None,
        finished_ms: None,
    }
}

fn episode(index: u32, episode_id: &str) -> EvaluationEpisodeRow {
    EvaluationEpisodeRow {
        index,
        episode_id: episode_id.into(),
        record_json: format!(r#"{{"episode_id":"{episode_id}","actions":["MoveAhead","Done"]}}"#),
    }
}

async fn evaluations(store: &SqlMemoryBank) {
    let p = unique(store, "evaluations");
    let id = format!("ev-{p}");
    let row = evaluation_row(&id, "team");
    store.create_evaluation(&row).await.unwrap();
    assert_eq!(store.evaluation(&id).await.unwrap(), Some(row.clone()));
    assert!(store.evaluation_episodes(&id).await.unwrap().is_empty());
    let dup = store.create_evaluation(&row).await.unwrap_err();
    assert_eq!(dup.kind, ErrorKind::AlreadyExists, "{}", dup.message);

    // Recorded out of order, read by index.
    store
        .record_evaluation_episode(&id, &episode(2, "val-0002"))
        .await
        .unwrap();
    store
        .record_evaluation_episode(&id, &episode(0, "val-0003"))
        .await
        .unwrap();
    let repeated = store
        .record_evaluation_episode(&id, &episode(2, "val-0002"))
        .await
        .unwrap_err();
    assert_eq!(
        repeated.kind,
        ErrorKind::AlreadyExists,
        "{}",
        repeated.message
    );
    let stored = store.evaluation_episodes(&id).await.unwrap();
    assert_eq!(stored, [episode(0, "val-0003"), episode(2, "val-0002")]);

    let unknown = format!("ev-{p}-unknown");
    let e = store
        .record_evaluation_episode(&unknown, &episode(0, "val-0003"))
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound, "{}", e.message);
    assert!(
        store
            .evaluation_episodes(&unknown)
            .await
            .unwrap()
            .is_empty()
    );
    let e = store
        .finish_evaluation(&unknown, "{}", 20_000)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound, "{}", e.message);
    assert_eq!(store.evaluation(&unknown).await.unwrap(), None);

    // Finished once; a second finish keeps the first aggregate and time.
    store
        .record_evaluation_episode(&id, &episode(1, "val-0001"))
        .await
        .unwrap();
    store
        .finish_evaluation(&id, r#"{"sr":0.5}"#, 20_000)
        .await
        .unwrap();
    store
        .finish_evaluation(&id, r#"{"sr":1.0}"#, 30_000)
        .await
        .unwrap();
    let done = store.evaluation(&id).await.unwrap().unwrap();
    assert_eq!(done.metrics_json.as_deref(), Some(r#"{"sr":0.5}"#));
    assert_eq!(done.finished_ms, Some(20_000));
    assert_eq!(done.episode_ids, row.episode_ids);
    let indices: Vec<u32> = store
        .evaluation_episodes(&id)
        .await
        .unwrap()
        .iter()
        .map(|e| e.index)
        .collect();
    assert_eq!(indices, [0, 1, 2]);

    // Another evaluation's episodes are its own.
    let other = format!("ev-{p}-other");
    store
        .create_evaluation(&evaluation_row(&other, "team"))
        .await
        .unwrap();
    store
        .record_evaluation_episode(&other, &episode(2, "val-0002"))
        .await
        .unwrap();
    assert_eq!(store.evaluation_episodes(&other).await.unwrap().len(), 1);
    assert_eq!(store.evaluation_episodes(&id).await.unwrap().len(), 3);

    // Bad input stores nothing.
    let mut bad = evaluation_row(&format!("ev-{p}-bad"), "team");
    bad.agent_name = "agent\u{202E}".into();
    let e = store.create_evaluation(&bad).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);
    assert_eq!(store.evaluation(&bad.evaluation_id).await.unwrap(), None);
}

#[tokio::test]
async fn sqlite_passes_the_arena_store_suite() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("arena.db").display());
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    participants(&store).await;
    evaluations(&store).await;
    let before = store.list_participants().await.unwrap();
    store.close().await;
    // Reopened, everything is there.
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    assert_eq!(store.list_participants().await.unwrap(), before);
}

#[tokio::test]
async fn postgres_passes_the_arena_store_suite() {
    let url = match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres://") || u.starts_with("postgresql://") => u,
        _ => {
            println!(
                "SKIPPED: postgres half of the arena store suite (set \
                 DATABASE_URL=postgres://...; .ci/postgres.sh starts a throwaway server)"
            );
            return;
        }
    };
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    assert_eq!(store.dialect(), Dialect::Postgres);
    participants(&store).await;
    evaluations(&store).await;
}
