//! The memory-bank suite, run on both backends: SQLite always (a real file in WAL mode), and
//! Postgres when `DATABASE_URL` is a `postgres://` URL (`.ci/postgres.sh` starts one); else the
//! Postgres half prints SKIPPED.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tpmddn_core::memory::{
    EpisodeMemory, MapCommit, MapLayer, MapUpdate, MemoryBank, NewEpisode, ObjectMemory,
    ObjectMemoryEntry, ReasonerCallRecord, ReasonerMemory, SubtaskRecord, TargetFeedback,
    TargetMemory, TargetMemoryEntry, TrajectoryMemory, TrajectoryStep,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, ErrorKind};
use tpmddn_memory::{Dialect, SqlMemoryBank};

/// A prefix that no other run (or concurrent test) uses, for episode ids in a shared database.
fn unique(tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    format!("{tag}-{}-{nanos}", std::process::id())
}

fn episode(id: &str) -> NewEpisode {
    NewEpisode {
        episode_id: id.to_string(),
        house_id: "gen-v1-7".into(),
        instruction: "Set up a cozy corner with seating and media devices".into(),
    }
}

fn object(id: u64, class: &str, x: f64) -> ObjectMemoryEntry {
    ObjectMemoryEntry {
        object_id: id,
        object_class: class.into(),
        center_xz: [x, 2.0],
        bbox_xz: [x - 0.5, 1.5, x + 0.5, 2.5],
        center_y: 0.4,
        score: 0.9,
        observations: 1,
        first_seen_step: 3,
        last_seen_step: 3,
    }
}

fn layer(name: &str, fill: u8) -> MapLayer {
    MapLayer {
        name: name.into(),
        cols: 4,
        rows: 3,
        cell_m: 0.1,
        origin_xz: [-0.2, 0.5],
        cell_bytes: 1,
        data: vec![fill; 12],
    }
}

fn subtasks(n: u32) -> Vec<SubtaskRecord> {
    (0..n)
        .map(|i| SubtaskRecord {
            index: i,
            text: format!("subtask {i} with a preference"),
            requirement: format!("subtask {i}"),
            preference: "with a preference".into(),
            candidate_types: vec!["Sofa".into(), "ArmChair".into()],
            done: false,
            status_step: None,
        })
        .collect()
}

async fn committed(
    bank: &dyn MemoryBank,
    id: &str,
    update: MapUpdate,
) -> (u64, Vec<ObjectMemoryEntry>) {
    match bank.commit_map(id, update).await.unwrap() {
        MapCommit::Committed { revision, objects } => (revision, objects),
        other => panic!("expected a commit, got {other:?}"),
    }
}

/// Every port, on one backend.
async fn suite(bank: &SqlMemoryBank) {
    let prefix = unique(match bank.dialect() {
        Dialect::Sqlite => "sqlite",
        Dialect::Postgres => "pg",
    });
    episodes_and_unknown_ids(bank, &prefix).await;
    subtasks_and_status(bank, &prefix).await;
    object_memory_and_layers(bank, &prefix).await;
    targets_trajectory_reasoner(bank, &prefix).await;
    concurrent_commits_conflict(bank, &prefix).await;
    delete_forgets_everything(bank, &prefix).await;
}

