//! `tpmddn leaderboard ...`: the client side of the leaderboard (its REST API). Make a
//! submission file from a `tpmddn bench` (or `tpmddn eval`) episode file, submit it, and print
//! a split's ranked table. The server is `tpmddn serve leaderboard`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use tpmddn_api::ErrorView;
use tpmddn_bench::record::DeclaredSubtask;
use tpmddn_core::Action;
use tpmddn_core::leaderboard::{
    DeclaredColumns, EpisodeActions, ReplayStep, SubmissionRequest, SubmissionState,
};
use tpmddn_leaderboard::model::{LeaderboardView, SubmissionView, SubmitSubmission};

/// The leaderboard's client commands.
#[derive(Debug, Subcommand)]
pub enum LeaderboardCommand {
    /// Turn an episode file of `tpmddn bench --out DIR` (`DIR/episodes/METHOD.jsonl`) or of
    /// `tpmddn eval` (`episodes.jsonl`) into a submission file (its records carry the actions).
    Submission(SubmissionArgs),
    /// Send a submission file to a leaderboard server; with `--wait`, wait for its scores.
    Submit(SubmitArgs),
    /// Print the ranked table of a split.
    Show(ShowArgs),
}

/// `leaderboard submission` arguments.
#[derive(Debug, Args)]
pub struct SubmissionArgs {
    /// The episode file (JSON lines: `tpmddn bench` episode runs or `tpmddn eval` records).
    #[arg(long)]
    from: PathBuf,
    /// Who submits (a team or a person).
    #[arg(long)]
    participant: String,
    /// The method's name, for the table.
    #[arg(long)]
    method: String,
    /// The dataset split the episodes are from (`test`, `val`, ...).
    #[arg(long)]
    split: String,
    /// A description or a link to the method.
    #[arg(long, default_value = "")]
    description: String,
    /// Use this repeat of each episode (files of runs with `--repeats` hold several).
    #[arg(long, default_value_t = 0)]
    repeat: u32,
    /// Declare the method zero-shot.
    #[arg(long)]
    zero_shot: bool,
    /// Declare that the method uses large-model inference.
    #[arg(long)]
    large_model_inference: bool,
    /// Declare that the method keeps an explicit history.
    #[arg(long)]
    explicit_history: bool,
    /// Where to write the submission (JSON, the body of `POST /v1/submissions`).
    #[arg(long, default_value = "submission.json")]
    out: PathBuf,
}

/// Where the leaderboard server is.
#[derive(Debug, Clone, Args)]
pub struct ServerArgs {
    /// The leaderboard's HTTP address (`http://host:port`, as `serve leaderboard
    /// --http-listen`).
    #[arg(
        long,
        env = "TPMDDN_LEADERBOARD_URL",
        default_value = "http://127.0.0.1:8081"
    )]
    server: String,
}

/// `leaderboard submit` arguments.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    #[command(flatten)]
    server: ServerArgs,
    /// The submission file (from `tpmddn leaderboard submission`).
    #[arg(long)]
    file: PathBuf,
    /// Wait until the submission is scored or rejected, then print its scores.
    #[arg(long)]
    wait: bool,
    /// With `--wait`: give up after this many seconds.
    #[arg(long, default_value_t = 3600)]
    timeout: u64,
    /// Print the submission as JSON.
    #[arg(long)]
    json: bool,
}

/// `leaderboard show` arguments.
#[derive(Debug, Args)]
pub struct ShowArgs {
    #[command(flatten)]
    server: ServerArgs,
    /// The split.
    #[arg(long, default_value = "test")]
    split: String,
    /// The ranking measure: `sr`, `isr` or `ispl`.
    #[arg(long, default_value = "sr")]
    rank_by: String,
    /// Print the entries as JSON.
    #[arg(long)]
    json: bool,
}

