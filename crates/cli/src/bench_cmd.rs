//! `tpmddn bench`: AWMSystem and the baselines on a dataset split, in one process over an
//! embedded SQLite memory bank; prints the paper's Table 1 and writes the report.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use tpmddn_app::{LocalConfig, ORACLE_TYPES_BACKEND, Transport, dataset_type_oracle};
use tpmddn_bench::Split;
use tpmddn_bench::episode::Dataset;
use tpmddn_bench::generate::split_path;
use tpmddn_core::planning::PlannerSettings;
use tpmddn_orchestrator::bench::{markdown, run_bench};
use tpmddn_orchestrator::executor::{EpisodeRun, EpisodeSelection, RunSpec};
use tpmddn_orchestrator::runner::check_settings;
use tpmddn_orchestrator::{Method, RunExecutor};
use tpmddn_simulator::Catalogue;

use crate::map_cmd::DetectorChoice;

/// What to benchmark.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// The dataset split (`test`, `val`, `train`, `test-long`).
    #[arg(long, default_value = "test")]
    split: String,
    /// The dataset folder.
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: PathBuf,
    /// Methods to run, comma-separated: awm, ddn-like, instructnav-like, moddn-like, random,
    /// oracle, awm-no-block, awm-no-beyond, awm-no-status, awm-noisy, or `all`.
    #[arg(long, default_value = "all")]
    methods: String,
    /// Only the first N episodes of the split.
    #[arg(long)]
    episodes: Option<u32>,
    /// Times each episode is run (the paper averages 3).
    #[arg(long, default_value_t = 1)]
    repeats: u32,
    /// Run seed.
    #[arg(long, env = "TPMDDN_SEED", default_value_t = 0)]
    seed: u64,
    /// Step budget Len_max overriding the episodes' own (50; 150 for test-long).
    #[arg(long)]
    max_steps: Option<u32>,
    /// ε_dis, metres: a subtask is found within this planar distance of a satisfying object
    /// (the evaluator); the fast tempo takes over, the fast policy answers Done and StatusMLLM
    /// confirms within it, and plans end within it less 0.15 m (the paper's 1.5; at most 20).
    #[arg(long, default_value_t = tpmddn_bench::measures::DEFAULT_SUCCESS_DISTANCE_M)]
    success_distance: f64,
    /// n_tolerance: consecutive failures on a target before LocateLLM is told to avoid it
    /// (the paper's 2).
    #[arg(long, default_value_t = tpmddn_core::decision::N_TOLERANCE)]
    n_tolerance: u32,
    /// τ_obs, metres: floor nearer an obstacle than this has affordance 0 (the paper's 0.25).
    #[arg(long, default_value_t = PlannerSettings::default().tau_obs_m)]
    tau_obs: f64,
    /// n_waypoint: move steps between waypoints, where the slow tempo plans again (4).
    #[arg(long, default_value_t = PlannerSettings::default().n_waypoint)]
    n_waypoint: u32,
    /// n_block: move steps between waypoints on the first segment of a path the Adaptive
    /// Error Corrector planned after a failure (1).
    #[arg(long, default_value_t = PlannerSettings::default().n_block)]
    n_block: u32,
    /// Episodes run at once, and the async runtime's worker threads (default: twice the
    /// machine's cores, since an episode often waits on the memory bank's SQLite thread or,
    /// over gRPC, on the transport).
    #[arg(long)]
    concurrency: Option<usize>,
    /// The memory bank; default a fresh SQLite file `<out>/memory.db`.
    #[arg(long, env = "TPMDDN_DATABASE_URL")]
    database_url: Option<String>,
    /// The embedded reasoner's model directory (installed when missing).
    #[arg(long, env = "TPMDDN_MODEL_DIR")]
    model_dir: Option<PathBuf>,
    /// Report folder: `report.md`, `report.json`, `episodes/<method>.jsonl` and a top-down
    /// trajectory PNG per episode under `pictures/<method>/`; default `out/bench/<split>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not draw the per-episode pictures.
    #[arg(long)]
    no_pictures: bool,
    /// Print the table's numbers as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// How the agents reach the services: `in-process` (direct calls) or `grpc` (every
    /// service served on its own loopback port, the agents using gRPC clients).
    #[arg(long, value_enum, default_value = "in-process")]
    wiring: Wiring,
    /// The reasoner every method uses: `embedded` (the default; it never reads the dataset's
    /// ground truth) or `oracle-types`, a diagnostic ablation: the embedded reasoner with the
    /// split's ground-truth object types ranked first for each subtask. Reports name it.
    #[arg(long, value_enum, default_value = "embedded")]
    reasoner: ReasonerChoice,
    /// The detector MASMap uses in every method: `gt` (the default; the simulator's instance
    /// segmentation) or `noisy` (the seeded noisy detector `awm-noisy` uses: misses, false
    /// positives, confusions, depth noise). The fast policy and StatusMLLM read the frame's
    /// segmentation either way. Reports name it.
    #[arg(long, value_enum, default_value = "gt")]
    detector: DetectorChoice,
}

/// Which reasoner backend the methods use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReasonerChoice {
    /// The embedded reasoner (its own object knowledge).
    Embedded,
    /// The embedded reasoner with the dataset's ground-truth types ranked first (diagnostic).
    OracleTypes,
}

/// How the agents reach the services.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Wiring {
    /// Direct calls in one process.
    InProcess,
    /// gRPC over loopback, each service on its own port.
    Grpc,
}

