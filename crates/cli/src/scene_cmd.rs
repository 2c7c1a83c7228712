//! `tpmddn scene ...`: generate, check and render houses.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use serde_json::json;
use tpmddn_core::AgentPose;
use tpmddn_core::scene::AgentConfig;
use tpmddn_simulator::Catalogue;
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::generator::{GeneratorConfig, generate_house, house_id, house_to_json};
use tpmddn_simulator::house::read_house_file;
use tpmddn_simulator::images::{frame_pngs, top_down_map};
use tpmddn_simulator::render::FrameBuffers;
use tpmddn_simulator::scene::Scene;

/// Scene commands.
#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// Generate a ProcTHOR-style house and write it as AI2-THOR house JSON.
    Generate {
        /// Generator seed.
        #[arg(long)]
        seed: u64,
        /// Number of rooms (1 to 10); drawn from the seed when absent.
        #[arg(long)]
        rooms: Option<u32>,
        /// Asset split to draw from: train, val or test (all when absent).
        #[arg(long)]
        asset_split: Option<AssetSplit>,
        /// Output file.
        #[arg(long)]
        out: PathBuf,
        /// Print a summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Load house files (`.json`, `.jsonl`, `.jsonl.gz`) and print, per file, the houses, rooms,
    /// objects and navigable area, or the error.
    Check {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Print the result as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Render RGB, depth, segmentation and a labelled top-down map as PNGs.
    Render(RenderArgs),
}

/// Where the house to render comes from and what to draw.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// A house file (the first house of a collection is used).
    #[arg(long, conflicts_with_all = ["seed", "ithor"])]
    house: Option<PathBuf>,
    /// A generator seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Rooms for `--seed`.
    #[arg(long, requires = "seed")]
    rooms: Option<u32>,
    /// An iTHOR room (`FloorPlan1` ... `FloorPlan430`).
    #[arg(long, conflicts_with = "seed")]
    ithor: Option<String>,
    /// Agent pose `X,Z,YAW,HORIZON` (metres, degrees); the house's start or a random navigable
    /// pose when absent.
    #[arg(long)]
    pose: Option<String>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Print the written files as JSON.
    #[arg(long)]
    json: bool,
}

fn parse_pose(text: &str) -> anyhow::Result<AgentPose> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--pose {text:?}: expected X,Z,YAW,HORIZON numbers"))?;
    let [x, z, yaw, horizon] = parts[..] else {
        bail!(
            "--pose {text:?}: expected four numbers X,Z,YAW,HORIZON, got {}",
            parts.len()
        );
    };
    Ok(AgentPose {
        horizon_deg: horizon,
        ..AgentPose::new(x, z, yaw)
    })
}

pub fn run(command: SceneCommand) -> anyhow::Result<()> {
    let catalogue = Catalogue::embedded();
    match command {
        SceneCommand::Generate {
            seed,
            rooms,
            asset_split,
            out,
            json,
        } => {
            let config = GeneratorConfig { rooms, asset_split };
            let house = generate_house(seed, &config, catalogue)?;
            let text = house_to_json(&house);
            write_file(&out, text.as_bytes())?;
            let id = house_id(seed, &config);
            let scene = Scene::from_house(&id, &house, catalogue)?;
            let prepared = PreparedHouse::new(
                scene,
                AgentConfig::default().radius_m,
                AgentConfig::default().grid_cell_m,
            );
            let summary = json!({
                "house_id": id,
                "out": out.display().to_string(),
                "rooms": house.rooms.len(),
                "objects": prepared.scene.items().count(),
                "doors": house.doors.len(),
                "windows": house.windows.len(),
                "navigable_area_m2": round3(prepared.grid.free_area_m2()),
            });
            if json {
                crate::print_json(&summary)?;
            } else {
                println!(
                    "{}: {} rooms, {} objects, {} doors, {:.2} m² navigable -> {}",
                    summary["house_id"].as_str().unwrap_or(""),
                    house.rooms.len(),
                    summary["objects"],
                    house.doors.len(),
                    prepared.grid.free_area_m2(),
                    out.display()
                );
            }
            Ok(())
        }
        SceneCommand::Check { files, json } => check(&files, json, catalogue),
        SceneCommand::Render(args) => render(args, catalogue),
    }
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn check(files: &[PathBuf], json_out: bool, catalogue: &Catalogue) -> anyhow::Result<()> {
    let agent = AgentConfig::default();
    let mut reports = Vec::new();
    let mut failed = 0;
    for file in files {
        let result = (|| -> anyhow::Result<serde_json::Value> {
            let houses = read_house_file(file)?;
            let (mut rooms, mut objects, mut area) = (0usize, 0usize, 0.0);
            for (i, house) in houses.iter().enumerate() {
                let name = format!("{}#{}", file.display(), i + 1);
                let scene = Scene::from_house(&name, house, catalogue)?;
                rooms += scene.rooms.len();
                objects += scene.items().count();
                let prepared = PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m);
                area += prepared.grid.free_area_m2();
            }
            Ok(json!({
                "file": file.display().to_string(),
                "ok": true,
                "houses": houses.len(),
                "rooms": rooms,
                "objects": objects,
                "navigable_area_m2": round3(area),
            }))
        })();
        match result {
            Ok(v) => {
                if !json_out {
                    println!(
                        "{}: {} houses, {} rooms, {} objects, {:.1} m² navigable",
                        file.display(),
                        v["houses"],
                        v["rooms"],
                        v["objects"],
                        v["navigable_area_m2"].as_f64().unwrap_or(0.0)
                    );
                }
                reports.push(v);
            }
            Err(e) => {
                failed += 1;
                if !json_out {
                    println!("{}: error: {}", file.display(), crate::error_chain(&e));
                }
                reports.push(json!({"file": file.display().to_string(), "ok": false, "error": crate::error_chain(&e)}));
            }
        }
    }
    if json_out {
        crate::print_json(&json!({ "files": reports, "failed": failed }))?;
    }
    if failed > 0 {
        bail!("{failed} of {} files failed to load", files.len());
    }
    Ok(())
}

