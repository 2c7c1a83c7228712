//! The submission store suite ([`SubmissionStore`]), run on both backends: SQLite always (a
//! real file), and Postgres when `DATABASE_URL` is a `postgres://` URL (`.ci/postgres.sh`
//! starts one); else the Postgres half prints SKIPPED. Ranking and tie-breaks are checked on
//! hand-made scores.

use std::time::{SystemTime, UNIX_EPOCH};

use tpmddn_core::leaderboard::{
    DeclaredColumns, EpisodeActions, NewSubmission, RankBy, ReplayStep, Scores, SubmissionOutcome,
    SubmissionRequest, SubmissionState, SubmissionStore,
};
use tpmddn_core::{Action, CoreError, ErrorKind};
use tpmddn_memory::{Dialect, SqlMemoryBank};

/// A prefix that no other run (or concurrent test) uses, for ids in a shared database.
fn unique(tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    format!("{tag}-{}-{nanos}", std::process::id())
}

fn new_submission(id: &str, split: &str) -> NewSubmission {
    NewSubmission {
        submission_id: id.into(),
        request: SubmissionRequest {
            participant: "team".into(),
            method: format!("method of {id}"),
            description: "a <description>".into(),
            split: split.into(),
            declared: DeclaredColumns {
                zero_shot: true,
                large_model_inference: false,
                explicit_history: true,
            },
            episodes: vec![
                EpisodeActions {
                    episode_id: "val-0000".into(),
                    steps: vec![
                        ReplayStep::act(Action::MoveAhead),
                        ReplayStep {
                            action: Action::Done,
                            subtask_index: Some(2),
                        },
                    ],
                },
                EpisodeActions {
                    episode_id: "val-0001".into(),
                    steps: vec![],
                },
            ],
        },
    }
}