async fn episodes_and_unknown_ids(bank: &SqlMemoryBank, prefix: &str) {
    let id = format!("{prefix}-e");
    let rec = bank.create_episode(episode(&id)).await.unwrap();
    assert_eq!(rec.map_revision, 0);
    let got = bank.episode(&id).await.unwrap();
    assert_eq!(got, rec);
    let dup = bank.create_episode(episode(&id)).await.unwrap_err();
    assert_eq!(dup.kind, ErrorKind::AlreadyExists, "{}", dup.message);
    assert_eq!(
        bank.create_episode(episode("")).await.unwrap_err().kind,
        ErrorKind::InvalidArgument
    );

    // Every method on an unknown episode is NotFound and writes nothing.
    let ghost = format!("{prefix}-ghost");
    let nf = |r: Result<(), tpmddn_core::CoreError>, what: &str| {
        let e = r.expect_err(what);
        assert_eq!(e.kind, ErrorKind::NotFound, "{what}: {}", e.message);
        assert!(e.message.contains("ghost"), "{what}: {}", e.message);
    };
    nf(bank.episode(&ghost).await.map(|_| ()), "episode");
    nf(bank.delete_episode(&ghost).await, "delete_episode");
    nf(bank.set_subtasks(&ghost, subtasks(2)).await, "set_subtasks");
    nf(bank.subtasks(&ghost).await.map(|_| ()), "subtasks");
    nf(
        bank.set_subtask_status(&ghost, 0, true, 1)
            .await
            .map(|_| ()),
        "set_subtask_status",
    );
    nf(bank.objects(&ghost, &[]).await.map(|_| ()), "objects");
    nf(bank.map_snapshot(&ghost).await.map(|_| ()), "map_snapshot");
    nf(bank.map_layers(&ghost, &[]).await.map(|_| ()), "map_layers");
    nf(
        bank.commit_map(
            &ghost,
            MapUpdate {
                expected_revision: 0,
                objects: vec![object(0, "Sofa", 1.0)],
                layers: vec![layer("floor_hits", 1)],
                removed: vec![],
            },
        )
        .await
        .map(|_| ()),
        "commit_map",
    );
    nf(bank.reset_map(&ghost).await.map(|_| ()), "reset_map");
    let target = TargetMemoryEntry {
        target_object: "Sofa".into(),
        object_id: None,
        position_xz: [1.0, 2.0],
        feedback: TargetFeedback::Success,
        subtask_index: 0,
        step: 1,
    };
    nf(
        bank.record_target(&ghost, target).await.map(|_| ()),
        "record_target",
    );
    nf(bank.targets(&ghost).await.map(|_| ()), "targets");
    let step = TrajectoryStep {
        step: 1,
        action: Action::MoveAhead,
        feedback: ActionFeedback::Success,
        pose: AgentPose::new(1.0, 1.0, 0.0),
    };
    nf(bank.record_step(&ghost, step).await, "record_step");
    nf(bank.trajectory(&ghost).await.map(|_| ()), "trajectory");
    nf(
        bank.record_reasoner_call(&ghost, call(1)).await.map(|_| ()),
        "record_reasoner_call",
    );
    nf(
        bank.reasoner_calls(&ghost).await.map(|_| ()),
        "reasoner_calls",
    );
    // ...and none of those created the episode.
    assert_eq!(
        bank.episode(&ghost).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
}

async fn subtasks_and_status(bank: &SqlMemoryBank, prefix: &str) {
    let id = format!("{prefix}-s");
    bank.create_episode(episode(&id)).await.unwrap();
    assert!(bank.subtasks(&id).await.unwrap().is_empty());
    bank.set_subtasks(&id, subtasks(3)).await.unwrap();
    let s = bank.subtasks(&id).await.unwrap();
    assert_eq!(s, subtasks(3));
    let done = bank.set_subtask_status(&id, 1, true, 42).await.unwrap();
    assert!(done.done);
    assert_eq!(done.status_step, Some(42));
    let s = bank.subtasks(&id).await.unwrap();
    assert_eq!(
        s.iter().map(|s| s.done).collect::<Vec<_>>(),
        [false, true, false]
    );
    let e = bank.set_subtask_status(&id, 7, true, 43).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
    // Bad indexes: rejected, the list unchanged.
    let mut bad = subtasks(2);
    bad[1].index = 5;
    assert_eq!(
        bank.set_subtasks(&id, bad).await.unwrap_err().kind,
        ErrorKind::InvalidArgument
    );
    assert_eq!(bank.subtasks(&id).await.unwrap().len(), 3);
}

async fn object_memory_and_layers(bank: &SqlMemoryBank, prefix: &str) {
    let id = format!("{prefix}-m");
    bank.create_episode(episode(&id)).await.unwrap();
    let snap = bank.map_snapshot(&id).await.unwrap();
    assert_eq!(
        (snap.revision, snap.objects.len(), snap.layers.len()),
        (0, 0, 0)
    );

    let (rev, objs) = committed(
        bank,
        &id,
        MapUpdate {
            expected_revision: 0,
            objects: vec![object(0, "Sofa", 1.0), object(0, "Television", 3.0)],
            layers: vec![layer("floor_hits", 1), layer("obstacle_hits", 2)],
            removed: vec![],
        },
    )
    .await;
    assert_eq!(rev, 1);
    assert_eq!(objs.iter().map(|o| o.object_id).collect::<Vec<_>>(), [1, 2]);

    // A stale revision: Conflict, nothing written.
    let stale = bank
        .commit_map(
            &id,
            MapUpdate {
                expected_revision: 0,
                objects: vec![object(0, "Bed", 5.0)],
                layers: vec![],
                removed: vec![],
            },
        )
        .await
        .unwrap();
    assert_eq!(
        stale,
        MapCommit::Conflict {
            current_revision: 1
        }
    );
    assert_eq!(bank.objects(&id, &[]).await.unwrap().len(), 2);

    // Update object 1, add one: the new one gets id 3.
    let mut sofa = object(1, "Sofa", 1.2);
    sofa.observations = 4;
    sofa.last_seen_step = 9;
    let (rev, objs) = committed(
        bank,
        &id,
        MapUpdate {
            expected_revision: 1,
            objects: vec![sofa.clone(), object(0, "ArmChair", 6.0)],
            layers: vec![layer("floor_hits", 7)],
            removed: vec![],
        },
    )
    .await;
    assert_eq!(rev, 2);
    assert_eq!(objs[1].object_id, 3);
    let all = bank.objects(&id, &[]).await.unwrap();
    assert_eq!(all.len(), 3);
    assert_eq!(all[0], sofa);
    let tv = bank.objects(&id, &["television".into()]).await.unwrap();
    assert_eq!(tv.len(), 1);
    assert_eq!(tv[0].object_id, 2);

    // Updating an object that does not exist fails mid-transaction: all of it rolls back.
    let e = bank
        .commit_map(
            &id,
            MapUpdate {
                expected_revision: 2,
                objects: vec![object(0, "Plant", 8.0), object(99, "Lamp", 9.0)],
                layers: vec![layer("floor_hits", 9)],
                removed: vec![],
            },
        )
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound, "{}", e.message);
    let snap = bank.map_snapshot(&id).await.unwrap();
    assert_eq!(snap.revision, 2);
    assert_eq!(snap.objects.len(), 3);
    assert_eq!(snap.layers.len(), 2);
    assert_eq!(snap.layers[0].name, "floor_hits");
    assert_eq!(snap.layers[0].data, vec![7; 12]);
    assert_eq!(snap.layers[1].data, vec![2; 12]);

    // Malformed input: rejected before anything is written.
    let mut short = layer("floor_hits", 1);
    short.data.pop();
    let mut nan = object(0, "Sofa", 1.0);
    nan.center_xz[0] = f64::NAN;
    for update in [
        MapUpdate {
            expected_revision: 2,
            objects: vec![],
            layers: vec![short],
            removed: vec![],
        },
        MapUpdate {
            expected_revision: 2,
            objects: vec![nan],
            layers: vec![],
            removed: vec![],
        },
    ] {
        let e = bank.commit_map(&id, update).await.unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);
    }
    assert_eq!(bank.map_snapshot(&id).await.unwrap(), snap);

    let only = bank
        .map_layers(&id, &["obstacle_hits".into()])
        .await
        .unwrap();
    assert_eq!(only.len(), 1);
    assert_eq!(only[0], layer("obstacle_hits", 2));

    // Removing merged objects: an unknown id rolls the whole commit back.
    let e = bank
        .commit_map(
            &id,
            MapUpdate {
                expected_revision: 2,
                objects: vec![object(2, "Television", 3.3)],
                layers: vec![],
                removed: vec![3, 77],
            },
        )
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound, "{}", e.message);
    assert_eq!(bank.map_snapshot(&id).await.unwrap(), snap);
    let (rev, _) = committed(
        bank,
        &id,
        MapUpdate {
            expected_revision: 2,
            objects: vec![object(2, "Television", 3.3)],
            layers: vec![],
            removed: vec![3],
        },
    )
    .await;
    assert_eq!(rev, 3);
    let ids: Vec<u64> = bank
        .objects(&id, &[])
        .await
        .unwrap()
        .iter()
        .map(|o| o.object_id)
        .collect();
    assert_eq!(ids, [1, 2]);
    assert_eq!(bank.reset_map(&id).await.unwrap(), 2);
    let snap = bank.map_snapshot(&id).await.unwrap();
    assert_eq!(
        (snap.revision, snap.objects.len(), snap.layers.len()),
        (4, 0, 0)
    );
    // Ids keep increasing after a reset (never reused within the episode).
    let (_, objs) = committed(
        bank,
        &id,
        MapUpdate {
            expected_revision: 4,
            objects: vec![object(0, "Sofa", 1.0)],
            layers: vec![],
            removed: vec![],
        },
    )
    .await;
    assert_eq!(objs[0].object_id, 4);
}

