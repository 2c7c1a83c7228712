//! `tpmddn arena run`: a built-in method (AWMSystem, an ablation, a baseline, the random agent)
//! evaluated on a running Arena as an outside agent is: it senses only what the Arena sends,
//! and the Arena scores it. The method's services (mapping, decision, planner) run in this
//! process over their own memory bank.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use tpmddn_app::entrant::{arena_client, enter, entrant_agent};
use tpmddn_app::{LocalConfig, local_services};
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::executor::RunSpec;
use tpmddn_proto::v1 as pb;

/// Arena client commands.
#[derive(Debug, Subcommand)]
pub enum ArenaCommand {
    /// Evaluate a built-in method on an Arena; prints SR, ISR, ISPL (percent), STL (steps).
    Run(RunArgs),
}

/// Most episodes `--episodes` may ask for (the Arena's own bound on an evaluation).
const MAX_EPISODES: usize = 10_000;

/// `arena run` arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The Arena (`http://HOST:PORT` or `HOST:PORT`).
    #[arg(long, default_value = "http://127.0.0.1:50058")]
    server: String,
    /// The participant's bearer token (`tpmddn participants add`).
    #[arg(long, env = "TPMDDN_TOKEN", hide_env_values = true)]
    token: String,
    /// The method: awm, an ablation (awm-no-block, ...) or a baseline; `random` too. Not the
    /// oracle, which reads ground truth the Arena never sends.
    #[arg(long, default_value = "awm")]
    method: Method,
    /// The public split to play.
    #[arg(long, default_value = "val")]
    split: String,
    /// The phase (default: the split's own).
    #[arg(long, default_value = "")]
    phase: String,
    /// Play the split's first N episodes (`SPLIT-0000` on); default every episode.
    #[arg(long, conflicts_with = "episode_ids")]
    episodes: Option<usize>,
    /// Play these episodes, comma-separated, in order.
    #[arg(long, value_delimiter = ',')]
    episode_ids: Vec<String>,
    /// The agent's name on the records (default the method's).
    #[arg(long)]
    agent_name: Option<String>,
    /// Episodes played at once (1 to 16), each by an agent of its own on the shared services.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    concurrency: u32,
    /// The method's seed (as `tpmddn bench --seed`).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The method's memory bank (default in memory, gone when the command ends).
    #[arg(
        long,
        env = "TPMDDN_AGENT_DATABASE_URL",
        default_value = "sqlite::memory:"
    )]
    database_url: String,
    /// The embedded reasoner's model directory (installed when missing).
    #[arg(long, env = "TPMDDN_MODEL_DIR")]
    model_dir: Option<PathBuf>,
    /// Print `{"sr", "isr", "ispl", "stl", "episodes", ...}` as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs an `arena` command.
pub fn run(command: ArenaCommand) -> anyhow::Result<()> {
    match command {
        ArenaCommand::Run(args) => run_method(args),
    }
}

fn episode_ids(args: &RunArgs) -> anyhow::Result<Vec<String>> {
    match args.episodes {
        Some(0) => anyhow::bail!("--episodes: at least 1"),
        Some(n) if n > MAX_EPISODES => anyhow::bail!("--episodes: at most {MAX_EPISODES}"),
        Some(n) => Ok((0..n).map(|i| format!("{}-{i:04}", args.split)).collect()),
        None => Ok(args.episode_ids.clone()),
    }
}

fn run_method(args: RunArgs) -> anyhow::Result<()> {
    let ids = episode_ids(&args)?;
    let spec = RunSpec {
        seed: args.seed,
        ..RunSpec::split(args.split.clone(), args.method)
    };
    let model_dir = args
        .model_dir
        .clone()
        .unwrap_or_else(tpmddn_decision::default_model_dir);
    if !matches!(args.method, Method::Random | Method::Oracle) {
        crate::reason_cmd::ensure_model(&model_dir)?;
    }
    let runtime = crate::multi_thread_runtime(None)?;
    runtime.block_on(async move {
        let config = LocalConfig {
            database_url: args.database_url.clone(),
            model_dir,
            noise_seed: args.seed,
            type_oracle: None,
        };
        let services = local_services(&config).await.with_context(|| {
            format!("starting the method's services over {}", args.database_url)
        })?;
        let agents = (0..args.concurrency)
            .map(|_| entrant_agent(&spec, services.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        let mut client = arena_client(&args.server).await?;
        let request = pb::StartEvaluationRequest {
            phase: args.phase.clone(),
            split: args.split.clone(),
            episode_ids: ids,
            agent_name: args
                .agent_name
                .clone()
                .unwrap_or_else(|| args.method.name().to_string()),
            concurrency: args.concurrency,
            ..Default::default()
        };
        let bar = ProgressBar::hidden();
        if !args.json {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        bar.set_style(ProgressStyle::with_template(
            "arena {msg} [{bar:30}] {pos}/{len} episodes, {elapsed}",
        )?);
        let played = enter(
            &mut client,
            &args.token,
            request,
            agents,
            &mut |ev| {
                bar.set_length(u64::from(ev.episodes_total));
                bar.set_message(ev.evaluation_id.clone());
            },
            &mut |_| bar.inc(1),
        )
        .await
        .with_context(|| format!("playing on the Arena at {}", args.server))?;
        bar.finish_and_clear();
        let summary = summary(&played.evaluation, &played.records);
        if args.json {
            crate::print_json(&summary)?;
        } else {
            println!(
                "{} on {} ({}): {} episodes, SR {} %, ISR {} %, ISPL {} %, STL {}",
                played.evaluation.agent_name,
                played.evaluation.split,
                played.evaluation.evaluation_id,
                summary["episodes"].as_array().map_or(0, Vec::len),
                summary["sr"],
                summary["isr"],
                summary["ispl"],
                summary["stl"],
            );
        }
        Ok(())
    })
}

/// The result as `tpmddn bench --json` and the Python client give it: SR, ISR, ISPL in
/// percent, STL in steps (null when no episode succeeded), and every episode's outcome.
fn summary(evaluation: &pb::Evaluation, records: &[pb::EpisodeRecord]) -> Value {
    let m = evaluation.metrics.clone().unwrap_or_default();
    let episodes: Vec<Value> = records
        .iter()
        .map(|r| {
            json!({
                "episode_id": r.episode_id,
                "success": r.success,
                "steps": r.steps,
                "stop_reason": r.stop_reason().as_str_name(),
                "isr": crate::percent(r.isr),
                "ispl": crate::percent(r.ispl),
                "subtasks_found": r.subtasks.iter().filter(|s| s.found).count(),
                "subtasks": r.subtasks.len(),
                "error": r.error.as_ref().map(|e| e.message.clone()),
            })
        })
        .collect();
    json!({
        "evaluation_id": evaluation.evaluation_id,
        "agent": evaluation.agent_name,
        "participant": evaluation.participant,
        "phase": evaluation.phase,
        "split": evaluation.split,
        "sr": crate::percent(m.sr),
        "isr": crate::percent(m.isr),
        "ispl": crate::percent(m.ispl),
        "stl": m.stl.map(|v| (v * 100.0).round() / 100.0),
        "subtasks": m.subtasks,
        "subtasks_found": m.subtasks_found,
        "episodes": episodes,
    })
}
