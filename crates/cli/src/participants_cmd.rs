//! `tpmddn participants ...`: who may evaluate agents on the Arena. `add` makes a participant
//! and prints its bearer token once (the memory bank keeps only its SHA-256); `revoke` ends a
//! token; `list` shows every participant, never a token or a hash. The Arena and the
//! leaderboard read the same `participants` table of the memory bank.

use anyhow::Context;
use clap::{Args, Subcommand};
use serde_json::json;
use tpmddn_api::{now_ms, rfc3339};
use tpmddn_core::arena::{Participant, check_display_name, new_token, token_hash};

use crate::serve_cmd::DEFAULT_DATABASE_URL;

/// Participant commands.
#[derive(Debug, Subcommand)]
pub enum ParticipantsCommand {
    /// Add a participant and print its bearer token, once: keep it secret (only its hash is
    /// stored, so it cannot be shown again).
    Add(AddArgs),
    /// Revoke a participant's token: the Arena refuses it from then on; the name stays taken.
    Revoke(RevokeArgs),
    /// List the participants: name, when added, when revoked (never tokens).
    List(ListArgs),
}

/// The memory bank holding the participants.
#[derive(Debug, Clone, Args)]
pub struct BankArgs {
    /// The memory bank's URL (`sqlite://FILE?mode=rwc`, `postgres://...`): the one the Arena
    /// and the leaderboard serve from.
    #[arg(long, env = "TPMDDN_DATABASE_URL", default_value = DEFAULT_DATABASE_URL)]
    database_url: String,
}

/// `participants add` arguments.
#[derive(Debug, Args)]
pub struct AddArgs {
    /// The participant's name, as the leaderboard shows it (1 to 64 characters, no control or
    /// bidirectional characters, no leading or trailing space).
    name: String,
    #[command(flatten)]
    bank: BankArgs,
    /// Print `{"participant": NAME, "token": TOKEN}` on one line.
    #[arg(long)]
    json: bool,
}

/// `participants revoke` arguments.
#[derive(Debug, Args)]
pub struct RevokeArgs {
    /// The participant's name.
    name: String,
    #[command(flatten)]
    bank: BankArgs,
    /// Print the participant as JSON.
    #[arg(long)]
    json: bool,
}

/// `participants list` arguments.
#[derive(Debug, Args)]
pub struct ListArgs {
    #[command(flatten)]
    bank: BankArgs,
    /// Print the participants as JSON.
    #[arg(long)]
    json: bool,
}

/// Runs a `participants` command.
pub fn run(command: ParticipantsCommand) -> anyhow::Result<()> {
    let runtime = crate::current_thread_runtime()?;
    match command {
        ParticipantsCommand::Add(args) => runtime.block_on(add(args)),
        ParticipantsCommand::Revoke(args) => runtime.block_on(revoke(args)),
        ParticipantsCommand::List(args) => runtime.block_on(list(args)),
    }
}

async fn add(args: AddArgs) -> anyhow::Result<()> {
    check_display_name("name", &args.name)?;
    let store = tpmddn_app::open_participants(&args.bank.database_url).await?;
    let token = new_token()?;
    store
        .add_participant(&args.name, &token_hash(&token), now_ms())
        .await?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&json!({"participant": args.name, "token": token}))?
        );
    } else {
        println!(
            "added participant {:?}; its token (shown only this once):",
            args.name
        );
        println!("{token}");
        println!(
            "Keep it secret: it is the participant's password for the Arena, and only its hash \
             is stored, so it cannot be shown again (revoke it and add a new name if lost)."
        );
    }
    Ok(())
}

async fn revoke(args: RevokeArgs) -> anyhow::Result<()> {
    let store = tpmddn_app::open_participants(&args.bank.database_url).await?;
    let p = store.revoke_participant(&args.name, now_ms()).await?;
    if args.json {
        crate::print_json(&participant_json(&p))?;
    } else {
        let at = p.revoked_ms.map(rfc3339).unwrap_or_default();
        println!("revoked participant {:?} (since {at})", p.name);
    }
    Ok(())
}

async fn list(args: ListArgs) -> anyhow::Result<()> {
    let store = tpmddn_app::open_participants(&args.bank.database_url).await?;
    let participants = store
        .list_participants()
        .await
        .context("listing participants")?;
    if args.json {
        let list: Vec<_> = participants.iter().map(participant_json).collect();
        return crate::print_json(&json!({ "participants": list }));
    }
    if participants.is_empty() {
        println!("no participants");
        return Ok(());
    }
    let width = participants
        .iter()
        .map(|p| p.name.chars().count())
        .max()
        .unwrap_or(0)
        .max("NAME".len());
    println!("{:<width$}  {:<24}  REVOKED", "NAME", "CREATED");
    for p in &participants {
        let revoked = p.revoked_ms.map(rfc3339).unwrap_or_else(|| "-".to_string());
        println!(
            "{:<width$}  {:<24}  {revoked}",
            p.name,
            rfc3339(p.created_ms)
        );
    }
    Ok(())
}

/// A participant as `--json` prints it (never a token or its hash).
fn participant_json(p: &Participant) -> serde_json::Value {
    json!({
        "participant": p.name,
        "created_ms": p.created_ms,
        "revoked_ms": p.revoked_ms,
    })
}