/// Runs a `leaderboard` command.
pub fn run(command: LeaderboardCommand) -> anyhow::Result<()> {
    match command {
        LeaderboardCommand::Submission(args) => make_submission(&args),
        LeaderboardCommand::Submit(args) => crate::current_thread_runtime()?.block_on(submit(args)),
        LeaderboardCommand::Show(args) => crate::current_thread_runtime()?.block_on(show(args)),
    }
}

/// The episodes' actions in `text` (JSON lines of `tpmddn bench` episode runs, whose record is
/// under `record`, or of bare `tpmddn eval` records), repeat `repeat` only; `source` names the
/// file in errors.
fn episode_actions(text: &str, source: &str, repeat: u32) -> anyhow::Result<Vec<EpisodeActions>> {
    let mut out: Vec<EpisodeActions> = Vec::new();
    let mut lines_of: BTreeMap<String, usize> = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let value: serde_json::Value =
            serde_json::from_str(line).with_context(|| format!("{source}:{n}: not JSON"))?;
        let record = value.get("record").unwrap_or(&value);
        let Some(episode_id) = record.get("episode_id").and_then(|v| v.as_str()) else {
            bail!("{source}:{n}: no episode_id (not an episode record of tpmddn bench or eval)");
        };
        let line_repeat = record.get("repeat").and_then(|v| v.as_u64()).unwrap_or(0);
        if line_repeat != u64::from(repeat) {
            continue;
        }
        let Some(actions) = record.get("actions") else {
            bail!("{source}:{n}: episode {episode_id} has no actions");
        };
        let actions: Vec<Action> = serde_json::from_value(actions.clone())
            .with_context(|| format!("{source}:{n}: episode {episode_id}: actions"))?;
        // The subtasks Dones declared (absent in records where none did).
        let declared: Vec<DeclaredSubtask> = match record.get("declared_subtasks") {
            Some(v) => serde_json::from_value(v.clone()).with_context(|| {
                format!("{source}:{n}: episode {episode_id}: declared_subtasks")
            })?,
            None => Vec::new(),
        };
        let declared: BTreeMap<u32, usize> = declared.iter().map(|d| (d.step, d.subtask)).collect();
        if let Some(first) = lines_of.insert(episode_id.to_string(), n) {
            bail!("{source}:{n}: episode {episode_id} repeat {repeat} is also on line {first}");
        }
        let mut steps = Vec::with_capacity(actions.len());
        for (i, action) in actions.into_iter().enumerate() {
            let subtask_index = match declared.get(&(i as u32 + 1)) {
                Some(&k) => Some(u32::try_from(k).with_context(|| {
                    format!("{source}:{n}: episode {episode_id}: subtask index {k}")
                })?),
                None => None,
            };
            steps.push(ReplayStep {
                action,
                subtask_index,
            });
        }
        out.push(EpisodeActions {
            episode_id: episode_id.to_string(),
            steps,
        });
    }
    if out.is_empty() {
        bail!("{source}: no episode records of repeat {repeat}");
    }
    Ok(out)
}

fn make_submission(args: &SubmissionArgs) -> anyhow::Result<()> {
    for (flag, value) in [
        ("--participant", &args.participant),
        ("--method", &args.method),
        ("--split", &args.split),
    ] {
        if value.trim().is_empty() {
            bail!("{flag} must not be empty");
        }
    }
    let source = args.from.display().to_string();
    let text = std::fs::read_to_string(&args.from).with_context(|| format!("reading {source}"))?;
    let episodes = episode_actions(&text, &source, args.repeat)?;
    let actions: usize = episodes.iter().map(|e| e.steps.len()).sum();
    let request = SubmissionRequest {
        participant: args.participant.trim().to_string(),
        method: args.method.trim().to_string(),
        description: args.description.clone(),
        split: args.split.trim().to_string(),
        declared: DeclaredColumns {
            zero_shot: args.zero_shot,
            large_model_inference: args.large_model_inference,
            explicit_history: args.explicit_history,
        },
        episodes,
    };
    let body = SubmitSubmission::from_request(&request);
    write_json(&args.out, &body)?;
    println!(
        "wrote {} ({} episodes of split {}, {actions} actions)",
        args.out.display(),
        body.episodes.len(),
        body.split
    );
    Ok(())
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, serde_json::to_string(value)? + "\n")
        .with_context(|| format!("writing {}", path.display()))
}

