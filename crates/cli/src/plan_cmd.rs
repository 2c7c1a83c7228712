//! `tpmddn plan ...`: the motion planner on its own — plan to objects in generated houses,
//! execute the actions in the simulator (through the `Simulator` port), and report.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::{Args, Subcommand};
use serde_json::json;
use tpmddn_bench::planner_eval::{
    Task, choose_hidden_obstacle, ground_truth_grid, nearest_object_task, sample_tasks,
};
use tpmddn_core::planning::{PlanOutcome, PlannerSettings};
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{AgentConfig, SceneSource, SessionSpec};
use tpmddn_planner::AffordancePlanner;
use tpmddn_planner::execute::{ExecutionEnd, ExecutionLimits, execute};
use tpmddn_planner::{PlanReport, Sampling};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::engine::PreparedHouse;

use picture::plan_png;

mod picture;

/// What the planner's grid is, as printed.
const GRID_SOURCE: &str = "the simulator's ground-truth navigable grid (made conservative by half a cell; MASMap's grids replace it when mapping lands)";

/// Planner commands.
#[derive(Debug, Subcommand)]
pub enum PlanCommand {
    /// Plan from each dataset episode's start to each subtask's nearest satisfying object (or,
    /// with `--generated`, from random starts to random objects in generated houses), execute
    /// in the simulator with the Adaptive Error Corrector, and print the reach rate,
    /// collisions and mean planning time.
    Eval(PlanEvalArgs),
}