fn call(step: u32) -> ReasonerCallRecord {
    ReasonerCallRecord {
        module: "LocateLLM".into(),
        backend: "scripted".into(),
        model: "test".into(),
        prompt: "Where is a sofa? «unicode» 'quotes'".into(),
        response: "{\"target\": \"Sofa\"}".into(),
        prompt_tokens: 120,
        completion_tokens: 8,
        latency_s: 0.25,
        step,
    }
}

async fn targets_trajectory_reasoner(bank: &SqlMemoryBank, prefix: &str) {
    let id = format!("{prefix}-t");
    bank.create_episode(episode(&id)).await.unwrap();
    let feedbacks = [
        TargetFeedback::Success,
        TargetFeedback::Obstructed,
        TargetFeedback::OutOfBounds,
        TargetFeedback::OtherFailure("no path to the target".into()),
    ];
    let mut seqs = Vec::new();
    for (i, f) in feedbacks.iter().enumerate() {
        let entry = TargetMemoryEntry {
            target_object: "Sofa".into(),
            object_id: (i % 2 == 0).then_some(i as u64 + 1),
            position_xz: [i as f64, -1.5],
            feedback: f.clone(),
            subtask_index: 1,
            step: 10 + i as u32,
        };
        seqs.push(bank.record_target(&id, entry).await.unwrap());
    }
    assert!(seqs.windows(2).all(|w| w[0] < w[1]));
    let targets = bank.targets(&id).await.unwrap();
    assert_eq!(
        targets
            .iter()
            .map(|t| t.feedback.clone())
            .collect::<Vec<_>>(),
        feedbacks
    );
    assert_eq!(targets[3].feedback.label(), "no path to the target");
    assert_eq!(targets[2].feedback.label(), "Out-of-Bounds");
    assert_eq!(targets[0].object_id, Some(1));
    assert_eq!(targets[1].object_id, None);

    for s in [2u32, 1, 3] {
        bank.record_step(
            &id,
            TrajectoryStep {
                step: s,
                action: Action::ALL[s as usize],
                feedback: ActionFeedback::Obstructed,
                pose: AgentPose::new(f64::from(s), 0.5, 30.0 * f64::from(s)),
            },
        )
        .await
        .unwrap();
    }
    let dup = bank
        .record_step(
            &id,
            TrajectoryStep {
                step: 2,
                action: Action::Done,
                feedback: ActionFeedback::Success,
                pose: AgentPose::new(0.0, 0.0, 0.0),
            },
        )
        .await
        .unwrap_err();
    assert_eq!(dup.kind, ErrorKind::AlreadyExists);
    let traj = bank.trajectory(&id).await.unwrap();
    assert_eq!(traj.iter().map(|s| s.step).collect::<Vec<_>>(), [1, 2, 3]);
    assert_eq!(traj[1].action, Action::ALL[2]);
    assert_eq!(traj[2].pose.yaw_deg, 90.0);

    bank.record_reasoner_call(&id, call(1)).await.unwrap();
    bank.record_reasoner_call(&id, call(2)).await.unwrap();
    let calls = bank.reasoner_calls(&id).await.unwrap();
    assert_eq!(calls, vec![call(1), call(2)]);
    let key = format!("{prefix}-key");
    assert_eq!(bank.cached_answer(&key).await.unwrap(), None);
    bank.cache_answer(&key, "first").await.unwrap();
    bank.cache_answer(&key, "second").await.unwrap();
    assert_eq!(
        bank.cached_answer(&key).await.unwrap().as_deref(),
        Some("second")
    );
}

