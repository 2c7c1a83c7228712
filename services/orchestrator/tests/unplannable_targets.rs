//! AWMSystem does not turn on the spot between targets it cannot plan to: a target no path
//! was found to from where the agent stands is not chosen again from there, so with two such
//! targets taken in turn (which the paper's loop rule, looking only at the latest target,
//! never excludes) the agent explores instead.

use std::path::PathBuf;
use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_bench::Split;
use tpmddn_bench::episode::Dataset;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, EXPLORE_TARGET, ExploreDirection, LocateAnswer,
    LocateDecision, LocateLlm, LocateRequest, LocateTarget, N_TOLERANCE, StatusAnswer, StatusMllm,
    StatusRequest, Subtask, loop_exclusions, merge_exclusions,
};
use tpmddn_core::memory::MemoryBank;
use tpmddn_core::planning::{
    CorrectRequest, CorrectResponse, NoPath, NoPathReason, PlanOutcome, PlanRequest, Planner,
};
use tpmddn_core::{Action, CoreError};
use tpmddn_mapping::MappingEngine;
use tpmddn_memory::SqlMemoryBank;
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::agent::Services;
use tpmddn_orchestrator::executor::RunSpec;
use tpmddn_orchestrator::runner::Executor;
use tpmddn_planner::{AffordancePlanner, DetectionPolicy};
use tpmddn_simulator::{Catalogue, SimulatorEngine};

/// The real planner for exploration goals; no path to any object.
struct NoPathToObjects;

#[async_trait]
impl Planner for NoPathToObjects {
    async fn plan(&self, request: PlanRequest) -> Result<PlanOutcome, CoreError> {
        if request.target.object_class == EXPLORE_TARGET {
            return AffordancePlanner.plan(request).await;
        }
        Ok(PlanOutcome::NoPath(NoPath {
            reason: NoPathReason::TargetOutsideMap,
            detail: "this test's planner reaches no object".into(),
        }))
    }
    async fn correct(&self, request: CorrectRequest) -> Result<CorrectResponse, CoreError> {
        AffordancePlanner.correct(request).await
    }
}

/// One subtask (the whole instruction); LocateLLM chooses between the two objects with the
/// lowest memory ids of those over 2.5 m away, whichever is not excluded (the request's `do_not_select` and the loop
/// rule, as the decision service applies them), and explores ahead when both are; StatusMLLM
/// never judges anything done.
struct TwoTargets;

#[async_trait]
impl BreakLlm for TwoTargets {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        Ok(Decomposition {
            subtasks: vec![Subtask::new(0, request.instruction.clone())],
            status: vec![false],
            usage: Default::default(),
        })
    }
}

#[async_trait]
impl LocateLlm for TwoTargets {
    async fn locate(&self, request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        let context = request.context.expect("the agent passes its context");
        let excluded = merge_exclusions(
            request.do_not_select,
            loop_exclusions(&context.target_memory, N_TOLERANCE),
        );
        // Objects out of the fast tempo's reach (1.5 m), so that only planning could reach them.
        let pose = context.pose.expect("the agent passes its pose");
        let mut objects: Vec<_> = context
            .object_memory
            .iter()
            .filter(|o| (o.center_xz[0] - pose.x).hypot(o.center_xz[1] - pose.z) > 2.5)
            .collect();
        objects.sort_by_key(|o| o.object_id);
        let choice = objects.iter().take(2).find(|o| {
            !excluded
                .iter()
                .any(|e| e.excludes(&o.object_class, Some(o.object_id), o.center_xz))
        });
        let decision = match choice {
            Some(o) => LocateDecision::Target(LocateTarget {
                object_class: o.object_class.clone(),
                object_id: Some(o.object_id),
                position: o.center_xz,
            }),
            None => LocateDecision::Explore(ExploreDirection {
                yaw_deg: pose.yaw_deg,
                position: None,
            }),
        };
        Ok(LocateAnswer {
            subtask_index: 0,
            decision,
            reason: String::new(),
            usage: Default::default(),
        })
    }
}

#[async_trait]
impl StatusMllm for TwoTargets {
    async fn update_status(&self, request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        let context = request.context.expect("the agent passes its context");
        Ok(StatusAnswer {
            completed_subtask: None,
            reason: String::new(),
            status: context.status,
            usage: Default::default(),
        })
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_unplannable_targets_do_not_keep_the_agent_turning_on_the_spot() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1/val.jsonl");
    let split = Split::load(&path, Catalogue::embedded().object_types()).expect("val loads");
    let episode_ids: Vec<String> = split
        .episodes
        .iter()
        .take(3)
        .map(|e| e.episode_id.clone())
        .collect();
    let dataset = Arc::new(Dataset::new([split]));
    let bank: Arc<dyn MemoryBank> = Arc::new(
        SqlMemoryBank::connect("sqlite::memory:")
            .await
            .expect("bank"),
    );
    let services = Services {
        mapper: Arc::new(MappingEngine::new(bank.clone())),
        reasoner: Arc::new(TwoTargets),
        planner: Arc::new(NoPathToObjects),
        policy: Arc::new(DetectionPolicy::default()),
        bank,
    };
    let simulator = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(dataset, simulator.clone(), simulator, services, "u/");
    let spec = RunSpec::split("val", Method::Awm);
    for id in &episode_ids {
        let run = executor
            .run_one(&spec, id, 0, None)
            .await
            .expect("the episode runs")
            .run;
        assert!(run.targets.len() >= 2, "{id}: targets {:?}", run.targets);
        // The longest run of turns without a move, and how many places the agent stood at.
        let mut longest = 0;
        let mut turns = 0;
        let mut places: Vec<[f64; 2]> = Vec::new();
        for s in &run.steps {
            if matches!(s.action, Action::RotateLeft | Action::RotateRight) {
                turns += 1;
                longest = longest.max(turns);
            } else {
                turns = 0;
            }
            let at = [s.pose.x, s.pose.z];
            if places
                .iter()
                .all(|p| (p[0] - at[0]).hypot(p[1] - at[1]) > 0.2)
            {
                places.push(at);
            }
        }
        assert!(
            longest < 12,
            "{id}: {longest} turns in a row in {} steps",
            run.steps.len()
        );
        assert!(
            places.len() >= 5,
            "{id}: the agent stood at only {} places in {} steps",
            places.len(),
            run.steps.len()
        );
    }
}