#[allow(deprecated)] // ring's default provider without post-quantum key exchange is fine here
fn http_client() -> anyhow::Result<reqwest::Client> {
    // reqwest is built with rustls but no crypto provider: install ring's (a no-op when the
    // process has one already).
    let _ = rustls::crypto::ring::default_provider().install_default();
    reqwest::Client::builder()
        .timeout(Duration::from_secs(300))
        .build()
        .context("building the HTTP client")
}

/// The JSON answer of `response`, or an error with the server's `{code, message}`.
async fn answer<T: serde::de::DeserializeOwned>(
    response: reqwest::Response,
    what: &str,
) -> anyhow::Result<T> {
    let status = response.status();
    let body = response
        .text()
        .await
        .with_context(|| format!("{what}: reading the answer"))?;
    if !status.is_success() {
        match serde_json::from_str::<ErrorView>(&body) {
            Ok(e) => bail!(
                "{what}: the server said {} ({}): {}",
                status.as_u16(),
                e.code,
                e.message
            ),
            Err(_) => bail!(
                "{what}: the server said {}: {}",
                status.as_u16(),
                body.trim()
            ),
        }
    }
    serde_json::from_str(&body).with_context(|| format!("{what}: unexpected answer {body:?}"))
}

fn base(server: &ServerArgs) -> String {
    server.server.trim_end_matches('/').to_string()
}

async fn submit(args: SubmitArgs) -> anyhow::Result<()> {
    let source = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {source}"))?;
    let body: SubmitSubmission = serde_json::from_str(&text).with_context(|| {
        format!("{source}: not a submission (see tpmddn leaderboard submission)")
    })?;
    // Refuse locally what the server would refuse (the action names), with the same message.
    body.to_request()
        .map_err(|e| anyhow::anyhow!("{source}: {}", e.message))?;
    let http = http_client()?;
    let base = base(&args.server);
    let response = http
        .post(format!("{base}/v1/submissions"))
        .json(&body)
        .send()
        .await
        .with_context(|| format!("sending the submission to {base}"))?;
    let mut submission: SubmissionView = answer(response, "submitting").await?;
    if !args.json {
        println!(
            "submission {} accepted ({} episodes of split {}): {}",
            submission.submission_id,
            submission.episodes_submitted,
            submission.split,
            submission.state
        );
    }
    if args.wait {
        let started = Instant::now();
        while !submission.state.is_terminal() {
            if started.elapsed() > Duration::from_secs(args.timeout) {
                bail!(
                    "submission {} is still {} after {} s",
                    submission.submission_id,
                    submission.state,
                    args.timeout
                );
            }
            tokio::time::sleep(Duration::from_millis(500)).await;
            let response = http
                .get(format!(
                    "{base}/v1/submissions/{}",
                    submission.submission_id
                ))
                .send()
                .await
                .with_context(|| format!("asking {base} for the submission"))?;
            submission = answer(response, "reading the submission").await?;
        }
    }
    if args.json {
        crate::print_json(&serde_json::to_value(&submission)?)?;
    } else if args.wait
        && let (SubmissionState::Scored, Some(m)) = (&submission.state, &submission.metrics)
    {
        println!(
            "scored: STL {} ISR {:.2} SR {:.2} ISPL {:.2} over {} episodes",
            m.stl.map_or_else(|| "-".to_string(), |v| format!("{v:.2}")),
            m.isr * 100.0,
            m.sr * 100.0,
            m.ispl * 100.0,
            m.episodes
        );
    }
    if submission.state == SubmissionState::Rejected {
        let why = submission
            .error
            .as_ref()
            .map_or_else(String::new, |e| e.message.clone());
        bail!(
            "submission {} was rejected: {why}",
            submission.submission_id
        );
    }
    Ok(())
}

