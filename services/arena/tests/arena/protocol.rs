//! The protocol: an agent played through the Arena scores as the evaluator scores it, and what
//! the Arena stores replays to the same records; the step deadline; resuming a dropped stream;
//! the grace period; bad input.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use tonic::Code;
use tpmddn_arena::client::{authorized, play};
use tpmddn_bench::agents::{Agent, AgentTask, Decision, RandomAgent, ReplayAgent, Sensors};
use tpmddn_bench::error::BenchError;
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_bench::record::{EpisodeRecord, StopReason};
use tpmddn_core::Action;
use tpmddn_proto::convert::action_to_wire;
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::agent_message::Message as Out;
use tpmddn_proto::v1::arena_message::Message as In;

use crate::support::{TOKEN, attach, episode_ids, serve, start};

const LONG: Duration = Duration::from_secs(60);

/// Walks a little and ends with Dones declaring subtasks 1 then 0: a declaration decides which
/// subtask a Done may credit, so a replay must know them.
struct Declaring {
    script: Vec<Decision>,
    cursor: usize,
}

impl Declaring {
    fn new() -> Self {
        let done = |k| Decision {
            action: Action::Done,
            subtask: Some(k),
        };
        let step = |a| Decision {
            action: a,
            subtask: None,
        };
        Declaring {
            script: vec![
                step(Action::MoveAhead),
                done(1),
                step(Action::RotateLeft),
                step(Action::MoveAhead),
                done(0),
                step(Action::RotateRight),
            ],
            cursor: 0,
        }
    }
}

#[async_trait::async_trait]
impl Agent for Declaring {
    fn name(&self) -> &str {
        "declaring"
    }
    async fn reset(&mut self, _: &AgentTask<'_>) -> Result<(), BenchError> {
        self.cursor = 0;
        Ok(())
    }
    async fn act(&mut self, _: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        let d = self.script.get(self.cursor).copied();
        self.cursor += 1;
        Ok(d)
    }
}

