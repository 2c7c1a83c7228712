//! In generated houses (asset split val), with the ground-truth grid: the planned actions,
//! executed in the simulator, reach within ε_dis of the target in >= 99% of reachable cases
//! and never collide; with one obstacle hidden from the planner, the corrector still arrives in
//! >= 90% of the cases.

use tpmddn_bench::planner_eval::{Task, choose_hidden_obstacle, ground_truth_grid, sample_tasks};
use tpmddn_core::planning::PlannerSettings;
use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
use tpmddn_planner::AffordancePlanner;
use tpmddn_planner::Sampling::Normal;
use tpmddn_planner::execute::{ExecutionEnd, ExecutionLimits, execute};
use tpmddn_simulator::SimulatorEngine;

const CELL_M: f64 = 0.05;

fn source(seed: u64) -> SceneSource {
    SceneSource::Generated {
        seed,
        rooms: None,
        asset_split: Some("val".into()),
    }
}

struct Outcome {
    plan_ms: Vec<f64>,
    reached: bool,
    collisions: u32,
    corrections: u32,
    end: ExecutionEnd,
}

fn run(
    engine: &SimulatorEngine,
    seed: u64,
    task: &Task,
    grid: &mut tpmddn_core::planning::PlanningGrid,
    settings: &PlannerSettings,
) -> Outcome {
    let session = engine
        .open(SessionSpec {
            scene: source(seed),
            agent: AgentConfig::default(),
            start_pose: Some(task.start),
            start_seed: 0,
        })
        .unwrap()
        .session_id;
    let execution = execute(
        &AffordancePlanner,
        grid,
        task.start,
        &task.target(),
        settings,
        ExecutionLimits::default(),
        |a| {
            let o = engine.step_session(&session, a)?;
            Ok((o.feedback, o.pose))
        },
    )
    .unwrap();
    engine.close(&session).unwrap();
    Outcome {
        plan_ms: execution.plan_ms.clone(),
        reached: task.reached_by(&execution.final_pose),
        collisions: execution.collisions,
        corrections: execution.corrections,
        end: execution.end,
    }
}

#[test]
fn planned_actions_reach_reachable_targets_without_collisions() {
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let settings = PlannerSettings::default();
    let (mut reachable, mut reached, mut collisions) = (0, 0, 0);
    let mut plan_ms = Vec::new();
    let mut failures = Vec::new();
    for seed in 1..=12u64 {
        let house = engine.prepare(&source(seed), &agent).unwrap();
        let grid = ground_truth_grid(&house, agent.radius_m, CELL_M, &[]);
        for task in sample_tasks(&house, &agent, &grid, 15, seed * 7) {
            if !task.reachable {
                continue;
            }
            reachable += 1;
            let mut g = grid.clone();
            let o = run(&engine, seed, &task, &mut g, &settings);
            collisions += o.collisions;
            plan_ms.extend(o.plan_ms);
            if o.reached {
                reached += 1;
            } else {
                failures.push(format!("house {seed}: {task:?} -> {:?}", o.end));
            }
        }
    }
    let rate = f64::from(reached) / f64::from(reachable);
    eprintln!(
        "reached {reached}/{reachable} ({:.1}%), collisions {collisions}, mean planning time \
         {:.2} ms (test profile)",
        rate * 100.0,
        plan_ms.iter().sum::<f64>() / plan_ms.len().max(1) as f64
    );
    for f in &failures {
        eprintln!("  {f}");
    }
    assert!(reachable >= 150, "too few reachable tasks: {reachable}");
    assert!(rate >= 0.99, "reach rate {rate:.3} < 0.99");
    assert_eq!(collisions, 0, "the ground-truth plans collided");
}

#[test]
fn the_corrector_arrives_around_a_hidden_obstacle() {
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    let settings = PlannerSettings::default();
    let (mut cases, mut reached, mut met) = (0, 0, 0);
    let mut failures = Vec::new();
    for seed in 21..=36u64 {
        let house = engine.prepare(&source(seed), &agent).unwrap();
        let grid = ground_truth_grid(&house, agent.radius_m, CELL_M, &[]);
        for task in sample_tasks(&house, &agent, &grid, 8, seed * 13) {
            if !task.reachable {
                continue;
            }
            let route = |grid: &_| {
                let target = task.target();
                let report =
                    AffordancePlanner.plan_on(grid, &task.start, &target, &settings, Normal);
                report.ok()?.into_route()
            };
            let Some((hidden, mut g)) =
                choose_hidden_obstacle(&house, &task, &settings, CELL_M, route)
            else {
                continue;
            };
            cases += 1;
            let o = run(&engine, seed, &task, &mut g, &settings);
            if o.collisions > 0 {
                met += 1;
            }
            if o.reached {
                reached += 1;
            } else {
                failures.push(format!(
                    "house {seed}: hidden {hidden}, {task:?} -> {:?} after {} corrections",
                    o.end, o.corrections
                ));
            }
        }
    }
    let rate = f64::from(reached) / f64::from(cases);
    eprintln!(
        "hidden obstacle: reached {reached}/{cases} ({:.1}%), obstacle met in {met}",
        rate * 100.0
    );
    for f in &failures {
        eprintln!("  {f}");
    }
    assert!(
        cases >= 30,
        "too few cases with a hidden obstacle on the way: {cases}"
    );
    assert!(
        met * 2 >= cases,
        "the hidden obstacle was met in only {met}/{cases} cases"
    );
    assert!(
        rate >= 0.90,
        "reach rate with a hidden obstacle {rate:.3} < 0.90"
    );
}
