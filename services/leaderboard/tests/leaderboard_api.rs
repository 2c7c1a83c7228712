//! The leaderboard end to end: real gRPC and REST servers on 127.0.0.1:0 over a
//! [`LeaderboardService`] on a real SQLite file, replaying submissions in the real simulator on
//! the first episodes of the `val` split. The reference actions come from running the bench
//! crate's oracle and random agents through the evaluator here, so "the replay scores what the
//! evaluator scores" is checked against an independent run.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use tpmddn_api::spawn_api_on_loopback;
use tpmddn_bench::agents::{Agent, OracleAgent, RandomAgent};
use tpmddn_bench::episode::{Dataset, Episode, Split};
use tpmddn_bench::eval::{EvalReport, EvalSettings, Evaluator};
use tpmddn_core::Action;
use tpmddn_core::leaderboard::{
    EpisodeActions, NewSubmission, ReplayStep, SubmissionRequest, SubmissionState, SubmissionStore,
};
use tpmddn_leaderboard::grpc::leaderboard_router;
use tpmddn_leaderboard::rest::rest_router;
use tpmddn_leaderboard::{LeaderboardService, Replayer};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_proto::convert::action_to_wire;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::leaderboard_client::LeaderboardClient;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

/// Episodes of `val` the tests replay.
const EPISODES: usize = 3;

/// The first `n` episodes of the `val` split.
fn val_split(n: usize) -> Split {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1/val.jsonl");
    let mut split = Split::load(&path, Catalogue::embedded().object_types()).unwrap();
    split.episodes.truncate(n);
    split
}

/// Runs `agent` on `episodes` through the bench evaluator (the direct evaluation).
async fn evaluate(
    engine: &Arc<SimulatorEngine>,
    agent: &mut dyn Agent,
    episodes: &[Episode],
) -> EvalReport {
    let evaluator =
        Evaluator::new(engine.clone(), engine.clone(), EvalSettings::default()).unwrap();
    evaluator.run(agent, episodes, 0, &mut |_| {}).await
}

fn actions_of(report: &EvalReport) -> Vec<EpisodeActions> {
    report
        .records
        .iter()
        .map(|r| EpisodeActions {
            episode_id: r.episode_id.clone(),
            steps: r.actions.iter().copied().map(ReplayStep::act).collect(),
        })
        .collect()
}

fn wire_episodes(episodes: &[EpisodeActions]) -> Vec<pb::EpisodeActions> {
    episodes
        .iter()
        .map(|e| pb::EpisodeActions {
            episode_id: e.episode_id.clone(),
            steps: e
                .steps
                .iter()
                .map(|s| pb::ReplayStep {
                    action: action_to_wire(s.action),
                    subtask_index: s.subtask_index,
                })
                .collect(),
        })
        .collect()
}

/// The REST body of a submission.
fn rest_body(participant: &str, method: &str, episodes: &[EpisodeActions]) -> serde_json::Value {
    let episodes: Vec<serde_json::Value> = episodes
        .iter()
        .map(|e| {
            let steps: Vec<serde_json::Value> = e
                .steps
                .iter()
                .map(|s| serde_json::json!({"action": s.action.name()}))
                .collect();
            serde_json::json!({"episode_id": e.episode_id, "steps": steps})
        })
        .collect();
    serde_json::json!({
        "participant": participant,
        "method": method,
        "split": "val",
        "episodes": episodes,
    })
}

struct Servers {
    grpc: SocketAddr,
    rest: SocketAddr,
    service: LeaderboardService,
    _dir: tempfile::TempDir,
}

async fn replayer(engine: &Arc<SimulatorEngine>, episodes: usize) -> Arc<Replayer> {
    let dataset = Arc::new(Dataset::new([val_split(episodes)]));
    Arc::new(
        Replayer::new(
            dataset,
            engine.clone(),
            engine.clone(),
            EvalSettings::default(),
        )
        .unwrap(),
    )
}

