//! `tpmddn api reference`: the API reference of `tpmddn.v1` written from the protos' comments
//! (`tpmddn_proto::reference`), one Markdown page per service and an index, into `--out`
//! (`docs/api` in the repository); `--check` only says whether the folder is up to date.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use tpmddn_proto::reference::api_reference;

/// API commands.
#[derive(Debug, Subcommand)]
pub enum ApiCommand {
    /// Write the API reference (one page per service) from the protos' comments.
    Reference(ReferenceArgs),
}

/// `api reference` arguments.
#[derive(Debug, Args)]
pub struct ReferenceArgs {
    /// The folder to write (its other `*.md` files are removed).
    #[arg(long, default_value = "docs/api")]
    out: PathBuf,
    /// Write nothing; fail when the folder differs from what the protos give.
    #[arg(long)]
    check: bool,
}

/// Runs an `api` command.
pub fn run(command: ApiCommand) -> anyhow::Result<()> {
    let ApiCommand::Reference(args) = command;
    let pages = api_reference()?;
    let stale: Vec<String> = existing_pages(&args.out)?
        .into_iter()
        .filter(|name| !pages.iter().any(|p| &p.name == name))
        .collect();
    let mut differ = Vec::new();
    for page in &pages {
        let path = args.out.join(&page.name);
        let current = std::fs::read_to_string(&path).unwrap_or_default();
        if current != page.markdown {
            differ.push(page.name.clone());
        }
    }
    if args.check {
        if differ.is_empty() && stale.is_empty() {
            println!("{}: up to date ({} pages)", args.out.display(), pages.len());
            return Ok(());
        }
        anyhow::bail!(
            "{} is not what the protos give (differs: {:?}; not a page any more: {:?}); run \
             `tpmddn api reference --out {}`",
            args.out.display(),
            differ,
            stale,
            args.out.display()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    for page in &pages {
        let path = args.out.join(&page.name);
        std::fs::write(&path, &page.markdown)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    for name in &stale {
        let path = args.out.join(name);
        std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
    }
    println!(
        "{}: {} pages written ({} changed, {} removed)",
        args.out.display(),
        pages.len(),
        differ.len(),
        stale.len()
    );
    Ok(())
}

/// The `*.md` files in `dir` (none when it does not exist).
fn existing_pages(dir: &std::path::Path) -> anyhow::Result<Vec<String>> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for entry in entries {
        let name = entry?.file_name().to_string_lossy().into_owned();
        if name.ends_with(".md") {
            out.push(name);
        }
    }
    Ok(out)
}
