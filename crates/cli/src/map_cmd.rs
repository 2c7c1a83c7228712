//! `tpmddn map ...`: MASMap against the simulator's ground truth.
//!
//! `map eval` integrates panoramas into a memory bank — at each episode's start pose and at
//! random navigable poses of its house (episodes of a dataset split), or at random poses of
//! generated houses (`--houses N --seed S`) — and scores object memory and grids; `map render`
//! draws the resulting semantic map over the ground-truth top-down map.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, bail};
use async_trait::async_trait;
use clap::{Args, Subcommand, ValueEnum};
use serde_json::json;
use tpmddn_app::{Detector, mapping_engine, open_bank};
use tpmddn_bench::Split;
use tpmddn_bench::generate::split_path;
use tpmddn_core::memory::{MemoryBank, NewEpisode};
use tpmddn_core::perception::{GridCells, GridLayer, Mapper, MappingSettings};
use tpmddn_core::scene::{AgentConfig, SceneInfo, SceneSource};
use tpmddn_core::{AgentPose, CoreError, Frame};
use tpmddn_mapping::eval::{
    EvalConfig, EvalCounts, EvalHouse, EvalMapper, eval_poses, evaluate_house,
};
use tpmddn_mapping::{MappingEngine, NoisyDetector};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::images::{TopDownView, top_down_map};
use tpmddn_simulator::render::FrameBuffers;

/// Map commands.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Score MASMap's object memory and obstacle grid against the simulator's ground truth.
    Eval(EvalArgs),
    /// Draw the 2D semantic map (objects labelled) over the ground-truth top-down map as a PNG.
    Render(RenderArgs),
}

/// Which detector feeds MASMap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DetectorChoice {
    /// The ground-truth detector (the simulator's instance segmentation).
    Gt,
    /// The seeded noisy detector (misses, false positives, confusions, depth noise).
    Noisy,
}

impl From<DetectorChoice> for Detector {
    fn from(choice: DetectorChoice) -> Detector {
        match choice {
            DetectorChoice::Gt => Detector::GroundTruth,
            DetectorChoice::Noisy => Detector::Noisy,
        }
    }
}

impl DetectorChoice {
    /// The detector's name in `MappingSettings.segmenter` (empty: the engine's default, ground
    /// truth).
    pub(crate) fn segmenter(self) -> &'static str {
        Detector::from(self).segmenter()
    }
}

/// What to map.
#[derive(Debug, Args)]
pub struct Common {
    /// The dataset split (`train`, `val`, `test`, `test-long`); generated houses use its assets.
    #[arg(long, default_value = "val")]
    split: String,
    /// The dataset folder.
    #[arg(long, env = "TPMDDN_DATASET_DIR", default_value = "data/tpmddn-v1")]
    data: PathBuf,
    /// Seed of the first generated house (house k has seed SEED + k) and of the random poses.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Panoramas (random navigable poses) per house.
    #[arg(long, default_value_t = 4)]
    poses: usize,
    /// The detector.
    #[arg(long, value_enum, default_value = "gt")]
    detector: DetectorChoice,
    /// Seed of the noisy detector.
    #[arg(long, default_value_t = 0)]
    noise_seed: u64,
    /// Memory bank URL (sqlite://FILE, postgres://...; in memory by default).
    #[arg(long, env = "TPMDDN_DATABASE_URL", default_value = "sqlite::memory:")]
    database: String,
}

/// `map eval` arguments.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    common: Common,
    /// The first N episodes of the split (their houses, start poses first).
    #[arg(long, default_value_t = 5)]
    episodes: usize,
    /// Generated houses instead of the dataset's episodes.
    #[arg(long)]
    houses: Option<usize>,
    /// Least visible pixels for an object to count in recall.
    #[arg(long, default_value_t = EvalConfig::default().min_visible_pixels)]
    min_visible_pixels: usize,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// `map render` arguments.
#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    common: Common,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Print what was drawn as JSON.
    #[arg(long)]
    json: bool,
}

/// A prepared simulator house as the evaluation sees it.
struct SimHouse {
    house: Arc<PreparedHouse>,
    agent: AgentConfig,
}

impl EvalHouse for SimHouse {
    fn scene_info(&self) -> SceneInfo {
        self.house.scene.info(self.house.grid.free_area_m2())
    }
    fn panorama(&self, pose: &AgentPose) -> Vec<Frame> {
        let mut buffers = FrameBuffers::new(self.agent.width, self.agent.height);
        let n = self.agent.panorama_views;
        (0..n)
            .map(|k| {
                let yaw = pose.yaw_deg + 360.0 * f64::from(k) / f64::from(n);
                self.house.frame(
                    &AgentPose::new(pose.x, pose.z, yaw),
                    &self.agent,
                    &mut buffers,
                )
            })
            .collect()
    }
    fn navigable(&self, x: f64, z: f64) -> bool {
        let g = &self.house.grid;
        g.cell_of(x, z).is_some_and(|(c, r)| g.is_free(c, r))
    }
    fn random_pose(&self, seed: u64) -> Option<AgentPose> {
        self.house
            .random_pose(seed, self.agent.rotate_step_deg, &self.agent)
    }
}