async fn servers(engine: &Arc<SimulatorEngine>) -> Servers {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("leaderboard.db").display());
    let store = Arc::new(SqlMemoryBank::connect(&url).await.unwrap());
    let service = LeaderboardService::start(store, replayer(engine, EPISODES).await)
        .await
        .unwrap();
    let (router, _health) = leaderboard_router(service.clone()).await.unwrap();
    let (grpc, rest) = spawn_api_on_loopback(router, rest_router(service.clone()))
        .await
        .unwrap();
    Servers {
        grpc,
        rest,
        service,
        _dir: dir,
    }
}

async fn grpc_client(addr: SocketAddr) -> LeaderboardClient<tonic::transport::Channel> {
    LeaderboardClient::connect(format!("http://{addr}"))
        .await
        .unwrap()
}

#[allow(deprecated)] // ring without post-quantum key exchange is fine for plain-HTTP tests
fn http() -> reqwest::Client {
    let _ = rustls::crypto::ring::default_provider().install_default();
    reqwest::Client::new()
}

/// Submits `episodes` of `val` over gRPC; returns the submission id.
async fn submit_val(
    client: &mut LeaderboardClient<tonic::transport::Channel>,
    participant: &str,
    method: &str,
    episodes: &[EpisodeActions],
) -> String {
    client
        .submit(pb::SubmitRequest {
            participant: participant.into(),
            method: method.into(),
            split: "val".into(),
            episodes: wire_episodes(episodes),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .submission_id
}

/// Polls GetSubmission until the submission is scored or rejected (120 s at most).
async fn wait_finished(
    client: &mut LeaderboardClient<tonic::transport::Channel>,
    submission_id: &str,
) -> pb::Submission {
    for _ in 0..1200 {
        let s = client
            .get_submission(pb::GetSubmissionRequest {
                submission_id: submission_id.into(),
                include_episodes: true,
            })
            .await
            .unwrap()
            .into_inner();
        if matches!(
            pb::SubmissionState::try_from(s.state),
            Ok(pb::SubmissionState::Scored | pb::SubmissionState::Rejected)
        ) {
            return s;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("submission {submission_id} was not scored");
}

/// The replay's measures equal the direct evaluation's (wall time aside).
fn assert_same_metrics(replayed: &pb::Metrics, direct: &EvalReport) {
    let m = &direct.metrics;
    assert_eq!(replayed.episodes, m.episodes);
    assert_eq!(replayed.sr, m.sr);
    assert_eq!(replayed.isr, m.isr);
    assert_eq!(replayed.ispl, m.ispl);
    assert_eq!(replayed.stl, m.stl);
    assert_eq!(replayed.subtasks, m.subtasks);
    assert_eq!(replayed.subtasks_found, m.subtasks_found);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replayed_submissions_score_what_the_evaluator_scores_and_rank_over_grpc_rest_and_html() {
    let engine = Arc::new(SimulatorEngine::default());
    let episodes = val_split(EPISODES).episodes;
    let oracle = evaluate(&engine, &mut OracleAgent::new(engine.clone()), &episodes).await;
    let random = evaluate(&engine, &mut RandomAgent::new(7), &episodes).await;
    assert_eq!(
        oracle.metrics.sr, 1.0,
        "the oracle solves every dataset episode"
    );
    assert!(random.metrics.sr < oracle.metrics.sr);

    let s = servers(&engine).await;
    let mut client = grpc_client(s.grpc).await;

    // The oracle's actions over gRPC: the replay scores exactly what the evaluator scored.
    let submitted = client
        .submit(pb::SubmitRequest {
            participant: "team oracle".into(),
            method: "oracle".into(),
            description: "ground-truth shortest paths".into(),
            split: "val".into(),
            episodes: wire_episodes(&actions_of(&oracle)),
            zero_shot: true,
            large_model_inference: false,
            explicit_history: true,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(submitted.state, pb::SubmissionState::Pending as i32);
    assert!(submitted.submitted_at.is_some() && submitted.scored_at.is_none());
    let scored = wait_finished(&mut client, &submitted.submission_id).await;
    assert_eq!(
        scored.state,
        pb::SubmissionState::Scored as i32,
        "{:?}",
        scored.error
    );
    assert!(scored.scored_at.is_some());
    assert!(scored.zero_shot && !scored.large_model_inference && scored.explicit_history);
    assert_same_metrics(scored.metrics.as_ref().unwrap(), &oracle);
    assert_eq!(scored.episodes.len(), EPISODES);
    for (replayed, direct) in scored.episodes.iter().zip(&oracle.records) {
        assert_eq!(replayed.episode_id, direct.episode_id);
        assert_eq!(replayed.success, direct.success);
        assert_eq!(replayed.steps, direct.steps);
        assert_eq!(replayed.path_length_m, direct.path_length_m);
        assert_eq!(replayed.isr, direct.isr);
        assert_eq!(replayed.ispl, direct.ispl);
        let spl: Vec<f64> = replayed.subtasks.iter().map(|t| t.spl).collect();
        let direct_spl: Vec<f64> = direct.subtasks.iter().map(|t| t.spl).collect();
        assert_eq!(spl, direct_spl);
    }

    // The random agent's actions over REST: scored the same as its direct evaluation.
    let http = http();
    let base = format!("http://{}", s.rest);
    let random_id = {
        let r = http
            .post(format!("{base}/v1/submissions"))
            .json(&rest_body("team random", "random", &actions_of(&random)))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        let v: serde_json::Value = r.json().await.unwrap();
        assert_eq!(v["state"], "pending", "{v}");
        v["submission_id"].as_str().unwrap().to_string()
    };
    let random_scored = wait_finished(&mut client, &random_id).await;
    assert_same_metrics(random_scored.metrics.as_ref().unwrap(), &random);
    let v: serde_json::Value = http
        .get(format!(
            "{base}/v1/submissions/{random_id}?include_episodes=true"
        ))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(v["state"], "scored");
    assert_eq!(v["metrics"]["sr"].as_f64().unwrap(), random.metrics.sr);
    assert_eq!(v["episodes"].as_array().unwrap().len(), EPISODES);
    assert!(v["scored_at"].as_str().unwrap().ends_with('Z'));

    // The oracle's actions on all but the last episode: the missing one scores as a failure
    // and still counts in every denominator.
    let mut partial = actions_of(&oracle);
    partial.pop();
    let partial_id = submit_val(&mut client, "team partial", "oracle-minus-one", &partial).await;
    let partial_scored = wait_finished(&mut client, &partial_id).await;
    let m = partial_scored.metrics.unwrap();
    assert_eq!(m.episodes as usize, EPISODES);
    assert_eq!(m.sr, (EPISODES - 1) as f64 / EPISODES as f64);
    assert_eq!(m.subtasks, oracle.metrics.subtasks);
    let last = partial_scored.episodes.last().unwrap();
    assert!(!last.success && last.steps == 0);
    assert_eq!(last.stop_reason, pb::StopReason::GaveUp as i32);

    // Only empty action lists: nothing is found.
    let empty: Vec<EpisodeActions> = episodes
        .iter()
        .map(|e| EpisodeActions {
            episode_id: e.episode_id.clone(),
            steps: Vec::new(),
        })
        .collect();
    let empty_id = submit_val(&mut client, "team empty", "nothing", &empty).await;
    let empty_scored = wait_finished(&mut client, &empty_id).await;
    let m = empty_scored.metrics.unwrap();
    assert_eq!((m.sr, m.isr, m.ispl, m.stl), (0.0, 0.0, 0.0, None));
    assert_eq!(m.episodes as usize, EPISODES);

    // The ranking, by SR: oracle, partial, then random and empty (random may find some
    // subtasks; SR ties are broken by ISPL, then the earlier submission).
    let list = client
        .list_entries(pb::ListEntriesRequest {
            split: "val".into(),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let ids: Vec<String> = list
        .entries
        .iter()
        .map(|e| e.submission.as_ref().unwrap().submission_id.clone())
        .collect();
    assert_eq!(
        ids[..2],
        [submitted.submission_id.clone(), partial_id.clone()]
    );
    assert_eq!(ids.len(), 4);
    assert_eq!(
        list.entries.iter().map(|e| e.rank).collect::<Vec<_>>(),
        [1, 2, 3, 4]
    );
    // Random's ISPL is at least empty's 0; equal scores go to the earlier submission (random).
    assert_eq!(ids[2..], [random_id.clone(), empty_id.clone()]);
    assert!(list.next_page_token.is_empty());

    // Pages of one, over REST, give the same order.
    let mut paged = Vec::new();
    let mut token = String::new();
    loop {
        let v: serde_json::Value = http
            .get(format!(
                "{base}/v1/leaderboard/val?rank_by=sr&page_size=1&page_token={token}"
            ))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let entries = v["entries"].as_array().unwrap();
        assert!(entries.len() <= 1, "{v}");
        for e in entries {
            paged.push(
                e["submission"]["submission_id"]
                    .as_str()
                    .unwrap()
                    .to_string(),
            );
            assert_eq!(e["rank"].as_u64().unwrap() as usize, paged.len());
        }
        token = v["next_page_token"].as_str().unwrap().to_string();
        if token.is_empty() {
            break;
        }
    }
    assert_eq!(paged, ids);

    // Ranked by ISPL over gRPC: the oracle is still first.
    let by_ispl = client
        .list_entries(pb::ListEntriesRequest {
            split: "val".into(),
            rank_by: pb::RankBy::Ispl as i32,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let first = by_ispl.entries[0].submission.as_ref().unwrap();
    assert_eq!(first.submission_id, submitted.submission_id);
    assert!(
        first.episodes.is_empty(),
        "listings carry no episode records"
    );

    // The web page: one table with the paper's columns, best first.
    let page = http.get(format!("{base}/")).send().await.unwrap();
    assert_eq!(page.status(), 200);
    assert!(
        page.headers()[reqwest::header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    let html = page.text().await.unwrap();
    for column in [
        "STL",
        "ISR",
        "SR",
        "ISPL",
        "Zero-shot",
        "Large-model inference",
        "Explicit history",
        "Submitted",
    ] {
        assert!(
            html.contains(&format!("<th>{column}</th>")),
            "no column {column}"
        );
    }
    let at = |needle: &str| {
        html.find(needle)
            .unwrap_or_else(|| panic!("no {needle} in the page"))
    };
    assert!(at("team oracle") < at("team partial"));
    assert!(at("team partial") < at("team random"));
    assert!(html.contains("100.00"), "the oracle's SR in percent");

    // The OpenAPI document names every route.
    let doc: serde_json::Value = http
        .get(format!("{base}/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    for path in [
        "/v1/submissions",
        "/v1/submissions/{id}",
        "/v1/leaderboard/{split}",
        "/",
    ] {
        assert!(
            doc["paths"].get(path).is_some(),
            "openapi.json lacks {path}"
        );
    }
    s.service.shutdown().await;
}

/// A gRPC call's error: its code and message.
fn grpc_error<T: std::fmt::Debug>(
    r: Result<tonic::Response<T>, tonic::Status>,
) -> (tonic::Code, String) {
    let status = r.unwrap_err();
    (status.code(), status.message().to_string())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_submissions_are_invalid_argument_naming_the_problem_on_grpc_and_rest() {
    let engine = Arc::new(SimulatorEngine::default());
    let s = servers(&engine).await;
    let mut client = grpc_client(s.grpc).await;
    let http = http();
    let base = format!("http://{}", s.rest);
    let ids: Vec<String> = val_split(EPISODES)
        .episodes
        .iter()
        .map(|e| e.episode_id.clone())
        .collect();
    let step = |a: Action| serde_json::json!({"action": a.name()});
    let good = || {
        serde_json::json!({
            "participant": "p", "method": "m", "split": "val",
            "episodes": [{"episode_id": ids[0], "steps": [step(Action::MoveAhead), step(Action::Done)]}],
        })
    };
    let wire = |body: &serde_json::Value| pb::SubmitRequest {
        participant: body["participant"].as_str().unwrap().into(),
        method: body["method"].as_str().unwrap().into(),
        split: body["split"].as_str().unwrap().into(),
        episodes: body["episodes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| pb::EpisodeActions {
                episode_id: e["episode_id"].as_str().unwrap().into(),
                steps: e["steps"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|st| pb::ReplayStep {
                        action: match st["action"].as_str().unwrap() {
                            "Unspecified" => pb::Action::Unspecified as i32,
                            name => action_to_wire(name.parse().unwrap()),
                        },
                        subtask_index: st["subtask_index"].as_u64().map(|k| k as u32),
                    })
                    .collect(),
            })
            .collect(),
        ..Default::default()
    };

    let mut cases: Vec<(&str, serde_json::Value, Vec<String>)> = Vec::new();
    let mut b = good();
    b["split"] = "nope".into();
    cases.push(("unknown split", b, vec!["\"nope\"".into(), "val".into()]));
    let mut b = good();
    b["episodes"][0]["episode_id"] = "val-9999".into();
    cases.push((
        "unknown episode",
        b,
        vec!["episodes[0].episode_id".into(), "val-9999".into()],
    ));
    let mut b = good();
    b["episodes"] = serde_json::json!([
        {"episode_id": ids[1], "steps": []},
        {"episode_id": ids[1], "steps": []},
    ]);
    cases.push((
        "repeated episode",
        b,
        vec!["episodes[1]".into(), ids[1].clone(), "repeated".into()],
    ));
    let mut b = good();
    b["episodes"][0]["steps"][1] = serde_json::json!({"action": "Unspecified"});
    cases.push((
        "unspecified action",
        b,
        vec![
            "episodes[0].steps[1].action".into(),
            "ACTION_UNSPECIFIED".into(),
        ],
    ));
    let mut b = good();
    b["participant"] = " ".into();
    cases.push(("no participant", b, vec!["participant".into()]));
    let mut b = good();
    b["method"] = "".into();
    cases.push(("no method", b, vec!["method".into()]));
    let mut b = good();
    b["participant"] = "p".repeat(300).into();
    cases.push((
        "participant too long",
        b,
        vec!["participant: at most 256 bytes, got 300".into()],
    ));
    let mut b = good();
    b["method"] = "m".repeat(5000).into();
    cases.push((
        "method too long",
        b,
        vec!["method: at most 256 bytes".into()],
    ));
    let mut b = good();
    b["episodes"][0]["steps"][1] = serde_json::json!({"action": "Done", "subtask_index": 9});
    cases.push((
        "declared subtask out of range",
        b,
        vec!["episodes[0].steps[1].subtask_index".into(), "9".into()],
    ));

    for (what, body, needles) in &cases {
        let (code, message) = grpc_error(client.submit(wire(body)).await);
        assert_eq!(code, tonic::Code::InvalidArgument, "{what}: {message}");
        let r = http
            .post(format!("{base}/v1/submissions"))
            .json(body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 400, "{what}");
        let e: serde_json::Value = r.json().await.unwrap();
        assert_eq!(e["code"], "InvalidArgument", "{what}: {e}");
        let rest_message = e["message"].as_str().unwrap();
        for needle in needles {
            assert!(
                message.contains(needle.as_str()),
                "{what}: gRPC {message:?} lacks {needle:?}"
            );
            assert!(
                rest_message.contains(needle.as_str()),
                "{what}: REST {rest_message:?} lacks {needle:?}"
            );
        }
    }
    // The good body itself is accepted.
    let r = http
        .post(format!("{base}/v1/submissions"))
        .json(&good())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);

    // A malformed body and a bad ranking are 400 too.
    let r = http
        .post(format!("{base}/v1/submissions"))
        .header("content-type", "application/json")
        .body("{\"episodes\": 3}")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    let r = http
        .get(format!("{base}/v1/leaderboard/val?rank_by=stl"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    let e: serde_json::Value = r.json().await.unwrap();
    assert!(e["message"].as_str().unwrap().contains("stl"), "{e}");
    let (code, message) = grpc_error(
        client
            .list_entries(pb::ListEntriesRequest {
                split: "nope".into(),
                ..Default::default()
            })
            .await,
    );
    assert_eq!(code, tonic::Code::InvalidArgument);
    assert!(
        message.contains("nope") && message.contains("val"),
        "{message}"
    );
    let (code, _) = grpc_error(
        client
            .list_entries(pb::ListEntriesRequest {
                split: "val".into(),
                page_token: "x".into(),
                ..Default::default()
            })
            .await,
    );
    assert_eq!(code, tonic::Code::InvalidArgument);

    // Unknown submissions are NOT_FOUND / 404.
    let (code, message) = grpc_error(
        client
            .get_submission(pb::GetSubmissionRequest {
                submission_id: "sub-nope".into(),
                include_episodes: false,
            })
            .await,
    );
    assert_eq!(code, tonic::Code::NotFound);
    assert!(message.contains("sub-nope"), "{message}");
    let r = http
        .get(format!("{base}/v1/submissions/sub-nope"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    let e: serde_json::Value = r.json().await.unwrap();
    assert_eq!(e["code"], "NotFound");
    let r = http.get(format!("{base}/v1/nothing")).send().await.unwrap();
    assert_eq!(r.status(), 404);
    s.service.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn extra_actions_beyond_the_budget_are_ignored() {
    let engine = Arc::new(SimulatorEngine::default());
    let episodes = val_split(1).episodes;
    let budget = episodes[0].max_steps as usize;
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("budget.db").display());
    let store = Arc::new(SqlMemoryBank::connect(&url).await.unwrap());
    let service = LeaderboardService::start(store.clone(), replayer(&engine, 1).await)
        .await
        .unwrap();
    let request = SubmissionRequest {
        participant: "p".into(),
        method: "spin".into(),
        split: "val".into(),
        episodes: vec![EpisodeActions {
            episode_id: episodes[0].episode_id.clone(),
            steps: vec![ReplayStep::act(Action::RotateLeft); budget + 25],
        }],
        ..Default::default()
    };
    let v = service.submit(request).await.unwrap();
    let stored = store.submission_actions(&v.submission_id).await.unwrap();
    assert_eq!(stored[0].steps.len(), budget);
    let scored = wait_for(&service, &v.submission_id).await;
    assert_eq!(scored.episodes[0].steps as usize, budget);
    service.shutdown().await;
}

/// Waits until the service has finished `id` (120 s at most).
async fn wait_for(
    service: &LeaderboardService,
    id: &str,
) -> tpmddn_leaderboard::model::SubmissionView {
    for _ in 0..1200 {
        let v = service.get(id, true).await.unwrap();
        if v.state.is_terminal() {
            return v;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("submission {id} was not scored");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submissions_left_pending_or_scoring_are_scored_after_a_restart() {
    let engine = Arc::new(SimulatorEngine::default());
    let episodes = val_split(1).episodes;
    let oracle = evaluate(&engine, &mut OracleAgent::new(engine.clone()), &episodes).await;
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("restart.db").display());

    // A previous process stored three submissions and died: one pending, one mid-scoring, and
    // one pending on a split the next start's dataset does not have.
    {
        let store = SqlMemoryBank::connect(&url).await.unwrap();
        for (id, state, split) in [
            ("sub-pending", SubmissionState::Pending, "val"),
            ("sub-scoring", SubmissionState::Scoring, "val"),
            ("sub-gone", SubmissionState::Pending, "test"),
        ] {
            store
                .create_submission(NewSubmission {
                    submission_id: id.into(),
                    request: SubmissionRequest {
                        participant: "p".into(),
                        method: id.into(),
                        split: split.into(),
                        episodes: actions_of(&oracle),
                        ..Default::default()
                    },
                })
                .await
                .unwrap();
            store.set_submission_state(id, state, &[]).await.unwrap();
        }
        store.close().await;
    }

    // The service starts on the same file and scores the two on val; the third is rejected
    // as NotFound, the kind kept with the message.
    let store = Arc::new(SqlMemoryBank::connect(&url).await.unwrap());
    let service = LeaderboardService::start(store, replayer(&engine, 1).await)
        .await
        .unwrap();
    for id in ["sub-pending", "sub-scoring"] {
        let v = wait_for(&service, id).await;
        assert_eq!(v.state, SubmissionState::Scored, "{id}: {:?}", v.error);
        let m = v.metrics.unwrap();
        assert_eq!(
            (m.sr, m.isr, m.ispl),
            (oracle.metrics.sr, oracle.metrics.isr, oracle.metrics.ispl)
        );
    }
    let gone = wait_for(&service, "sub-gone").await;
    assert_eq!(gone.state, SubmissionState::Rejected);
    let error = gone.error.unwrap();
    assert_eq!(error.code, "NotFound");
    assert!(error.message.contains("\"test\""), "{}", error.message);
    let board = service
        .leaderboard("val", Default::default(), 0, "")
        .await
        .unwrap();
    assert_eq!(board.entries.len(), 2);
    service.shutdown().await;
}