async fn concurrent_commits_conflict(bank: &SqlMemoryBank, prefix: &str) {
    let id = format!("{prefix}-c");
    bank.create_episode(episode(&id)).await.unwrap();
    let update = |x: f64| MapUpdate {
        expected_revision: 0,
        objects: vec![object(0, "Sofa", x)],
        layers: vec![layer("floor_hits", x as u8)],
        removed: vec![],
    };
    let (a, b) = tokio::join!(
        bank.commit_map(&id, update(1.0)),
        bank.commit_map(&id, update(2.0))
    );
    let outcomes = [a.unwrap(), b.unwrap()];
    let committed = outcomes
        .iter()
        .filter(|o| matches!(o, MapCommit::Committed { .. }))
        .count();
    assert_eq!(committed, 1, "{outcomes:?}");
    assert!(outcomes.contains(&MapCommit::Conflict {
        current_revision: 1
    }));
    let snap = bank.map_snapshot(&id).await.unwrap();
    assert_eq!(snap.objects.len(), 1);
    assert_eq!(snap.layers[0].data[0] as f64, snap.objects[0].center_xz[0]);
}

async fn delete_forgets_everything(bank: &SqlMemoryBank, prefix: &str) {
    let id = format!("{prefix}-d");
    bank.create_episode(episode(&id)).await.unwrap();
    bank.set_subtasks(&id, subtasks(2)).await.unwrap();
    committed(
        bank,
        &id,
        MapUpdate {
            expected_revision: 0,
            objects: vec![object(0, "Sofa", 1.0)],
            layers: vec![layer("floor_hits", 1)],
            removed: vec![],
        },
    )
    .await;
    bank.record_reasoner_call(&id, call(1)).await.unwrap();
    bank.delete_episode(&id).await.unwrap();
    assert_eq!(
        bank.objects(&id, &[]).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    bank.create_episode(episode(&id)).await.unwrap();
    assert!(bank.objects(&id, &[]).await.unwrap().is_empty());
    assert!(bank.subtasks(&id).await.unwrap().is_empty());
    assert!(bank.map_layers(&id, &[]).await.unwrap().is_empty());
    assert!(bank.reasoner_calls(&id).await.unwrap().is_empty());
}

#[tokio::test]
async fn sqlite_passes_the_memory_bank_suite() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.db");
    let url = format!("sqlite://{}", path.display());
    let bank = SqlMemoryBank::connect(&url).await.unwrap();
    assert_eq!(bank.dialect(), Dialect::Sqlite);
    suite(&bank).await;
    // WAL mode: the write-ahead log sits beside the file.
    assert!(dir.path().join("memory.db-wal").exists(), "no WAL file");
    bank.close().await;

    // Reopening finds everything (and re-running the migrations is a no-op).
    let bank = SqlMemoryBank::connect(&url).await.unwrap();
    let id = "reopen";
    bank.create_episode(episode(id)).await.unwrap();
    bank.close().await;
    let bank = SqlMemoryBank::connect(path.to_str().unwrap())
        .await
        .unwrap();
    assert_eq!(bank.episode(id).await.unwrap().episode_id, id);
}