/// The mapping engine over the bank, making one fresh episode per house.
struct Run {
    engine: MappingEngine,
    bank: Arc<dyn MemoryBank>,
    noise: NoisyDetector,
    settings: MappingSettings,
}

static NEXT_EPISODE: AtomicU64 = AtomicU64::new(1);

#[async_trait]
impl EvalMapper for Run {
    fn mapper(&self) -> &dyn Mapper {
        &self.engine
    }
    async fn new_episode(&self, house_id: &str) -> Result<String, CoreError> {
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis())
            .unwrap_or(0);
        let id = format!(
            "map-eval-{stamp}-{}-{house_id}",
            NEXT_EPISODE.fetch_add(1, Ordering::Relaxed)
        );
        self.bank
            .create_episode(NewEpisode {
                episode_id: id.clone(),
                house_id: house_id.to_string(),
                instruction: String::new(),
            })
            .await?;
        Ok(id)
    }
}

impl Common {
    async fn run(&self) -> anyhow::Result<Run> {
        let bank: Arc<dyn MemoryBank> = open_bank(&self.database).await?;
        let (engine, noise) = mapping_engine(bank.clone(), self.detector.into(), self.noise_seed)?;
        let settings = MappingSettings {
            segmenter: self.detector.segmenter().to_string(),
            ..MappingSettings::default()
        };
        Ok(Run {
            engine,
            bank,
            noise,
            settings,
        })
    }

    /// The asset split of the dataset split (`test-long` uses test assets).
    fn asset_split(&self) -> anyhow::Result<AssetSplit> {
        self.split
            .trim_end_matches("-long")
            .parse()
            .map_err(|e| anyhow::anyhow!("--split {:?}: {e}", self.split))
    }

    fn prepare(&self, sim: &SimulatorEngine, source: &SceneSource) -> anyhow::Result<SimHouse> {
        let agent = AgentConfig::default();
        let house = sim
            .prepare(source, &agent)
            .with_context(|| format!("preparing house {source:?}"))?;
        Ok(SimHouse { house, agent })
    }

    fn house(&self, sim: &SimulatorEngine, seed: u64) -> anyhow::Result<SimHouse> {
        let source = SceneSource::Generated {
            seed,
            rooms: None,
            asset_split: Some(self.asset_split()?.to_string()),
        };
        self.prepare(sim, &source)
    }

    fn noise<'a>(&self, run: &'a Run) -> Option<&'a NoisyDetector> {
        (self.detector == DetectorChoice::Noisy).then_some(&run.noise)
    }
}

/// Runs a map command.
pub fn run(command: MapCommand) -> anyhow::Result<()> {
    let rt = crate::multi_thread_runtime(None)?;
    match command {
        MapCommand::Eval(args) => rt.block_on(eval(args)),
        MapCommand::Render(args) => rt.block_on(render(args)),
    }
}

fn round4(v: f64) -> f64 {
    (v * 10_000.0).round() / 10_000.0
}

