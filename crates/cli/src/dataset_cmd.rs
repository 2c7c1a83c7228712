//! `tpmddn dataset ...`: generate the TP-MDDN splits and print their statistics.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Subcommand;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde_json::json;
use tpmddn_bench::DemandCatalogue;
use tpmddn_bench::generate::{
    GenerationSettings, SPLIT_NAMES, generate_split, load_splits, split_path, standard_splits,
    write_split,
};
use tpmddn_bench::stats::{SplitStats, split_stats};
use tpmddn_simulator::Catalogue;

/// Dataset commands.
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Generate the splits (train, val, test, test-long) from the demand catalogue and the
    /// house generator; reproducible byte for byte.
    Generate {
        /// The demand catalogue (JSONL).
        #[arg(
            long,
            env = "TPMDDN_DEMANDS",
            default_value = "data/demands/demands.jsonl"
        )]
        demands: PathBuf,
        /// The dataset folder to write `<split>.jsonl` files to.
        #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
        out: PathBuf,
        /// Only these splits (repeatable); all when absent.
        #[arg(long = "split")]
        splits: Vec<String>,
        /// Compare with the files in `--out` instead of writing; fails if any differs.
        #[arg(long)]
        check: bool,
        /// Splits generated at the same time (each split is one thread).
        #[arg(long, env = "TPMDDN_JOBS", default_value_t = 2)]
        jobs: usize,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Load (and so validate) the splits and print, per split, episodes, houses, subtasks,
    /// distinct demands and object types.
    Stats {
        /// The dataset folder.
        #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
        data: PathBuf,
        /// Only these splits (repeatable); every standard split present when absent.
        #[arg(long = "split")]
        splits: Vec<String>,
        /// Print the statistics as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(command: DatasetCommand) -> anyhow::Result<()> {
    match command {
        DatasetCommand::Generate {
            demands,
            out,
            splits,
            check,
            jobs,
            json,
        } => generate(demands, out, splits, check, jobs, json),
        DatasetCommand::Stats { data, splits, json } => stats(data, splits, json),
    }
}

