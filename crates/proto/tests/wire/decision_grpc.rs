//! A real gRPC server on 127.0.0.1:0 serving an in-test fake of the decision ports, driven by
//! a real `DecisionClient`: every field crosses the wire both ways, errors keep their kind, and
//! health reports the three services.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use async_trait::async_trait;
use nalgebra::Isometry3;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, EpisodeContext, Exclusion, ExploreDirection,
    LocateAnswer, LocateDecision, LocateLlm, LocateRequest, LocateTarget, ReasonerSpec,
    ReasonerUsage, StatusAnswer, StatusMllm, StatusRequest, Subtask,
};
use tpmddn_core::memory::{ObjectMemoryEntry, TargetFeedback, TargetMemoryEntry};
use tpmddn_core::{AgentPose, CoreError, ErrorKind, Frame, Intrinsics};
use tpmddn_proto::decision::{
    BREAK_LLM_SERVICE_NAME, DecisionClient, LOCATE_LLM_SERVICE_NAME, STATUS_MLLM_SERVICE_NAME,
    serve_decision,
};
use tpmddn_proto::grpc_endpoint;

/// Remembers the last requests and answers from them.
#[derive(Default)]
struct FakeDecision {
    last_locate: Mutex<Option<LocateRequest>>,
    last_status: Mutex<Option<StatusRequest>>,
}

fn usage() -> ReasonerUsage {
    ReasonerUsage {
        backend: "fake".into(),
        model: "m1".into(),
        calls: 2,
        failed_calls: 1,
        prompt_tokens: 300,
        completion_tokens: 40,
        latency_s: 0.25,
        fallback_used: true,
    }
}

#[async_trait]
impl BreakLlm for FakeDecision {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        match request.instruction.as_str() {
            "" => Err(CoreError::invalid_argument("instruction is empty")),
            "timeout" => Err(CoreError::new(
                ErrorKind::DeadlineExceeded,
                "model timed out",
            )),
            text => Ok(Decomposition {
                subtasks: vec![Subtask {
                    index: 0,
                    text: text.into(),
                    requirement: "req".into(),
                    preference: "pref".into(),
                    candidate_types: vec!["Sofa".into(), request.reasoner.backend.clone()],
                }],
                status: vec![false],
                usage: usage(),
            }),
        }
    }
}

#[async_trait]
impl LocateLlm for FakeDecision {
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        *self.last_locate.lock().unwrap() = Some(request.clone());
        let explore = request.do_not_select.is_empty();
        Ok(LocateAnswer {
            subtask_index: 1,
            decision: if explore {
                LocateDecision::Explore(ExploreDirection {
                    yaw_deg: 135.0,
                    position: Some([1.0, -1.0]),
                })
            } else {
                LocateDecision::Target(LocateTarget {
                    object_class: "Sofa".into(),
                    object_id: Some(7),
                    position: [2.5, 3.5],
                })
            },
            reason: "because".into(),
            usage: usage(),
        })
    }
}

#[async_trait]
impl StatusMllm for FakeDecision {
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        *self.last_status.lock().unwrap() = Some(request.clone());
        Ok(StatusAnswer {
            completed_subtask: Some(0),
            reason: "sofa in view".into(),
            status: vec![true, false],
            usage: usage(),
        })
    }
}

fn context() -> EpisodeContext {
    EpisodeContext {
        instruction: "relax, then eat".into(),
        subtasks: vec![Subtask::new(0, "relax"), Subtask::new(1, "eat")],
        status: vec![false, false],
        target_memory: vec![
            TargetMemoryEntry {
                target_object: "Sofa".into(),
                object_id: Some(7),
                position_xz: [2.5, 3.5],
                feedback: TargetFeedback::OtherFailure("no path".into()),
                subtask_index: 0,
                step: 4,
            },
            TargetMemoryEntry {
                target_object: "explore".into(),
                object_id: None,
                position_xz: [0.0, 1.0],
                feedback: TargetFeedback::OutOfBounds,
                subtask_index: 1,
                step: 6,
            },
        ],
        object_memory: vec![ObjectMemoryEntry {
            object_id: 7,
            object_class: "Sofa".into(),
            center_xz: [2.5, 3.5],
            bbox_xz: [2.0, 3.0, 3.0, 4.0],
            center_y: 0.4,
            score: 0.9,
            observations: 3,
            first_seen_step: 1,
            last_seen_step: 5,
        }],
        pose: Some(AgentPose::new(1.0, 2.0, 90.0)),
        step: 7,
        max_steps: 50,
    }
}

fn frame() -> Frame {
    let (w, h) = (4u32, 3u32);
    let n = (w * h) as usize;
    Frame {
        width: w,
        height: h,
        rgb: (0..n * 3).map(|i| i as u8).collect(),
        depth_m: vec![1.5; n],
        instance: vec![7; n],
        instance_types: BTreeMap::from([(7, "Sofa".to_string())]),
        intrinsics: Intrinsics::from_hfov(w, h, 90.0),
        world_from_camera: Isometry3::identity(),
        agent_pose: AgentPose::new(1.0, 2.0, 90.0),
    }
}