/// What the Arena stores of an evaluation (each episode's actions and the subtasks its Dones
/// declared) replays, as the leaderboard replays a submission (a [`ReplayAgent`] through the
/// evaluator), to the records the Arena scored.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_stored_actions_replay_to_the_records_the_arena_scored() {
    let mut served = serve(2, LONG, LONG).await;
    let ids = episode_ids(&served.split);
    let evaluation = start(&mut served.client, &ids, 1).await;
    let (played, _) = play(
        &mut served.client,
        TOKEN,
        &evaluation,
        vec![Box::new(Declaring::new())],
        &mut |_| {},
    )
    .await
    .unwrap();
    assert_eq!(played.records.len(), 2);
    let stored: Vec<EpisodeRecord> = served.stores.episodes.lock().unwrap()
        [&evaluation.evaluation_id]
        .iter()
        .map(|e| serde_json::from_str(&e.record_json).unwrap())
        .collect();
    let decisions: BTreeMap<String, Vec<Decision>> = stored
        .iter()
        .map(|r| {
            let declared: BTreeMap<u32, usize> = r
                .declared_subtasks
                .iter()
                .map(|d| (d.step, d.subtask))
                .collect();
            let steps = r
                .actions
                .iter()
                .enumerate()
                .map(|(i, &action)| Decision {
                    action,
                    subtask: declared.get(&(i as u32 + 1)).copied(),
                })
                .collect();
            (r.episode_id.clone(), steps)
        })
        .collect();
    assert!(
        stored.iter().all(|r| r.declared_subtasks.len() == 2),
        "both declarations are stored: {:?}",
        stored
            .iter()
            .map(|r| &r.declared_subtasks)
            .collect::<Vec<_>>()
    );
    let evaluator = Evaluator::new(
        served.engine.clone(),
        served.engine.clone(),
        EvalSettings::default(),
    )
    .unwrap();
    let replayed = evaluator
        .run(
            &mut ReplayAgent::new(decisions),
            &served.split.episodes,
            0,
            &mut |_| {},
        )
        .await;
    for (arena, replay) in stored.iter().zip(&replayed.records) {
        assert_eq!(arena.actions, replay.actions, "{}", arena.episode_id);
        assert_eq!(arena.declared_subtasks, replay.declared_subtasks);
        assert_eq!(
            (
                arena.steps,
                arena.success,
                arena.isr,
                arena.ispl,
                arena.stop_reason
            ),
            (
                replay.steps,
                replay.success,
                replay.isr,
                replay.ispl,
                replay.stop_reason
            ),
            "{}",
            arena.episode_id
        );
        assert_eq!(arena.subtasks, replay.subtasks);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_agent_played_through_the_arena_scores_exactly_as_the_evaluator_scores_it() {
    let mut served = serve(2, LONG, LONG).await;
    let ids = episode_ids(&served.split);
    let evaluation = start(&mut served.client, &ids, 1).await;
    assert_eq!(evaluation.state, pb::EvaluationState::Running as i32);
    let sensors = evaluation.sensors.unwrap();
    assert!(sensors.semantic && sensors.panorama_views == 12 && sensors.width == 300);
    let mut seen = Vec::new();
    let (played, agents) = play(
        &mut served.client,
        TOKEN,
        &evaluation,
        vec![Box::new(RandomAgent::new(7))],
        &mut |r| seen.push(r.episode_id.clone()),
    )
    .await
    .unwrap();
    assert_eq!(agents.len(), 1, "the agent comes back");
    assert_eq!(seen, ids);
    assert_eq!(played.evaluation.state, pb::EvaluationState::Done as i32);

    let evaluator = Evaluator::new(
        served.engine.clone(),
        served.engine.clone(),
        EvalSettings::default(),
    )
    .unwrap();
    let direct = evaluator
        .run(
            &mut RandomAgent::new(7),
            &served.split.episodes,
            0,
            &mut |_| {},
        )
        .await;
    let stored: Vec<EpisodeRecord> = served.stores.episodes.lock().unwrap()
        [&evaluation.evaluation_id]
        .iter()
        .map(|e| serde_json::from_str(&e.record_json).unwrap())
        .collect();
    assert_eq!(stored.len(), 2);
    for (arena, direct) in stored.iter().zip(&direct.records) {
        assert!(!arena.actions.is_empty());
        assert_eq!(arena.actions, direct.actions, "{}", direct.episode_id);
        assert_eq!(
            (
                arena.steps,
                arena.success,
                arena.isr,
                arena.ispl,
                arena.stop_reason
            ),
            (
                direct.steps,
                direct.success,
                direct.isr,
                direct.ispl,
                direct.stop_reason
            ),
        );
        assert_eq!(arena.subtasks, direct.subtasks);
    }
    for (wire, direct) in played.records.iter().zip(&direct.records) {
        assert_eq!(
            (wire.steps, wire.isr, wire.success),
            (direct.steps, direct.isr, direct.success)
        );
    }
    let metrics = played.evaluation.metrics.unwrap();
    assert_eq!(metrics.episodes, 2);
    assert_eq!(
        (metrics.sr, metrics.isr, metrics.ispl),
        (direct.metrics.sr, direct.metrics.isr, direct.metrics.ispl)
    );
    // The stored evaluation answers GetEvaluation once it ended.
    let got = served
        .client
        .get_evaluation(
            authorized(
                pb::GetEvaluationRequest {
                    evaluation_id: evaluation.evaluation_id.clone(),
                },
                TOKEN,
            )
            .unwrap(),
        )
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.state, pb::EvaluationState::Done as i32);
    assert_eq!(got.episodes_done, 2);
}

/// Reads messages until an EpisodeEnd, returning its record.
async fn until_end(stream: &mut crate::support::RawStream) -> pb::EpisodeRecord {
    loop {
        match stream.next().await.unwrap() {
            Some(In::End(e)) => return e.record.unwrap(),
            Some(_) => {}
            None => panic!("the stream ended before an EpisodeEnd"),
        }
    }
}

