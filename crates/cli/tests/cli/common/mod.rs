//! What the tests that run `tpmddn serve` as processes share: starting a service and reading
//! the address it prints, and killing it when the test ends, passed or not.

// Each test binary compiles this module and uses a part of it.
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A `tpmddn serve` process, killed when dropped (a failing test leaves no server behind).
pub struct Server(pub Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `tpmddn serve SERVICE ARGS...` (with no service URL taken from the environment) and
/// returns it with the address it printed as `<service> listening on ADDR`, once it has also
/// printed `more` other lines containing `listening on` (a second listener).
pub fn start_with(service: &str, args: &[&str], more: usize) -> (Server, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tpmddn"))
        .arg("serve")
        .arg(service)
        .args(args)
        .env_remove("TPMDDN_SIMULATOR_URL")
        .env_remove("TPMDDN_MAPPING_URL")
        .env_remove("TPMDDN_DECISION_URL")
        .env_remove("TPMDDN_PLANNER_URL")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("the binary starts");
    let stdout = child.stdout.take().expect("stdout");
    let server = Server(child);
    let mut lines = BufReader::new(stdout).lines();
    let prefix = format!("{service} listening on ");
    let (mut addr, mut others) = (None, 0);
    while addr.is_none() || others < more {
        let line = lines
            .next()
            .expect("the service prints its address")
            .expect("stdout is text");
        if let Some(a) = line.strip_prefix(&prefix) {
            addr = Some(a.to_string());
        } else if line.contains("listening on") {
            others += 1;
        }
    }
    // Keep draining stdout so the child never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    (server, addr.unwrap_or_default())
}

/// [`start_with`] waiting for the service's own address only.
pub fn start(service: &str, args: &[&str]) -> (Server, String) {
    start_with(service, args, 0)
}

/// Whether the embedding model the in-process reasoner needs is installed; without it a test
/// says SKIPPED, except under CI where its absence is a failure.
pub fn model_installed() -> bool {
    let model = tpmddn_decision::default_model_dir();
    match tpmddn_decision::ModelFiles::in_dir(&model) {
        Ok(_) => true,
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must install the embedding model: {e}"
            );
            eprintln!("SKIPPED: the embedding model is not installed ({e})");
            false
        }
    }
}

/// Run `id` as the episodes API reports it now, with its episode records.
pub async fn run_state(client: &mut Episodes, id: &str) -> tpmddn_proto::v1::Run {
    client
        .get_run(tpmddn_proto::v1::GetRunRequest {
            run_id: id.into(),
            include_episodes: true,
        })
        .await
        .expect("get run")
        .into_inner()
}

/// The episodes API's client of these tests.
pub type Episodes = tpmddn_proto::v1::episodes_client::EpisodesClient<tonic::transport::Channel>;

/// Submits a run of AWMSystem on the first `limit` episodes of the val split, with idempotency
/// key `request_id` (none when empty); the run as accepted.
pub async fn submit_awm_val(
    client: &mut Episodes,
    limit: u32,
    request_id: &str,
) -> tpmddn_proto::v1::Run {
    use tpmddn_proto::v1 as pb;
    client
        .submit_run(pb::SubmitRunRequest {
            episodes: Some(pb::submit_run_request::Episodes::Dataset(
                pb::DatasetSelection {
                    split: "val".into(),
                    episode_ids: vec![],
                    limit,
                },
            )),
            agent: Some(pb::AgentSpec {
                method: "awm".into(),
                ..Default::default()
            }),
            request_id: request_id.into(),
            ..Default::default()
        })
        .await
        .expect("submitted")
        .into_inner()
}

/// Waits until run `id` has an episode recorded (at most 300 s) and returns the run then.
pub async fn first_episode_done(client: &mut Episodes, id: &str) -> tpmddn_proto::v1::Run {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    loop {
        let r = run_state(client, id).await;
        if r.episodes_done >= 1 {
            return r;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no episode ended within 300 s"
        );
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
}