async fn eval(args: EvalArgs) -> anyhow::Result<()> {
    let c = &args.common;
    if c.poses == 0 || args.episodes == 0 || args.houses == Some(0) {
        bail!("--poses, --episodes and --houses must be at least 1");
    }
    // (house source, the episode's start pose, pose seed) to evaluate.
    let targets: Vec<(SceneSource, Option<AgentPose>, u64)> = match args.houses {
        Some(n) => {
            let split = c.asset_split()?.to_string();
            (0..n as u64)
                .map(|k| {
                    let seed = c.seed + k;
                    let source = SceneSource::Generated {
                        seed,
                        rooms: None,
                        asset_split: Some(split.clone()),
                    };
                    (source, None, seed)
                })
                .collect()
        }
        None => {
            let path = split_path(&c.data, &c.split);
            let split = Split::load(
                &path,
                tpmddn_simulator::Catalogue::embedded().object_types(),
            )
            .with_context(|| format!("loading split {:?} from {}", c.split, path.display()))?;
            split
                .episodes
                .iter()
                .take(args.episodes)
                .enumerate()
                .map(|(k, e)| {
                    (
                        e.house.scene_source(),
                        Some(e.start_pose),
                        c.seed.wrapping_add(k as u64),
                    )
                })
                .collect()
        }
    };
    let houses = targets.len();
    let run = c.run().await?;
    let sim = SimulatorEngine::default();
    let config = EvalConfig {
        min_visible_pixels: args.min_visible_pixels,
        ..EvalConfig::default()
    };
    let mut total = EvalCounts::default();
    let mut per_house = Vec::new();
    let started = std::time::Instant::now();
    for (source, start, seed) in &targets {
        let house = c.prepare(&sim, source)?;
        let poses = eval_poses(&house, *start, c.poses, *seed);
        let e = evaluate_house(&house, &run, &poses, &run.settings, c.noise(&run), &config)
            .await
            .with_context(|| format!("evaluating house {seed}"))?;
        if !args.json {
            let s = e.scores;
            println!(
                "{:<36} poses {}  precision {:.3}  recall {:.3}  centre error {:.3} m  duplicates {}  grid agreement {:.3}",
                e.house_id,
                e.poses,
                s.precision,
                s.recall,
                s.center_error_m,
                s.duplicates,
                s.grid_agreement
            );
        }
        total.add(&e.counts);
        per_house.push(e);
    }
    let s = total.scores();
    let detector = match c.detector {
        DetectorChoice::Gt => "ground-truth",
        DetectorChoice::Noisy => "noisy",
    };
    if args.json {
        crate::print_json(&json!({
            "split": c.split,
            "source": if args.houses.is_some() { "generated houses" } else { "dataset episodes" },
            "detector": detector,
            "houses": houses,
            "poses_per_house": c.poses,
            "min_visible_pixels": config.min_visible_pixels,
            "precision": round4(s.precision),
            "recall": round4(s.recall),
            "center_error_m": round4(s.center_error_m),
            "center_error_max_m": round4(s.center_error_max_m),
            "duplicates": s.duplicates,
            "grid_agreement": round4(s.grid_agreement),
            "counts": total,
            "per_house": per_house,
            "seconds": round4(started.elapsed().as_secs_f64()),
        }))?;
    } else {
        println!(
            "{detector} detector, {houses} houses x {} panoramas: precision {:.3}  recall {:.3} ({} of {} objects with >= {} visible pixels)  centre error {:.3} m (max {:.3})  duplicates {}  grid agreement {:.3} over {} observed cells",
            c.poses,
            s.precision,
            s.recall,
            total.recalled,
            total.eligible,
            config.min_visible_pixels,
            s.center_error_m,
            s.center_error_max_m,
            s.duplicates,
            s.grid_agreement,
            total.observed_cells
        );
    }
    Ok(())
}

async fn render(args: RenderArgs) -> anyhow::Result<()> {
    let c = &args.common;
    let run = c.run().await?;
    let sim = SimulatorEngine::default();
    let house = c.house(&sim, c.seed)?;
    let info = house.scene_info();
    let episode = run.new_episode(&info.house_id).await?;
    let poses = eval_poses(&house, None, c.poses, c.seed);
    for (k, pose) in poses.iter().enumerate() {
        let mut frames = house.panorama(pose);
        if let Some(n) = c.noise(&run) {
            n.apply_depth_noise(&mut frames);
        }
        run.engine
            .integrate(&episode, k as u32 * 10, &frames, &run.settings)
            .await?;
    }
    let objects = run.engine.objects(&episode, &[]).await?;
    let grids = run.engine.grids(&episode, &[GridLayer::Obstacle]).await?;

    let scene = &house.house.scene;
    let mut canvas = top_down_map(scene, Some(&house.house.grid), None);
    let view = TopDownView::of(scene, 60.0);
    if let Some(g) = grids.first()
        && let GridCells::U8(cells) = &g.cells
    {
        let h = g.cell_m / 2.0;
        for row in 0..g.rows {
            for col in 0..g.cols {
                if cells[(row * g.cols + col) as usize] != 0 {
                    let [x, z] = g.center_of(col, row);
                    let pts = [
                        view.px(x - h, z - h),
                        view.px(x + h, z - h),
                        view.px(x + h, z + h),
                        view.px(x - h, z + h),
                    ];
                    canvas.fill_polygon(&pts, [200, 60, 60], 0.25);
                }
            }
        }
    }
    for o in &objects {
        let b = o.bbox_xz;
        let corners = [
            view.px(b[0], b[1]),
            view.px(b[2], b[1]),
            view.px(b[2], b[3]),
            view.px(b[0], b[3]),
        ];
        for k in 0..4 {
            canvas.line(corners[k], corners[(k + 1) % 4], [20, 60, 200], 2.0);
        }
        let p = view.px(o.center_xz[0], o.center_xz[1]);
        canvas.disc(p, 3.0, [20, 60, 200]);
        let label = format!("{}:{}", o.object_id, o.object_class);
        canvas.text(p[0] as i64 + 4, p[1] as i64 + 4, &label, [10, 30, 150]);
    }
    for pose in &poses {
        canvas.disc(view.px(pose.x, pose.z), 6.0, [220, 30, 30]);
    }
    let png = canvas.to_png()?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(&args.out, png).with_context(|| format!("writing {}", args.out.display()))?;
    if args.json {
        crate::print_json(&json!({
            "house_id": info.house_id,
            "out": args.out.display().to_string(),
            "poses": poses.len(),
            "objects": objects.len(),
        }))?;
    } else {
        println!(
            "{}: {} objects from {} panoramas -> {}",
            info.house_id,
            objects.len(),
            poses.len(),
            args.out.display()
        );
    }
    Ok(())
}
