//! `tpmddn eval`: run a reference agent on a dataset split and print the paper's Table 1
//! columns (STL, ISR, SR, ISPL).

use std::io::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use tpmddn_bench::agents::{Agent, OracleAgent, RandomAgent};
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_bench::generate::split_path;
use tpmddn_bench::measures::DEFAULT_SUCCESS_DISTANCE_M;
use tpmddn_bench::{EpisodeRecord, Split};
use tpmddn_simulator::{Catalogue, SimulatorEngine};

/// The reference agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AgentKind {
    /// Ground-truth shortest paths, best subtask order.
    Oracle,
    /// Uniform over the six actions, seeded.
    Random,
}

/// What to evaluate.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The agent.
    #[arg(long, value_enum)]
    agent: AgentKind,
    /// The dataset split (`train`, `val`, `test`, `test-long`).
    #[arg(long, default_value = "test")]
    split: String,
    /// The dataset folder.
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: PathBuf,
    /// Only the first N episodes of the split.
    #[arg(long)]
    episodes: Option<usize>,
    /// Run seed (the random agent's episodes are seeded from it, the episode id and the
    /// repeat).
    #[arg(long, env = "TPMDDN_SEED", default_value_t = 0)]
    seed: u64,
    /// Step budget Len_max overriding the episodes' own (50; 150 for test-long).
    #[arg(long)]
    max_steps: Option<u32>,
    /// Success distance ε_dis, metres.
    #[arg(long, default_value_t = DEFAULT_SUCCESS_DISTANCE_M)]
    success_distance: f64,
    /// Folder for `episodes.jsonl` (one record per episode) and `metrics.json`; default
    /// `out/eval/<agent>-<split>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the measures as JSON (rates in percent).
    #[arg(long)]
    json: bool,
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let path = split_path(&args.data, &args.split);
    let split = Split::load(&path, Catalogue::embedded().object_types())
        .with_context(|| format!("loading split {:?}", args.split))?;
    let mut episodes = split.episodes;
    if let Some(n) = args.episodes {
        episodes.truncate(n);
    }
    if episodes.is_empty() {
        bail!("no episodes to run");
    }
    let agent_name = match args.agent {
        AgentKind::Oracle => "oracle",
        AgentKind::Random => "random",
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/eval/{agent_name}-{}", args.split)));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let settings = EvalSettings {
        success_distance_m: args.success_distance,
        max_steps: args.max_steps,
        ..EvalSettings::default()
    };
    let engine = Arc::new(SimulatorEngine::default());
    let evaluator = Evaluator::new(engine.clone(), engine.clone(), settings)?;
    let mut agent: Box<dyn Agent> = match args.agent {
        AgentKind::Oracle => Box::new(OracleAgent::new(engine.clone())),
        AgentKind::Random => Box::new(RandomAgent::new(args.seed)),
    };
    let bar = ProgressBar::new(episodes.len() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{prefix} [{elapsed_precise}] {bar:40} {pos}/{len} episodes {msg}",
    )?);
    bar.set_prefix(format!("{agent_name} on {}", args.split));
    let records_path = out.join("episodes.jsonl");
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(&records_path)
            .with_context(|| format!("creating {}", records_path.display()))?,
    );
    let mut write_error: Option<anyhow::Error> = None;
    let mut found = 0usize;
    let mut on_record = |r: &EpisodeRecord| {
        found += usize::from(r.success);
        bar.inc(1);
        bar.set_message(format!("{found} fully successful"));
        let line = serde_json::to_string(r)
            .map_err(anyhow::Error::from)
            .and_then(|l| writeln!(file, "{l}").map_err(anyhow::Error::from));
        if let Err(e) = line {
            write_error.get_or_insert(e);
        }
    };
    let runtime = crate::current_thread_runtime()?;
    let report = runtime.block_on(evaluator.run(agent.as_mut(), &episodes, 0, &mut on_record));
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e.context(format!("writing {}", records_path.display())));
    }
    file.flush()?;
    drop(file);
    let m = &report.metrics;
    let pct = crate::percent;
    let summary = json!({
        "agent": agent_name,
        "split": args.split,
        "episodes": m.episodes,
        "errors": m.errors,
        "stl": m.stl.map(|v| (v * 100.0).round() / 100.0),
        "isr": pct(m.isr),
        "sr": pct(m.sr),
        "ispl": pct(m.ispl),
        "subtasks": m.subtasks,
        "subtasks_found": m.subtasks_found,
        "mean_steps": (m.mean_steps * 100.0).round() / 100.0,
        "success_distance_m": settings.success_distance_m,
        "max_steps": args.max_steps,
        "seed": args.seed,
        "out": out.display().to_string(),
    });
    let metrics_path = out.join("metrics.json");
    std::fs::write(
        &metrics_path,
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("writing {}", metrics_path.display()))?;
    if args.json {
        crate::print_json(&summary)?;
    } else {
        println!(
            "{:<8} {:<10} {:>8} {:>8} {:>8} {:>8} {:>8}",
            "agent", "split", "episodes", "STL", "ISR", "SR", "ISPL"
        );
        println!(
            "{:<8} {:<10} {:>8} {:>8} {:>8.2} {:>8.2} {:>8.2}",
            agent_name,
            args.split,
            m.episodes,
            m.stl.map_or_else(|| "-".to_string(), |v| format!("{v:.2}")),
            m.isr * 100.0,
            m.sr * 100.0,
            m.ispl * 100.0
        );
        println!("per-episode records: {}", records_path.display());
    }
    if m.errors > 0 {
        let first = report
            .records
            .iter()
            .find_map(|r| r.error.clone())
            .unwrap_or_default();
        bail!(
            "{} episodes ended in an error; the first: {first}",
            m.errors
        );
    }
    Ok(())
}
