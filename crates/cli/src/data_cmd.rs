//! `tpmddn data ...`: derived data.

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use serde_json::json;

/// Data commands.
#[derive(Debug, Subcommand)]
pub enum DataCommand {
    /// Derive the trimmed ProcTHOR catalogue (assets, placement, receptacles, wall holes, iTHOR
    /// rooms) from the `procthor==0.0.1.dev2` wheel (`pip download --no-deps procthor==0.0.1.dev2`)
    /// or its unpacked folder. Reproducible byte for byte.
    ImportProcthor {
        /// The `.whl` file, the unpacked wheel, or its `procthor/databases` folder.
        source: PathBuf,
        /// Where to write the catalogue.
        #[arg(long, env = "TPMDDN_PROCTHOR_DIR", default_value = "data/procthor")]
        out: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(command: DataCommand) -> anyhow::Result<()> {
    match command {
        DataCommand::ImportProcthor { source, out, json } => {
            let summary = tpmddn_simulator::procthor_import::import_procthor(&source, &out)
                .with_context(|| format!("importing ProcTHOR from {}", source.display()))?;
            if json {
                crate::print_json(&json!({
                    "out": out.display().to_string(),
                    "procthor_version": summary.procthor_version,
                    "assets": summary.assets,
                    "unsplit_assets": summary.unsplit_assets,
                    "object_types": summary.object_types,
                    "receptacle_types": summary.receptacle_types,
                    "wall_holes": summary.wall_holes,
                    "ithor_rooms": summary.ithor_rooms,
                    "ithor_objects": summary.ithor_objects,
                    "files": summary.files.iter().map(|(f, n)| json!({"file": f, "bytes": n})).collect::<Vec<_>>(),
                }))?;
            } else {
                println!("wrote {}\n{summary}", out.display());
            }
            Ok(())
        }
    }
}