fn render(args: RenderArgs, catalogue: &Catalogue) -> anyhow::Result<()> {
    let agent = AgentConfig::default();
    let scene = if let Some(path) = &args.house {
        let houses = read_house_file(path)?;
        let house = houses
            .first()
            .with_context(|| format!("{} holds no house", path.display()))?;
        Scene::from_house(&path.display().to_string(), house, catalogue)?
    } else if let Some(seed) = args.seed {
        let config = GeneratorConfig {
            rooms: args.rooms,
            asset_split: None,
        };
        let house = generate_house(seed, &config, catalogue)?;
        Scene::from_house(&house_id(seed, &config), &house, catalogue)?
    } else if let Some(name) = &args.ithor {
        let room = catalogue.ithor_room(name).with_context(|| {
            format!("no iTHOR room named {name:?} (FloorPlan1..30, 201..230, 301..330, 401..430)")
        })?;
        Scene::from_ithor(room)
    } else {
        bail!("give one of --house FILE, --seed N or --ithor NAME");
    };
    let prepared = PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m);
    let pose = match &args.pose {
        Some(text) => {
            let pose = parse_pose(text)?;
            if let Some(why) = prepared.pose_error(&pose, &agent) {
                bail!("--pose: {why}");
            }
            pose
        }
        None => prepared
            .scene
            .suggested_start
            .map(|[x, z, yaw]| AgentPose::new(x, z, yaw))
            .filter(|p| prepared.pose_error(p, &agent).is_none())
            .or_else(|| prepared.random_pose(0, agent.rotate_step_deg, &agent))
            .context("the house has no navigable cell to stand on")?,
    };
    let mut buffers = FrameBuffers::new(agent.width, agent.height);
    let frame = prepared.frame(&pose, &agent, &mut buffers);
    let pngs = frame_pngs(&frame)?;
    let map = top_down_map(
        &prepared.scene,
        Some(&prepared.grid),
        Some((&pose, agent.radius_m)),
    )
    .to_png()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut written = Vec::new();
    for (name, bytes) in [
        ("rgb.png", pngs.rgb),
        ("depth.png", pngs.depth),
        ("segmentation.png", pngs.segmentation),
        ("topdown.png", map),
    ] {
        let path = args.out.join(name);
        write_file(&path, &bytes)?;
        written.push(path.display().to_string());
    }
    if args.json {
        crate::print_json(&json!({
            "house_id": prepared.scene.house_id,
            "pose": {"x": pose.x, "z": pose.z, "yaw_deg": pose.yaw_deg, "horizon_deg": pose.horizon_deg},
            "files": written,
            "visible_objects": frame.instance_types.len(),
        }))?;
    } else {
        for w in &written {
            println!("{w}");
        }
    }
    Ok(())
}