/// Reads the next episode's begin and first observation.
async fn begin_and_observation(
    stream: &mut crate::support::RawStream,
) -> (pb::EpisodeBegin, pb::Observation) {
    let Some(In::Begin(b)) = stream.next().await.unwrap() else {
        panic!("expected a begin")
    };
    let Some(In::Observation(o)) = stream.next().await.unwrap() else {
        panic!("expected an observation")
    };
    (b, o)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_agent_past_the_step_deadline_loses_that_episode_and_the_evaluation_goes_on() {
    let mut served = serve(2, Duration::from_millis(400), LONG).await;
    let ids = episode_ids(&served.split);
    let evaluation = start(&mut served.client, &ids, 1).await;
    let mut stream = attach(&mut served.client, &evaluation.evaluation_id, TOKEN)
        .await
        .unwrap();
    let (b, o) = begin_and_observation(&mut stream).await;
    assert_eq!((b.episode_id.as_str(), o.step), (ids[0], 0));
    // No ground truth: the view is the camera's, the pose relative to the start.
    let view = o.view.unwrap();
    assert_eq!(view.rgb.len(), 300 * 300 * 3);
    let pose = view.pose.unwrap();
    assert_eq!((pose.x, pose.z), (0.0, 0.0));
    // Silence past the deadline.
    let record = until_end(&mut stream).await;
    assert_eq!(record.stop_reason, pb::StopReason::TimedOut as i32);
    let (b, o) = begin_and_observation(&mut stream).await;
    assert_eq!(b.episode_id, ids[1]);
    stream
        .act(
            &b.episode_id,
            o.step,
            action_to_wire(tpmddn_core::Action::MoveAhead),
            true,
        )
        .await;
    let record = until_end(&mut stream).await;
    assert_eq!(record.stop_reason, pb::StopReason::GaveUp as i32);
    let Some(In::EvaluationEnd(end)) = stream.next().await.unwrap() else {
        panic!("expected the end")
    };
    let metrics = end.evaluation.unwrap().metrics.unwrap();
    assert_eq!(
        (metrics.episodes, metrics.sr),
        (2, 0.0),
        "a timed-out episode is scored, as a failure"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dropped_stream_resumes_at_the_episode_and_step_where_it_stopped() {
    let mut served = serve(1, LONG, LONG).await;
    let id = served.split.episodes[0].episode_id.clone();
    let evaluation = start(&mut served.client, &[&id], 1).await;
    let mut stream = attach(&mut served.client, &evaluation.evaluation_id, TOKEN)
        .await
        .unwrap();
    let (_, o) = begin_and_observation(&mut stream).await;
    stream
        .act(
            &id,
            o.step,
            action_to_wire(tpmddn_core::Action::RotateRight),
            false,
        )
        .await;
    let Some(In::Observation(o1)) = stream.next().await.unwrap() else {
        panic!("expected an observation")
    };
    assert_eq!(o1.step, 1);
    drop(stream);
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut again = attach(&mut served.client, &evaluation.evaluation_id, TOKEN)
        .await
        .unwrap();
    let (b, o) = begin_and_observation(&mut again).await;
    assert_eq!((b.episode_id.as_str(), o.step), (id.as_str(), 1));
    assert_eq!(o.view, o1.view, "the same observation, sent again");
    again
        .act(&id, 1, action_to_wire(tpmddn_core::Action::MoveAhead), true)
        .await;
    let record = until_end(&mut again).await;
    assert_eq!(
        (record.steps, record.stop_reason),
        (1, pb::StopReason::GaveUp as i32)
    );
    assert!(matches!(
        again.next().await.unwrap(),
        Some(In::EvaluationEnd(_))
    ));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn past_the_grace_period_the_remaining_episodes_score_as_failures() {
    let mut served = serve(2, LONG, Duration::from_millis(300)).await;
    let ids = episode_ids(&served.split);
    let evaluation = start(&mut served.client, &ids, 1).await;
    let mut stream = attach(&mut served.client, &evaluation.evaluation_id, TOKEN)
        .await
        .unwrap();
    begin_and_observation(&mut stream).await;
    drop(stream);
    let started = Instant::now();
    let done = loop {
        let e = served
            .client
            .get_evaluation(
                authorized(
                    pb::GetEvaluationRequest {
                        evaluation_id: evaluation.evaluation_id.clone(),
                    },
                    TOKEN,
                )
                .unwrap(),
            )
            .await
            .unwrap()
            .into_inner();
        if e.state == pb::EvaluationState::Done as i32 {
            break e;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "the evaluation never ended"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    let metrics = done.metrics.unwrap();
    assert_eq!((metrics.episodes, metrics.sr), (2, 0.0));
    let stored = served.stores.episodes.lock().unwrap()[&evaluation.evaluation_id].clone();
    for e in &stored {
        let r: EpisodeRecord = serde_json::from_str(&e.record_json).unwrap();
        assert_eq!(r.stop_reason, StopReason::TimedOut);
    }
    let e = attach(&mut served.client, &evaluation.evaluation_id, TOKEN)
        .await
        .err()
        .unwrap();
    assert_eq!(e.code(), Code::FailedPrecondition, "{e:?}");
}

fn request(split: &str, ids: &[&str], name: &str, concurrency: u32) -> pb::StartEvaluationRequest {
    pb::StartEvaluationRequest {
        split: split.into(),
        episode_ids: ids.iter().map(|s| s.to_string()).collect(),
        agent_name: name.into(),
        concurrency,
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_a_typed_error_naming_the_field_and_the_evaluation_goes_on() {
    let mut served = serve(1, LONG, LONG).await;
    let id = served.split.episodes[0].episode_id.clone();
    let c = &mut served.client;
    for (req, field) in [
        (request("nope", &[], "a", 1), "split:"),
        (request("val", &["val-9999"], "a", 1), "episode_ids[0]:"),
        (request("val", &[&id, &id], "a", 1), "episode_ids[1]:"),
        (request("val", &[], "a", 17), "concurrency:"),
        (request("val", &[], "evil\u{202E}name", 1), "agent_name:"),
    ] {
        let e = c
            .start_evaluation(authorized(req, TOKEN).unwrap())
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
        assert!(e.message().starts_with(field), "{field}: {}", e.message());
    }
    for token in ["tp-unknown", "tp-revoked"] {
        let e = c
            .start_evaluation(authorized(request("val", &[], "a", 1), token).unwrap())
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::Unauthenticated, "{e:?}");
    }
    let e = c
        .start_evaluation(request("val", &[], "a", 1))
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::Unauthenticated);
    assert!(
        served.stores.episodes.lock().unwrap().is_empty(),
        "nothing stored"
    );

    let evaluation = start(c, &[&id], 1).await;
    assert_eq!(
        attach(c, &evaluation.evaluation_id, "tp-unknown")
            .await
            .err()
            .unwrap()
            .code(),
        Code::Unauthenticated
    );
    let mut stream = attach(c, &evaluation.evaluation_id, TOKEN).await.unwrap();
    let (_, o) = begin_and_observation(&mut stream).await;
    let second = attach(c, &evaluation.evaluation_id, TOKEN).await;
    let second = match second {
        Err(e) => e,
        Ok(mut s) => s.next().await.unwrap_err(),
    };
    assert_eq!(second.code(), Code::FailedPrecondition, "{second:?}");

    // Each bad answer ends the stream with its error; the episode waits for the agent.
    let bad: [(Out, Code, &str); 3] = [
        (
            Out::Action(pb::AgentAction {
                episode_id: id.clone(),
                step: o.step,
                action: 99,
                ..Default::default()
            }),
            Code::InvalidArgument,
            "action.action",
        ),
        (
            Out::Action(pb::AgentAction {
                episode_id: id.clone(),
                step: 7,
                action: 1,
                ..Default::default()
            }),
            Code::FailedPrecondition,
            "step:",
        ),
        (
            Out::Action(pb::AgentAction {
                episode_id: id.clone(),
                step: o.step,
                action: action_to_wire(tpmddn_core::Action::Done),
                subtask_index: Some(20),
                give_up: false,
            }),
            Code::InvalidArgument,
            "action.subtask_index",
        ),
    ];
    for (message, code, field) in bad {
        stream.send(message).await;
        let e = loop {
            match stream.next().await {
                Err(e) => break e,
                Ok(Some(_)) => {}
                Ok(None) => panic!("the stream ended without an error"),
            }
        };
        assert_eq!(e.code(), code, "{e:?}");
        assert!(e.message().contains(field), "{field}: {}", e.message());
        stream = attach(c, &evaluation.evaluation_id, TOKEN).await.unwrap();
        let (_, again) = begin_and_observation(&mut stream).await;
        assert_eq!(again.step, o.step);
    }
    stream
        .act(
            &id,
            o.step,
            action_to_wire(tpmddn_core::Action::MoveAhead),
            true,
        )
        .await;
    let record = until_end(&mut stream).await;
    assert_eq!(record.stop_reason, pb::StopReason::GaveUp as i32);
    // An answer after the episode ended.
    stream
        .act(
            &id,
            0,
            action_to_wire(tpmddn_core::Action::MoveAhead),
            false,
        )
        .await;
    loop {
        match stream.next().await {
            Ok(Some(In::EvaluationEnd(_))) => {}
            Ok(Some(_)) => {}
            Ok(None) => break,
            Err(e) => {
                assert_eq!(e.code(), Code::FailedPrecondition, "{e:?}");
                break;
            }
        }
    }
}