/// Starts the server; returns its address and the shutdown sender.
async fn start(fake: Arc<FakeDecision>) -> (String, oneshot::Sender<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        serve_decision(fake, listener, async {
            let _ = rx.await;
        })
        .await
        .unwrap();
    });
    (addr, tx)
}

#[tokio::test]
async fn the_three_services_round_trip_over_grpc() {
    let fake = Arc::new(FakeDecision::default());
    let (addr, stop) = start(Arc::clone(&fake)).await;
    let client = DecisionClient::connect(&addr).await.unwrap();

    let d = client
        .decompose(BreakRequest {
            episode_id: "ep".into(),
            instruction: "relax".into(),
            reasoner: ReasonerSpec {
                backend: "openai".into(),
                model: "gpt".into(),
                temperature: Some(0.2),
                seed: Some(9),
            },
        })
        .await
        .unwrap();
    assert_eq!(d.subtasks[0].candidate_types, vec!["Sofa", "openai"]);
    assert_eq!(d.subtasks[0].preference, "pref");
    assert_eq!(d.status, vec![false]);
    assert_eq!(d.usage, usage());

    // Errors keep their kind and message.
    let e = client
        .decompose(BreakRequest {
            instruction: "timeout".into(),
            ..BreakRequest::default()
        })
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::DeadlineExceeded);
    assert_eq!(e.message, "model timed out");
    let e = client.decompose(BreakRequest::default()).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);

    // Locate: the whole context and the exclusions arrive intact.
    let exclusion = Exclusion {
        object_class: "Sofa".into(),
        object_id: Some(7),
        position: Some([2.5, 3.5]),
        radius_m: 0.5,
        failures: 2,
    };
    let a = client
        .locate(LocateRequest {
            episode_id: "ep".into(),
            reasoner: ReasonerSpec::default(),
            context: Some(context()),
            do_not_select: vec![exclusion.clone()],
        })
        .await
        .unwrap();
    assert_eq!(a.subtask_index, 1);
    assert_eq!(
        a.decision,
        LocateDecision::Target(LocateTarget {
            object_class: "Sofa".into(),
            object_id: Some(7),
            position: [2.5, 3.5],
        })
    );
    let seen = fake.last_locate.lock().unwrap().clone().unwrap();
    assert_eq!(seen.context, Some(context()));
    assert_eq!(seen.do_not_select, vec![exclusion]);
    let a = client
        .locate(LocateRequest {
            context: None,
            ..LocateRequest::default()
        })
        .await
        .unwrap();
    assert_eq!(
        a.decision,
        LocateDecision::Explore(ExploreDirection {
            yaw_deg: 135.0,
            position: Some([1.0, -1.0]),
        })
    );
    assert_eq!(
        fake.last_locate.lock().unwrap().clone().unwrap().context,
        None
    );

    // Status: the frame crosses the wire.
    let s = client
        .update_status(StatusRequest {
            episode_id: "ep".into(),
            reasoner: ReasonerSpec::backend("openai"),
            context: Some(context()),
            frame: frame(),
            success_distance_m: Some(2.0),
        })
        .await
        .unwrap();
    assert_eq!(s.completed_subtask, Some(0));
    assert_eq!(s.status, vec![true, false]);
    let seen = fake.last_status.lock().unwrap().clone().unwrap();
    assert_eq!(seen.frame, frame());
    assert_eq!(seen.success_distance_m, Some(2.0));
    assert_eq!(seen.reasoner.backend, "openai");

    // Health reports each service.
    let channel = grpc_endpoint(&addr).unwrap().connect().await.unwrap();
    let mut health = HealthClient::new(channel);
    for name in [
        BREAK_LLM_SERVICE_NAME,
        LOCATE_LLM_SERVICE_NAME,
        STATUS_MLLM_SERVICE_NAME,
        "",
    ] {
        let r = health
            .check(HealthCheckRequest {
                service: name.into(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(r.status, ServingStatus::Serving as i32, "{name}");
    }
    let _ = stop.send(());
}

#[tokio::test]
async fn malformed_requests_are_invalid_argument() {
    let fake = Arc::new(FakeDecision::default());
    let (addr, stop) = start(fake).await;
    let channel = grpc_endpoint(&addr).unwrap().connect().await.unwrap();
    let mut raw = tpmddn_proto::v1::status_mllm_client::StatusMllmClient::new(channel.clone());
    let status = raw
        .update_status(tpmddn_proto::v1::StatusRequest::default())
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert!(status.message().contains("frame"), "{}", status.message());
    let mut locate = tpmddn_proto::v1::locate_llm_client::LocateLlmClient::new(channel);
    let mut ctx = tpmddn_proto::v1::EpisodeContext::from(context());
    ctx.target_memory[0].feedback = None;
    let status = locate
        .locate(tpmddn_proto::v1::LocateRequest {
            context: Some(ctx),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert!(
        status
            .message()
            .contains("context.target_memory[0].feedback"),
        "{}",
        status.message()
    );
    let _ = stop.send(());
}