/// Settings of `tpmddn plan eval`.
#[derive(Debug, Args)]
pub struct PlanEvalArgs {
    /// The dataset split whose episodes are planned in (`train`, `val`, `test`, `test-long`):
    /// from each episode's start to each subtask's nearest satisfying object.
    #[arg(long, default_value = "val")]
    split: String,
    /// Plan in generated houses of `--asset-split` instead, from random starts to random
    /// objects (`--houses`, `--seed`; `--episodes` then counts tasks).
    #[arg(long)]
    generated: bool,
    /// Asset split of the generated houses (train, val, test), with `--generated`.
    #[arg(long, default_value = "val")]
    asset_split: AssetSplit,
    /// Number of generated houses (seeds `seed`, `seed + 1`, ...).
    #[arg(long, default_value_t = 10)]
    houses: u64,
    /// First house seed; also seeds the tasks.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes in all, spread evenly over the houses.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// Hide one obstacle on the way from the planner's grid in every episode (the corrector's
    /// test).
    #[arg(long)]
    hidden_obstacles: bool,
    /// Switch BlockCorrect off (ablation).
    #[arg(long)]
    no_block_correct: bool,
    /// Switch BeyondCorrect off (ablation).
    #[arg(long)]
    no_beyond_correct: bool,
    /// Cell size of the planner's grid, metres.
    #[arg(long, default_value_t = 0.05)]
    cell_m: f64,
    /// Write a picture of each episode's plan (affordance map, path, waypoints, the executed
    /// trajectory) into this folder.
    #[arg(long)]
    pictures: Option<PathBuf>,
    /// The dataset folder.
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// One house to plan in: its seed, scene source, prepared house, tasks and how many to run.
type Batch = (u64, SceneSource, Arc<PreparedHouse>, Vec<Task>, usize);

/// The houses to plan in and their tasks: generated houses with random tasks, or the
/// episodes of a dataset split with one task a subtask.
fn batches(
    args: &PlanEvalArgs,
    engine: &SimulatorEngine,
    agent: &AgentConfig,
) -> anyhow::Result<Vec<Batch>> {
    let mut out = Vec::new();
    if !args.generated {
        let name = &args.split;
        let path = tpmddn_bench::generate::split_path(&args.data, name);
        let split = tpmddn_bench::Split::load(
            &path,
            tpmddn_simulator::Catalogue::embedded().object_types(),
        )
        .with_context(|| format!("loading split {name:?} from {}", path.display()))?;
        for ep in split.episodes.iter().take(args.episodes) {
            let source = ep.house.scene_source();
            let house = engine
                .prepare(&source, agent)
                .map_err(|e| anyhow::anyhow!("episode {}: {e}", ep.episode_id))?;
            let tasks: Vec<Task> = ep
                .subtasks
                .iter()
                .filter_map(|s| {
                    let ids: Vec<u32> = s.objects.iter().map(|o| o.id).collect();
                    nearest_object_task(&house, ep.start_pose, &ids)
                })
                .collect();
            let n = tasks.len();
            out.push((ep.house.seed, source, house, tasks, n));
        }
        return Ok(out);
    }
    let per_house = args.episodes.div_ceil(args.houses as usize);
    for h in 0..args.houses {
        let seed = args.seed + h;
        let source = SceneSource::Generated {
            seed,
            rooms: None,
            asset_split: Some(args.asset_split.to_string()),
        };
        let house = engine
            .prepare(&source, agent)
            .map_err(|e| anyhow::anyhow!("house {seed}: {e}"))?;
        let grid = ground_truth_grid(&house, agent.radius_m, args.cell_m, &[]);
        let tasks = sample_tasks(&house, agent, &grid, per_house * 4, seed ^ 0x5EED);
        out.push((seed, source, house, tasks, per_house));
    }
    Ok(out)
}

pub fn run(command: PlanCommand) -> anyhow::Result<()> {
    match command {
        PlanCommand::Eval(args) => eval(args),
    }
}

#[derive(Default)]
struct Totals {
    episodes: u32,
    skipped_unreachable: u32,
    skipped_no_hidden: u32,
    reached: u32,
    collisions: u32,
    out_of_bounds: u32,
    corrections: u32,
    loops: u32,
    no_path: u32,
    budget_spent: u32,
    hidden_met: u32,
    actions: u64,
    plan_ms: Vec<f64>,
}

fn eval(args: PlanEvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.houses > 0, "--houses must be at least 1");
    anyhow::ensure!(
        args.cell_m >= 0.02 && args.cell_m <= 0.2,
        "--cell-m must be in [0.02, 0.2] metres"
    );
    let runtime = crate::current_thread_runtime()?;
    let engine = Arc::new(SimulatorEngine::default());
    let simulator: Arc<dyn Simulator> = engine.clone();
    let agent = AgentConfig::default();
    let settings = PlannerSettings {
        block_correct: !args.no_block_correct,
        beyond_correct: !args.no_beyond_correct,
        agent_radius_m: agent.radius_m,
        move_step_m: agent.move_step_m,
        rotate_step_deg: agent.rotate_step_deg,
        ..PlannerSettings::default()
    };
    if let Some(dir) = &args.pictures {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let planner = AffordancePlanner;
    let mut t = Totals::default();
    let by_dataset = !args.generated;
    for (seed, source, house, tasks, per_house) in batches(&args, &engine, &agent)? {
        let grid = ground_truth_grid(&house, agent.radius_m, args.cell_m, &[]);
        let mut done = 0usize;
        for task in tasks {
            if done == per_house || (!by_dataset && t.episodes as usize == args.episodes) {
                break;
            }
            if !task.reachable {
                t.skipped_unreachable += 1;
                continue;
            }
            let (hidden, mut plan_grid) = if args.hidden_obstacles {
                let route = |grid: &_| {
                    let target = task.target();
                    let report =
                        planner.plan_on(grid, &task.start, &target, &settings, Sampling::Normal);
                    report.ok()?.into_route()
                };
                match choose_hidden_obstacle(&house, &task, &settings, args.cell_m, route) {
                    Some((id, g)) => (Some(id), g),
                    None => {
                        t.skipped_no_hidden += 1;
                        continue;
                    }
                }
            } else {
                (None, grid.clone())
            };
            let picture_grid = plan_grid.clone();
            let session = runtime
                .block_on(simulator.create_session(SessionSpec {
                    scene: source.clone(),
                    agent,
                    start_pose: Some(task.start),
                    start_seed: 0,
                }))
                .map_err(|e| anyhow::anyhow!("opening a session: {e}"))?
                .session_id;
            let run = execute(
                &planner,
                &mut plan_grid,
                task.start,
                &task.target(),
                &settings,
                ExecutionLimits::default(),
                |action| {
                    let o = runtime.block_on(simulator.step(&session, action))?;
                    Ok((o.feedback, o.pose))
                },
            );
            runtime
                .block_on(simulator.close_session(&session))
                .map_err(|e| anyhow::anyhow!("closing a session: {e}"))?;
            let run = run.map_err(|e| anyhow::anyhow!("house {seed}: {e}"))?;
            let reached = task.reached_by(&run.final_pose);
            t.episodes += 1;
            t.reached += u32::from(reached);
            t.collisions += run.collisions;
            t.out_of_bounds += run.out_of_bounds;
            t.corrections += run.corrections;
            t.actions += u64::from(run.actions);
            t.hidden_met += u32::from(hidden.is_some() && run.collisions > 0);
            match &run.end {
                ExecutionEnd::Loop(_) => t.loops += 1,
                ExecutionEnd::NoPath(_) => t.no_path += 1,
                ExecutionEnd::BudgetSpent => t.budget_spent += 1,
                ExecutionEnd::PlanDone => {}
            }
            t.plan_ms.extend(&run.plan_ms);
            if let Some(dir) = &args.pictures {
                let report: PlanReport = planner
                    .plan_on(
                        &picture_grid,
                        &task.start,
                        &task.target(),
                        &settings,
                        Sampling::Normal,
                    )
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                if let Some(map) = &report.affordance {
                    let plan = match &report.outcome {
                        PlanOutcome::Plan(p) => Some(p),
                        PlanOutcome::NoPath(_) => None,
                    };
                    let title = format!(
                        "house {seed} episode {done}: to {} ({}){}",
                        task.object_type,
                        if reached { "reached" } else { "missed" },
                        hidden
                            .map(|id| format!(", hidden obstacle {id}"))
                            .unwrap_or_default()
                    );
                    let png = plan_png(
                        &house.scene,
                        map,
                        plan,
                        &run.poses,
                        &task.start,
                        &task.target(),
                        &title,
                    )?;
                    let path = dir.join(format!("plan-h{seed}-e{done}.png"));
                    std::fs::write(&path, png)
                        .with_context(|| format!("writing {}", path.display()))?;
                }
            }
            done += 1;
        }
    }
    anyhow::ensure!(t.episodes > 0, "no reachable episode was drawn");
    let reach_rate = f64::from(t.reached) / f64::from(t.episodes);
    let n = t.plan_ms.len().max(1) as f64;
    let plan_ms_mean = t.plan_ms.iter().sum::<f64>() / n;
    let plan_ms_max = t.plan_ms.iter().copied().fold(0.0, f64::max);
    if args.json {
        return crate::print_json(&json!({
            "dataset_split": (!args.generated).then_some(&args.split),
            "reach_rate": reach_rate,
            "collisions": t.collisions,
            "plan_ms_mean": plan_ms_mean,
            "plan_ms_max": plan_ms_max,
            "plans": t.plan_ms.len(),
            "episodes": t.episodes,
            "reached": t.reached,
            "out_of_bounds": t.out_of_bounds,
            "corrections": t.corrections,
            "loops": t.loops,
            "no_path": t.no_path,
            "budget_spent": t.budget_spent,
            "actions": t.actions,
            "hidden_obstacles": args.hidden_obstacles,
            "hidden_obstacle_met": t.hidden_met,
            "skipped_unreachable": t.skipped_unreachable,
            "skipped_no_hidden_obstacle": t.skipped_no_hidden,
            "block_correct": settings.block_correct,
            "beyond_correct": settings.beyond_correct,
            "split": args.split,
            "asset_split": args.asset_split.to_string(),
            "generated": args.generated,
            "houses": args.houses,
            "seed": args.seed,
            "cell_m": args.cell_m,
            "planner_grid": GRID_SOURCE,
        }));
    }
    match (!args.generated).then_some(&args.split) {
        Some(name) => println!(
            "plan eval: {} tasks (each subtask's nearest satisfying object from the start) of the \
             first {} episodes of split {name}, cell {} m",
            t.episodes, args.episodes, args.cell_m
        ),
        None => println!(
            "plan eval: {} episodes in {} generated {} houses (seeds {}..={}), cell {} m",
            t.episodes,
            args.houses,
            args.asset_split,
            args.seed,
            args.seed + args.houses - 1,
            args.cell_m
        ),
    }
    println!("planner grid: {GRID_SOURCE}");
    if args.hidden_obstacles {
        println!(
            "hidden obstacles: one a episode, met (collided with) in {} of {}",
            t.hidden_met, t.episodes
        );
    }
    println!(
        "reach rate {:.3} ({}/{} within 1.5 m of the object), collisions {}, out of bounds {}",
        reach_rate, t.reached, t.episodes, t.collisions, t.out_of_bounds
    );
    println!(
        "corrections {}, loops {}, no path {}, budget spent {}; {} actions",
        t.corrections, t.loops, t.no_path, t.budget_spent, t.actions
    );
    println!(
        "planning time: mean {plan_ms_mean:.2} ms, max {plan_ms_max:.2} ms over {} plans",
        t.plan_ms.len()
    );
    println!(
        "skipped: {} unreachable tasks{}",
        t.skipped_unreachable,
        if args.hidden_obstacles {
            format!(
                ", {} without an obstacle on the way to hide",
                t.skipped_no_hidden
            )
        } else {
            String::new()
        }
    );
    Ok(())
}