#[tokio::test]
async fn sqlite_in_memory_works_too() {
    let bank = SqlMemoryBank::connect("sqlite::memory:").await.unwrap();
    suite(&bank).await;
}

#[tokio::test]
async fn postgres_passes_the_memory_bank_suite() {
    let url = match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres://") || u.starts_with("postgresql://") => u,
        _ => {
            println!(
                "SKIPPED: postgres half of the memory-bank suite (set DATABASE_URL=postgres://...; \
                 .ci/postgres.sh starts a throwaway server)"
            );
            return;
        }
    };
    let bank = SqlMemoryBank::connect(&url).await.unwrap();
    assert_eq!(bank.dialect(), Dialect::Postgres);
    suite(&bank).await;
    // A second bank on the same database (another replica) migrates as a no-op and sees it.
    let other = SqlMemoryBank::connect(&url).await.unwrap();
    let id = unique("pg-replica");
    bank.create_episode(episode(&id)).await.unwrap();
    assert_eq!(other.episode(&id).await.unwrap().episode_id, id);
}

#[test]
fn bad_urls_are_clear_errors() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let e = rt
        .block_on(SqlMemoryBank::connect("mysql://localhost/x"))
        .unwrap_err();
    assert!(e.to_string().contains("expected sqlite://"), "{e}");
    let e = tpmddn_core::CoreError::from(e);
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    let e = rt
        .block_on(SqlMemoryBank::connect(
            "postgres://nobody:secret@127.0.0.1:1/none",
        ))
        .unwrap_err();
    assert!(!e.to_string().contains("secret"), "{e}");
    assert_eq!(tpmddn_core::CoreError::from(e).kind, ErrorKind::Unavailable);
}