async fn show(args: ShowArgs) -> anyhow::Result<()> {
    let http = http_client()?;
    let base = base(&args.server);
    let mut entries = Vec::new();
    let mut token = String::new();
    let mut rank_by;
    loop {
        let response = http
            // Split names, rankings and page tokens are plain words and digits: no escaping.
            .get(format!(
                "{base}/v1/leaderboard/{}?rank_by={}&page_token={token}",
                args.split, args.rank_by
            ))
            .send()
            .await
            .with_context(|| format!("asking {base} for the leaderboard"))?;
        let page: LeaderboardView = answer(response, "reading the leaderboard").await?;
        rank_by = page.rank_by.to_string();
        entries.extend(page.entries);
        if page.next_page_token.is_empty() {
            break;
        }
        token = page.next_page_token;
    }
    if args.json {
        return crate::print_json(&serde_json::to_value(&entries)?);
    }
    println!(
        "split {} ranked by {} ({} scored submissions)",
        args.split,
        rank_by.to_uppercase(),
        entries.len()
    );
    println!(
        "{:>4}  {:<20} {:<24} {:>4} {:>4} {:>4} {:>8} {:>8} {:>8} {:>8}  submitted",
        "rank", "participant", "method", "ZS", "LMI", "EH", "STL", "ISR", "SR", "ISPL"
    );
    let yes = |b: bool| if b { "yes" } else { "no" };
    for e in &entries {
        let s = &e.submission;
        let (stl, isr, sr, ispl) =
            s.metrics
                .as_ref()
                .map_or(("-".into(), "-".into(), "-".into(), "-".into()), |m| {
                    (
                        m.stl.map_or_else(|| "-".to_string(), |v| format!("{v:.2}")),
                        format!("{:.2}", m.isr * 100.0),
                        format!("{:.2}", m.sr * 100.0),
                        format!("{:.2}", m.ispl * 100.0),
                    )
                });
        println!(
            "{:>4}  {:<20} {:<24} {:>4} {:>4} {:>4} {stl:>8} {isr:>8} {sr:>8} {ispl:>8}  {}",
            e.rank,
            s.participant,
            s.method,
            yes(s.zero_shot),
            yes(s.large_model_inference),
            yes(s.explicit_history),
            s.submitted_at
        );
    }
    println!("ZS: zero-shot, LMI: large-model inference, EH: explicit history (declared)");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_and_eval_records_give_their_actions() {
        let bench = r#"{"record":{"episode_id":"val-0001","repeat":0,"actions":["MoveAhead","Done"]},"steps":[]}
{"record":{"episode_id":"val-0001","repeat":1,"actions":["LookUp"]},"steps":[]}
{"episode_id":"val-0002","repeat":0,"actions":[]}
"#;
        let episodes = episode_actions(bench, "f", 0).unwrap();
        assert_eq!(episodes.len(), 2);
        assert_eq!(
            episodes[0].steps,
            [
                ReplayStep::act(Action::MoveAhead),
                ReplayStep::act(Action::Done)
            ]
        );
        assert!(episodes[1].steps.is_empty());
        let repeat1 = episode_actions(bench, "f", 1).unwrap();
        assert_eq!(repeat1[0].steps, [ReplayStep::act(Action::LookUp)]);

        let twice =
            "{\"episode_id\":\"a\",\"actions\":[]}\n{\"episode_id\":\"a\",\"actions\":[]}\n";
        let e = episode_actions(twice, "f", 0).unwrap_err().to_string();
        assert!(e.contains("f:2") && e.contains("line 1"), "{e}");
        let bad = "{\"episode_id\":\"a\",\"actions\":[\"Jump\"]}\n";
        let e = format!("{:#}", episode_actions(bad, "f", 0).unwrap_err());
        assert!(e.contains("f:1") && e.contains("Jump"), "{e}");
        assert!(episode_actions("{\"x\":1}\n", "f", 0).is_err());
        assert!(episode_actions("", "f", 0).is_err());
    }
}
