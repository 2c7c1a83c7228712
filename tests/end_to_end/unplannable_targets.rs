//! AWMSystem does not turn on the spot between targets it cannot plan to: a target no path
//! was found to from where the agent stands is not chosen again from there, so with two such
//! targets taken in turn (which the paper's loop rule, looking only at the latest target,
//! never excludes) the agent explores instead; and an exploration goal the planner cannot take
//! it nearer is not chosen again either.

use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_bench::episode::Dataset;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, EXPLORE_TARGET, ExploreDirection, LocateAnswer,
    LocateDecision, LocateLlm, LocateRequest, LocateTarget, N_TOLERANCE, StatusAnswer, StatusMllm,
    StatusRequest, Subtask, loop_exclusions, merge_exclusions,
};
use tpmddn_core::planning::{
    CorrectRequest, CorrectResponse, NoPath, NoPathReason, Plan, PlanOutcome, PlanRequest, Planner,
};
use tpmddn_core::{Action, CoreError};
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::executor::RunSpec;
use tpmddn_orchestrator::runner::Executor;
use tpmddn_planner::AffordancePlanner;
use tpmddn_simulator::SimulatorEngine;

/// No path to any object; exploration goals by the real planner, except those within
/// `no_move_within_m` of the agent: an empty plan, as the planner gives when no affordable cell
/// lies nearer the goal than the agent's own.
struct NoPathToObjects {
    no_move_within_m: f64,
}

#[async_trait]
impl Planner for NoPathToObjects {
    async fn plan(&self, request: PlanRequest) -> Result<PlanOutcome, CoreError> {
        if request.target.object_class == EXPLORE_TARGET {
            let at = [request.start.x, request.start.z];
            let goal = request.target.position;
            if (goal[0] - at[0]).hypot(goal[1] - at[1]) <= self.no_move_within_m {
                return Ok(PlanOutcome::Plan(Plan {
                    path: vec![at],
                    waypoints: vec![at],
                    actions: Vec::new(),
                    waypoint_action_ends: vec![0],
                    path_length_m: 0.0,
                    goal: at,
                    affordance: None,
                }));
            }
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
/// lowest memory ids of those over 2.5 m away, whichever is not excluded (the request's
/// `do_not_select` and the loop rule, as the decision service applies them), and explores ahead
/// when both are; StatusMLLM never judges anything done.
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

/// Runs the first `episodes` val episodes with AWMSystem on the doubles above and checks that no
/// exploration goal was chosen again near one chosen before from the same place and, with
/// `keeps_moving`, that the agent never turned 12 times in a row and stood at five places at
/// least in each.
async fn run_on_doubles(planner: NoPathToObjects, episodes: usize, keeps_moving: bool) {
    let split = crate::support::val_split();
    let episode_ids: Vec<String> = split
        .episodes
        .iter()
        .take(episodes)
        .map(|e| e.episode_id.clone())
        .collect();
    let dataset = Arc::new(Dataset::new([split]));
    let services =
        crate::support::in_memory_services(Arc::new(TwoTargets), Arc::new(planner)).await;
    let simulator = Arc::new(SimulatorEngine::default());
    let executor = Executor::new(dataset, simulator.clone(), simulator, services, "u/");
    let spec = RunSpec::split("val", Method::Awm);
    for id in &episode_ids {
        let run = executor
            .run_one(&spec, id, 0, None)
            .await
            .expect("the episode runs")
            .run;
        let start = [run.record.start_pose.x, run.record.start_pose.z];
        assert!(run.targets.len() >= 2, "{id}: targets {:?}", run.targets);
        // No exploration goal is chosen again near one chosen before from the same place.
        let stood_at = |step: u32| {
            run.steps
                .iter()
                .rev()
                .find(|s| s.step <= step)
                .map_or(start, |s| [s.pose.x, s.pose.z])
        };
        let explored: Vec<_> = run
            .targets
            .iter()
            .filter(|t| t.target_object == EXPLORE_TARGET)
            .collect();
        for (i, a) in explored.iter().enumerate() {
            for b in &explored[i + 1..] {
                let (pa, pb) = (stood_at(a.step), stood_at(b.step));
                let same_place = (pa[0] - pb[0]).hypot(pa[1] - pb[1]) < 0.1;
                let apart = (a.position_xz[0] - b.position_xz[0])
                    .hypot(a.position_xz[1] - b.position_xz[1]);
                assert!(
                    !same_place || apart >= 0.5,
                    "{id}: exploration goal {:?} chosen at step {} and again at {} from {pa:?}",
                    a.position_xz,
                    a.step,
                    b.step
                );
            }
        }
        if !keeps_moving {
            continue;
        }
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_unplannable_targets_do_not_keep_the_agent_turning_on_the_spot() {
    let planner = NoPathToObjects {
        no_move_within_m: 0.0,
    };
    run_on_doubles(planner, 3, true).await;
}

/// Every exploration goal within 2.5 m needs no move (the agent's known floor then ends where
/// it stands): each is a failure, not chosen again from there (recorded as reached, the same
/// goal was chosen again and again, the agent turning between).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn exploration_goals_that_need_no_move_are_not_chosen_again_from_there() {
    let planner = NoPathToObjects {
        no_move_within_m: 2.5,
    };
    run_on_doubles(planner, 10, false).await;
}