// ---------------------------------------------------------------------------------------------
// Crash safety: a process killed in the middle of a commit loses nothing already committed and
// leaves no part of the interrupted commit behind.

const CRASH_DB: &str = "TPMDDN_CRASH_TEST_DB";
const CRASH_DELAY: &str = "TPMDDN_CRASH_TEST_DELAY_MS";
const BIG: usize = 20_000;

/// The child: commits a first update, then aborts the process while a big second one runs.
#[test]
#[ignore = "run by a_crash_mid_commit_loses_nothing_committed in a child process"]
fn crash_child() {
    let (Ok(path), Ok(delay)) = (std::env::var(CRASH_DB), std::env::var(CRASH_DELAY)) else {
        return;
    };
    let delay: u64 = delay.parse().unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async move {
        let bank = SqlMemoryBank::connect(&path).await.unwrap();
        bank.create_episode(episode("crash")).await.unwrap();
        committed(
            &bank,
            "crash",
            MapUpdate {
                expected_revision: 0,
                objects: (0..10).map(|i| object(0, "Chair", i as f64)).collect(),
                layers: vec![layer("floor_hits", 1)],
                removed: vec![],
            },
        )
        .await;
        let big = MapUpdate {
            expected_revision: 1,
            objects: (0..BIG).map(|i| object(0, "Cup", i as f64)).collect(),
            layers: vec![layer("floor_hits", 2)],
            removed: vec![],
        };
        let b = bank.clone();
        tokio::spawn(async move { b.commit_map("crash", big).await });
        tokio::time::sleep(Duration::from_millis(delay)).await;
        std::process::abort();
    });
}

#[test]
fn a_crash_mid_commit_loses_nothing_committed() {
    let exe = std::env::current_exe().unwrap();
    // This test's binary names its tests by module path without the crate's name.
    let child = module_path!()
        .split_once("::")
        .map_or("crash_child".to_string(), |(_, module)| {
            format!("{module}::crash_child")
        });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let mut interrupted = 0;
    for delay in [0u64, 20, 60, 150] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("crash.db");
        let status = std::process::Command::new(&exe)
            .args([
                "--exact",
                &child,
                "--ignored",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CRASH_DB, &path)
            .env(CRASH_DELAY, delay.to_string())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(!status.success(), "the child was meant to abort");
        rt.block_on(async {
            let bank = SqlMemoryBank::connect(path.to_str().unwrap())
                .await
                .unwrap();
            let snap = bank.map_snapshot("crash").await.unwrap();
            match snap.revision {
                1 => {
                    interrupted += 1;
                    assert_eq!(snap.objects.len(), 10);
                    assert_eq!(snap.layers[0].data, vec![1; 12]);
                }
                2 => {
                    assert_eq!(snap.objects.len(), 10 + BIG);
                    assert_eq!(snap.layers[0].data, vec![2; 12]);
                }
                r => panic!("revision {r} after the crash (delay {delay} ms)"),
            }
        });
    }
    println!("crash test: {interrupted} of 4 children died inside the big commit");
}