fn generate(
    demands: PathBuf,
    out: PathBuf,
    splits: Vec<String>,
    check: bool,
    jobs: usize,
    json: bool,
) -> anyhow::Result<()> {
    let catalogue = Catalogue::embedded();
    let demands = DemandCatalogue::load(&demands, catalogue.object_types())
        .with_context(|| format!("loading the demand catalogue {}", demands.display()))?;
    let mut plans = standard_splits();
    if !splits.is_empty() {
        if let Some(bad) = splits.iter().find(|s| !SPLIT_NAMES.contains(&s.as_str())) {
            bail!(
                "unknown split {bad:?}; the splits are {}",
                SPLIT_NAMES.join(", ")
            );
        }
        plans.retain(|p| splits.contains(&p.name));
    }
    let settings = GenerationSettings::default();
    let started = Instant::now();
    let bars = MultiProgress::new();
    let style = ProgressStyle::with_template(
        "{prefix:>10} [{elapsed_precise}] {bar:40} {pos}/{len} episodes",
    )?;
    let jobs = jobs.max(1);
    let mut results = Vec::new();
    for chunk in plans.chunks(jobs) {
        let chunk_results: Vec<_> = std::thread::scope(|s| {
            let handles: Vec<_> = chunk
                .iter()
                .map(|plan| {
                    let bar = bars.add(ProgressBar::new(plan.episodes as u64));
                    bar.set_style(style.clone());
                    bar.set_prefix(plan.name.clone());
                    let demands = &demands;
                    s.spawn(move || {
                        let r = generate_split(plan, demands, catalogue, &settings, &mut |n| {
                            bar.set_position(n as u64)
                        });
                        bar.finish();
                        r
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .map_err(|_| anyhow::anyhow!("a generator thread panicked"))
                })
                .collect()
        });
        for r in chunk_results {
            results.push(r??);
        }
    }
    let mut summary = Vec::new();
    let mut differs = Vec::new();
    for (split, report) in &results {
        let path = split_path(&out, &split.header.split);
        let text = split.to_jsonl()?;
        let status = if check {
            let same = std::fs::read_to_string(&path).is_ok_and(|old| old == text);
            if !same {
                differs.push(path.display().to_string());
            }
            if same { "identical" } else { "differs" }
        } else {
            write_split(&out, split)?;
            "written"
        };
        summary.push(json!({
            "split": split.header.split,
            "file": path.display().to_string(),
            "status": status,
            "episodes": split.episodes.len(),
            "houses": split.header.houses,
            "bytes": text.len(),
            "houses_tried": report.houses_tried,
            "oracle_calls": report.oracle_calls,
            "oracle_rejections": report.oracle_rejections,
            "seconds": report.seconds,
        }));
    }
    let seconds = started.elapsed().as_secs_f64();
    if json {
        crate::print_json(&json!({
            "demands": demands.len(),
            "demands_fnv1a64": demands.fingerprint(),
            "splits": summary,
            "seconds": seconds,
        }))?;
    } else {
        println!(
            "demand catalogue: {} demands (fnv1a64 {})",
            demands.len(),
            demands.fingerprint()
        );
        for s in &summary {
            println!(
                "{:>10}: {} episodes over {} houses, {} bytes, {} ({} houses tried, {} of {} oracle candidates rejected, {:.1} s)",
                s["split"].as_str().unwrap_or("?"),
                s["episodes"],
                s["houses"],
                s["bytes"],
                s["status"].as_str().unwrap_or("?"),
                s["houses_tried"],
                s["oracle_rejections"],
                s["oracle_calls"],
                s["seconds"].as_f64().unwrap_or(0.0),
            );
        }
        println!("total {seconds:.1} s");
    }
    if !differs.is_empty() {
        bail!(
            "regenerated splits differ from the committed files: {}",
            differs.join(", ")
        );
    }
    Ok(())
}

fn stats(data: PathBuf, splits: Vec<String>, json: bool) -> anyhow::Result<()> {
    let names: Vec<String> = if splits.is_empty() {
        SPLIT_NAMES
            .iter()
            .filter(|n| split_path(&data, n).exists())
            .map(|n| n.to_string())
            .collect()
    } else {
        splits
    };
    if names.is_empty() {
        bail!(
            "no split files in {} (run `tpmddn dataset generate`)",
            data.display()
        );
    }
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let loaded = load_splits(&data, &refs, Catalogue::embedded().object_types())?;
    let train = match loaded.get("train") {
        Some(t) => Some(t.clone()),
        None if split_path(&data, "train").exists() => Some(
            load_splits(&data, &["train"], Catalogue::embedded().object_types())?
                .remove("train")
                .context("train split")?,
        ),
        None => None,
    };
    let stats: Vec<SplitStats> = refs
        .iter()
        .filter_map(|n| loaded.get(*n))
        .map(|s| split_stats(s, train.as_ref()))
        .collect();
    if json {
        crate::print_json(&json!({
            "data": data.display().to_string(),
            "splits": stats,
        }))?;
        return Ok(());
    }
    println!(
        "{:<10} {:>8} {:>7} {:>8} {:>8} {:>8} {:>6} {:>9} {:>10} {:>11}",
        "split",
        "episodes",
        "houses",
        "subtasks",
        "demands",
        "obj.types",
        "assets",
        "Len_max",
        "oracle avg",
        "shared/train"
    );
    for s in &stats {
        println!(
            "{:<10} {:>8} {:>7} {:>8} {:>8} {:>8} {:>6} {:>9} {:>10.1} {:>11}",
            s.split,
            s.episodes,
            s.houses,
            s.subtasks,
            s.demands,
            s.object_types,
            s.asset_split,
            s.max_steps,
            s.mean_oracle_steps,
            if s.split == "train" {
                "-".to_string()
            } else {
                s.demands_shared_with_train.to_string()
            }
        );
    }
    Ok(())
}