/// Runs `tpmddn bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let methods =
        Method::parse_list(&args.methods).map_err(|e| anyhow::anyhow!("--methods: {e}"))?;
    let path = split_path(&args.data, &args.split);
    if !path.exists() {
        bail!(
            "unknown split {:?}: {} does not exist (splits: train, val, test, test-long)",
            args.split,
            path.display()
        );
    }
    if args.episodes == Some(0) {
        bail!("--episodes must be at least 1 (leave it out to run the whole split)");
    }
    let mut spec = RunSpec::split(args.split.clone(), Method::Awm);
    spec.selection = EpisodeSelection::Dataset {
        split: args.split.clone(),
        episode_ids: Vec::new(),
        limit: args.episodes.unwrap_or(0),
    };
    spec.repeats = args.repeats;
    spec.seed = args.seed;
    spec.max_steps = args.max_steps;
    spec.success_distance_m = Some(args.success_distance);
    spec.n_tolerance = args.n_tolerance;
    spec.planner.tau_obs_m = args.tau_obs;
    spec.planner.n_waypoint = args.n_waypoint;
    spec.planner.n_block = args.n_block;
    if args.reasoner == ReasonerChoice::OracleTypes {
        spec.reasoner_backend = ORACLE_TYPES_BACKEND.to_string();
    }
    spec.segmenter = args.detector.segmenter().to_string();
    // Out-of-range settings are refused before anything is installed, started or run.
    check_settings(&spec).map_err(|e| anyhow::anyhow!("{}", e.message))?;
    let split = Split::load(&path, Catalogue::embedded().object_types())
        .with_context(|| format!("loading split {:?}", args.split))?;
    let dataset = Arc::new(Dataset::new([split]));
    let type_oracle = (args.reasoner == ReasonerChoice::OracleTypes)
        .then(|| Arc::new(dataset_type_oracle(&dataset)));
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/bench/{}", args.split)));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let database_url = match &args.database_url {
        Some(u) => u.clone(),
        None => {
            let db = out.join("memory.db");
            for suffix in ["", "-wal", "-shm"] {
                let p = PathBuf::from(format!("{}{suffix}", db.display()));
                if p.exists() {
                    std::fs::remove_file(&p)
                        .with_context(|| format!("removing {}", p.display()))?;
                }
            }
            format!("sqlite://{}?mode=rwc", db.display())
        }
    };
    let model_dir = args
        .model_dir
        .clone()
        .unwrap_or_else(tpmddn_decision::default_model_dir);
    if methods
        .iter()
        .any(|m| !matches!(m, Method::Random | Method::Oracle))
    {
        crate::reason_cmd::ensure_model(&model_dir)?;
    }
    let concurrency = args.concurrency.unwrap_or_else(|| {
        2 * std::thread::available_parallelism().map_or(2, std::num::NonZeroUsize::get)
    });
    let runtime = crate::multi_thread_runtime(Some(concurrency.max(1)))?;
    runtime.block_on(async move {
        let config = LocalConfig {
            database_url: database_url.clone(),
            model_dir,
            noise_seed: args.seed,
            type_oracle,
        };
        let transport = match args.wiring {
            Wiring::InProcess => Transport::InProcess,
            Wiring::Grpc => Transport::LoopbackGrpc,
        };
        let run_prefix = format!("bench-{}/", std::process::id());
        let executor = Arc::new(
            tpmddn_app::local_executor(&config, transport, dataset, run_prefix)
                .await
                .with_context(|| format!("starting the services over {database_url}"))?,
        );
        let total = executor.resolve(&spec).await?.len() as u64 * u64::from(spec.repeats);
        let bar = ProgressBar::new(total * methods.len() as u64);
        bar.set_style(ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {bar:40} {pos}/{len} episodes {msg}",
        )?);
        bar.set_prefix(format!("bench on {}", args.split));
        let progress_bar = bar.clone();
        let on_episode = move |m: Method, _done: usize, _total: usize| {
            progress_bar.inc(1);
            progress_bar.set_message(m.name().to_string());
        };
        let episodes_dir = out.join("episodes");
        std::fs::create_dir_all(&episodes_dir)?;
        let mut kept: Vec<(Method, EpisodeRun)> = Vec::new();
        let mut keep = |m: Method, r: &EpisodeRun| kept.push((m, r.clone()));
        let report = run_bench(
            executor.clone(),
            &spec,
            &methods,
            concurrency,
            &on_episode,
            &mut keep,
        )
        .await?;
        bar.finish_and_clear();
        // Per-episode runs and pictures.
        let mut by_method: std::collections::BTreeMap<Method, Vec<&EpisodeRun>> =
            std::collections::BTreeMap::new();
        for (m, r) in &kept {
            by_method.entry(*m).or_default().push(r);
        }
        for (m, runs) in &by_method {
            let path = episodes_dir.join(format!("{}.jsonl", m.name()));
            let mut text = String::new();
            for r in runs {
                text.push_str(&serde_json::to_string(r)?);
                text.push('\n');
            }
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            if !args.no_pictures {
                let dir = out.join("pictures").join(m.name());
                std::fs::create_dir_all(&dir)?;
                let mut s = spec.clone();
                s.method = *m;
                for r in runs {
                    let picture = executor.top_down(&s, r, 800)?;
                    let p = dir.join(format!("{}-r{}.png", r.record.episode_id, r.record.repeat));
                    std::fs::write(&p, picture.png)
                        .with_context(|| format!("writing {}", p.display()))?;
                }
            }
        }
        let md = markdown(&report);
        std::fs::write(out.join("report.md"), &md)?;
        let json = serde_json::to_value(&report)?;
        std::fs::write(
            out.join("report.json"),
            serde_json::to_string_pretty(&json)? + "\n",
        )?;
        if args.json {
            crate::print_json(&json)?;
        } else {
            println!("{md}");
            println!("report: {}", out.join("report.md").display());
        }
        Ok(())
    })
}