fn scored(sr: f64, isr: f64, ispl: f64) -> SubmissionOutcome {
    SubmissionOutcome::Scored {
        scores: Scores {
            sr,
            isr,
            ispl,
            stl: (sr > 0.0).then_some(20.5),
        },
        metrics_json: format!(r#"{{"sr":{sr}}}"#),
        records_json: "[]".into(),
    }
}

async fn lifecycle(store: &SqlMemoryBank) {
    let p = unique(match store.dialect() {
        Dialect::Sqlite => "sqlite",
        Dialect::Postgres => "pg",
    });
    let id = format!("{p}-sub");
    let split = format!("{p}-split");
    let row = store
        .create_submission(new_submission(&id, &split))
        .await
        .unwrap();
    assert_eq!(row.state, SubmissionState::Pending);
    assert_eq!(row.episodes_submitted, 2);
    assert!(row.declared.zero_shot && !row.declared.large_model_inference);
    assert!(row.declared.explicit_history);
    assert!(row.scores.is_none() && row.scored_ms.is_none() && row.error.is_none());
    assert_eq!(row.metrics_json, "");
    assert_eq!(store.get_submission(&id).await.unwrap(), row);
    assert_eq!(
        store.submission_actions(&id).await.unwrap(),
        new_submission(&id, &split).request.episodes
    );
    assert_eq!(store.submission_records(&id).await.unwrap(), "");
    let dup = store
        .create_submission(new_submission(&id, &split))
        .await
        .unwrap_err();
    assert_eq!(dup.kind, ErrorKind::AlreadyExists, "{}", dup.message);
    let mut empty = new_submission(&format!("{p}-empty"), &split);
    empty.request.participant.clear();
    assert_eq!(
        store.create_submission(empty).await.unwrap_err().kind,
        ErrorKind::InvalidArgument
    );

    // Unfinished ones are found for resuming, oldest first.
    let other = format!("{p}-other");
    store
        .create_submission(new_submission(&other, &split))
        .await
        .unwrap();
    let (moved_row, moved) = store
        .set_submission_state(&id, SubmissionState::Scoring, &[SubmissionState::Pending])
        .await
        .unwrap();
    assert!(moved && moved_row.state == SubmissionState::Scoring);
    let (_, moved) = store
        .set_submission_state(&id, SubmissionState::Scoring, &[SubmissionState::Pending])
        .await
        .unwrap();
    assert!(!moved, "a move from a state it is not in does nothing");
    let unfinished: Vec<String> = store
        .submissions_in(&[SubmissionState::Pending, SubmissionState::Scoring])
        .await
        .unwrap()
        .into_iter()
        .map(|r| r.submission_id)
        .filter(|i| i.starts_with(&p))
        .collect();
    assert_eq!(unfinished, [id.clone(), other.clone()]);

    // Scored once; a second finish changes nothing.
    let (done, moved) = store
        .finish_submission(&id, scored(0.5, 0.75, 0.25))
        .await
        .unwrap();
    assert!(moved);
    assert_eq!(done.state, SubmissionState::Scored);
    assert_eq!(
        done.scores,
        Some(Scores {
            sr: 0.5,
            isr: 0.75,
            ispl: 0.25,
            stl: Some(20.5)
        })
    );
    assert_eq!(done.metrics_json, r#"{"sr":0.5}"#);
    assert!(done.scored_ms.is_some_and(|t| t >= done.submitted_ms));
    assert_eq!(store.submission_records(&id).await.unwrap(), "[]");
    let (again, moved) = store
        .finish_submission(
            &id,
            SubmissionOutcome::Rejected {
                error: CoreError::internal("late"),
            },
        )
        .await
        .unwrap();
    assert!(!moved);
    assert_eq!(again, done);

    // Rejected: an error, no scores, not listed.
    let (rejected, moved) = store
        .finish_submission(
            &other,
            SubmissionOutcome::Rejected {
                error: CoreError::not_found("no dataset split \"val\""),
            },
        )
        .await
        .unwrap();
    assert!(moved);
    assert_eq!(rejected.state, SubmissionState::Rejected);
    assert!(rejected.scores.is_none());
    // The kind is kept with the message.
    assert_eq!(
        rejected.error,
        Some(CoreError::not_found("no dataset split \"val\""))
    );
    let board = store.leaderboard(&split, RankBy::Sr, 0, "").await.unwrap();
    let listed: Vec<&str> = board
        .entries
        .iter()
        .map(|e| e.submission.submission_id.as_str())
        .collect();
    assert_eq!(listed, [id.as_str()]);

    // Out-of-range scores are refused; unknown ids are NotFound everywhere.
    let third = format!("{p}-third");
    store
        .create_submission(new_submission(&third, &split))
        .await
        .unwrap();
    assert_eq!(
        store
            .finish_submission(&third, scored(1.5, 0.0, 0.0))
            .await
            .unwrap_err()
            .kind,
        ErrorKind::InvalidArgument
    );
    let nope = format!("{p}-nope");
    assert_eq!(
        store.get_submission(&nope).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(
        store.submission_actions(&nope).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(
        store.submission_records(&nope).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(
        store
            .set_submission_state(&nope, SubmissionState::Scoring, &[])
            .await
            .unwrap_err()
            .kind,
        ErrorKind::NotFound
    );
    assert_eq!(
        store
            .finish_submission(&nope, scored(0.0, 0.0, 0.0))
            .await
            .unwrap_err()
            .kind,
        ErrorKind::NotFound
    );
}

/// Ranking on hand-made scores: by the measure, ties by ISPL, then the earlier submission;
/// pages follow the same order; other splits and unscored submissions are not listed.
async fn ranking(store: &SqlMemoryBank) {
    let p = unique("rank");
    let split = format!("{p}-split");
    // (name, sr, isr, ispl), in submission order.
    let table = [
        ("a", 0.5, 0.60, 0.20),
        ("b", 0.5, 0.90, 0.40), // a's SR, better ISPL
        ("c", 0.7, 0.10, 0.10), // best SR, worst ISR
        ("d", 0.5, 0.60, 0.20), // a's twin, submitted later
        ("e", 0.0, 0.95, 0.05),
    ];
    for (name, sr, isr, ispl) in table {
        let id = format!("{p}-{name}");
        store
            .create_submission(new_submission(&id, &split))
            .await
            .unwrap();
        store
            .finish_submission(&id, scored(sr, isr, ispl))
            .await
            .unwrap();
        // Distinct submission times, so "earlier" is by time, not only by id.
        tokio::time::sleep(std::time::Duration::from_millis(3)).await;
    }
    // Not listed: pending, and another split's.
    store
        .create_submission(new_submission(&format!("{p}-pending"), &split))
        .await
        .unwrap();
    let elsewhere = format!("{p}-elsewhere");
    store
        .create_submission(new_submission(&elsewhere, &format!("{split}-2")))
        .await
        .unwrap();
    store
        .finish_submission(&elsewhere, scored(1.0, 1.0, 1.0))
        .await
        .unwrap();

    let split_name = split.as_str();
    let names = |rank_by: RankBy, page_size: u32| async move {
        let mut out = Vec::new();
        let mut token = String::new();
        loop {
            let page = store
                .leaderboard(split_name, rank_by, page_size, &token)
                .await
                .unwrap();
            for e in &page.entries {
                assert_eq!(e.rank as usize, out.len() + 1);
                let id = &e.submission.submission_id;
                out.push(id[id.len() - 1..].to_string());
            }
            if page.next_page_token.is_empty() {
                break;
            }
            token = page.next_page_token;
        }
        out
    };
    assert_eq!(names(RankBy::Sr, 0).await, ["c", "b", "a", "d", "e"]);
    assert_eq!(names(RankBy::Sr, 2).await, ["c", "b", "a", "d", "e"]);
    assert_eq!(names(RankBy::Isr, 0).await, ["e", "b", "a", "d", "c"]);
    assert_eq!(names(RankBy::Ispl, 1).await, ["b", "a", "d", "c", "e"]);

    // The database's order is the core's comparator.
    let page = store.leaderboard(&split, RankBy::Isr, 0, "").await.unwrap();
    let mut rows: Vec<_> = page.entries.iter().map(|e| e.submission.clone()).collect();
    let listed = rows.clone();
    rows.sort_by(|x, y| RankBy::Isr.compare(x, y));
    assert_eq!(rows, listed);

    assert!(
        store
            .leaderboard("no-such-split", RankBy::Sr, 0, "")
            .await
            .unwrap()
            .entries
            .is_empty()
    );
    assert_eq!(
        store
            .leaderboard(&split, RankBy::Sr, 0, "nonsense")
            .await
            .unwrap_err()
            .kind,
        ErrorKind::InvalidArgument
    );
}

#[tokio::test]
async fn sqlite_passes_the_submission_store_suite() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("leaderboard.db").display());
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    lifecycle(&store).await;
    ranking(&store).await;
    store.close().await;
    // Reopened, everything is there.
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    assert!(store.submissions_in(&[]).await.unwrap().len() >= 10);
}

#[tokio::test]
async fn postgres_passes_the_submission_store_suite() {
    let url = match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres://") || u.starts_with("postgresql://") => u,
        _ => {
            println!(
                "SKIPPED: postgres half of the submission store suite (set \
                 DATABASE_URL=postgres://...; .ci/postgres.sh starts a throwaway server)"
            );
            return;
        }
    };
    let store = SqlMemoryBank::connect(&url).await.unwrap();
    assert_eq!(store.dialect(), Dialect::Postgres);
    lifecycle(&store).await;
    ranking(&store).await;
}
