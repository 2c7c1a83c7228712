//! The executor of runs over the ports: dataset episodes scored by the bench evaluator, with
//! AWMSystem, its ablations and the baselines built from [`crate::agent::TempoAgent`], and the
//! reference agents (random, oracle) of `tpmddn-bench`.
//!
//! The same [`Executor`] serves `tpmddn bench` (services in process) and `tpmddn serve
//! orchestrator` (services as gRPC clients): only the [`Services`] and the simulator differ.

use std::sync::Arc;

use async_trait::async_trait;
use tokio::sync::mpsc::UnboundedSender;
use tpmddn_bench::agents::{
    Agent, AgentTask, Decision, HouseSource, OracleAgent, RandomAgent, Sensors,
};
use tpmddn_bench::episode::{Dataset, Episode};
use tpmddn_bench::error::BenchError;
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_bench::measures::DEFAULT_SUCCESS_DISTANCE_M;
use tpmddn_core::decision::{ReasonerSpec, ReasonerUsage};
use tpmddn_core::perception::MappingSettings;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::AgentConfig;
use tpmddn_core::{Action, CoreError};

use crate::agent::{AgentSettings, Services, TempoAgent, TempoStats, Variant};
use crate::executor::{
    Capabilities, EpisodeEvent, EpisodeRun, EpisodeSelection, NamedOption, RunExecutor, RunSpec,
    StepRecord, Tempo, TopDownPicture,
};
use crate::method::Method;
use crate::picture;

/// The segmenter `awm-noisy` uses (the mapping service's seeded noisy detector).
pub const NOISY_SEGMENTER: &str = "noisy";

/// Runs episodes of a dataset with any method.
pub struct Executor {
    dataset: Arc<Dataset>,
    simulator: Arc<dyn Simulator>,
    houses: Arc<dyn HouseSource>,
    services: Services,
    agent: AgentConfig,
    reasoner_backends: Vec<String>,
    segmenters: Vec<String>,
    run_prefix: String,
}

/// One episode's outcome with the agent-side counters `tpmddn bench` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeOutcome {
    /// What the API keeps.
    pub run: EpisodeRun,
    /// Slow/fast tempo counters (zero for the reference agents).
    pub stats: TempoStats,
}

impl Executor {
    /// An executor of `dataset`'s episodes on `simulator` (scored with the ground truth of
    /// `houses`), the agents talking to `services`. `run_prefix` keeps the memory-bank episode
    /// ids of different runs apart.
    pub fn new(
        dataset: Arc<Dataset>,
        simulator: Arc<dyn Simulator>,
        houses: Arc<dyn HouseSource>,
        services: Services,
        run_prefix: impl Into<String>,
    ) -> Self {
        Executor {
            dataset,
            simulator,
            houses,
            services,
            agent: AgentConfig::default(),
            reasoner_backends: vec!["embedded".into()],
            segmenters: vec!["ground-truth".into(), NOISY_SEGMENTER.into()],
            run_prefix: run_prefix.into(),
        }
    }

    /// Names the reasoner backends and segmenters the services offer (for capabilities).
    pub fn with_options(mut self, reasoner_backends: Vec<String>, segmenters: Vec<String>) -> Self {
        self.reasoner_backends = reasoner_backends;
        self.segmenters = segmenters;
        self
    }

    /// The dataset.
    pub fn dataset(&self) -> &Dataset {
        &self.dataset
    }

    fn episode(&self, spec: &RunSpec, episode_id: &str) -> Result<&Episode, CoreError> {
        match &spec.selection {
            EpisodeSelection::Dataset { split, .. } => {
                self.dataset.episode(split, episode_id).ok_or_else(|| {
                    CoreError::not_found(format!("no episode {episode_id:?} in split {split:?}"))
                })
            }
            EpisodeSelection::Custom(_) => Err(custom_unsupported()),
        }
    }

    /// The agent settings of `spec`'s method.
    pub fn agent_settings(&self, spec: &RunSpec, repeat: u32) -> AgentSettings {
        let mut planner = spec.planner;
        let mut status_mllm = true;
        let mut segmenter = spec.segmenter.clone();
        let variant = match spec.method {
            Method::InstructNavLike => {
                planner.block_correct = false;
                planner.beyond_correct = false;
                status_mllm = false;
                Variant::InstructNavLike
            }
            Method::MoDdnLike => {
                status_mllm = false;
                Variant::MoDdnLike
            }
            Method::DdnLike => {
                status_mllm = false;
                Variant::DdnLike
            }
            Method::AwmNoBlock => {
                planner.block_correct = false;
                Variant::Awm
            }
            Method::AwmNoBeyond => {
                planner.beyond_correct = false;
                Variant::Awm
            }
            Method::AwmNoStatus => {
                status_mllm = false;
                Variant::Awm
            }
            Method::AwmNoisy => {
                if segmenter.is_empty() {
                    segmenter = NOISY_SEGMENTER.to_string();
                }
                Variant::Awm
            }
            Method::Awm | Method::Random | Method::Oracle => Variant::Awm,
        };
        AgentSettings {
            variant,
            planner,
            mapping: MappingSettings {
                segmenter,
                ..MappingSettings::default()
            },
            reasoner: ReasonerSpec {
                backend: spec.reasoner_backend.clone(),
                ..ReasonerSpec::default()
            },
            n_tolerance: spec.n_tolerance,
            status_mllm,
            fast_radius_m: spec
                .success_distance_m
                .unwrap_or(DEFAULT_SUCCESS_DISTANCE_M),
            episode_prefix: format!("{}{}/", self.run_prefix, spec.method.name()),
            seed: spec.seed ^ u64::from(repeat).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            ..AgentSettings::default()
        }
    }

    fn evaluator(&self, spec: &RunSpec) -> Result<Evaluator, CoreError> {
        Evaluator::new(
            self.simulator.clone(),
            self.houses.clone(),
            EvalSettings {
                success_distance_m: spec
                    .success_distance_m
                    .unwrap_or(DEFAULT_SUCCESS_DISTANCE_M),
                max_steps: spec.max_steps,
                agent: self.agent,
            },
        )
        .map_err(|e| CoreError::invalid_argument(e.to_string()))
    }

    /// Runs one episode of `spec` and returns the outcome with the tempo counters.
    pub async fn run_one(
        &self,
        spec: &RunSpec,
        episode_id: &str,
        repeat: u32,
        events: Option<UnboundedSender<EpisodeEvent>>,
    ) -> Result<EpisodeOutcome, CoreError> {
        let episode = self.episode(spec, episode_id)?;
        let evaluator = self.evaluator(spec)?;
        match spec.method {
            Method::Random | Method::Oracle => {
                let inner: Box<dyn Agent> = match spec.method {
                    Method::Random => Box::new(RandomAgent::new(spec.seed)),
                    _ => Box::new(OracleAgent::new(self.houses.clone())),
                };
                let mut agent = Recording {
                    inner,
                    last: None,
                    steps: Vec::new(),
                };
                let record = evaluator
                    .run_episode(&mut agent, episode, repeat)
                    .await
                    .map_err(bench_error)?;
                let steps = agent.steps;
                Ok(EpisodeOutcome {
                    run: EpisodeRun {
                        record,
                        subtasks: Vec::new(),
                        steps,
                        status_events: Vec::new(),
                        targets: Vec::new(),
                        usage: ReasonerUsage::default(),
                    },
                    stats: TempoStats::default(),
                })
            }
            _ => {
                let settings = self.agent_settings(spec, repeat);
                let mut agent =
                    TempoAgent::new(spec.method.name(), self.services.clone(), settings);
                agent.set_events(events);
                let mut record = evaluator
                    .run_episode(&mut agent, episode, repeat)
                    .await
                    .map_err(bench_error)?;
                record.agent = spec.method.name().to_string();
                Ok(EpisodeOutcome {
                    run: EpisodeRun {
                        record,
                        subtasks: agent.subtasks().to_vec(),
                        steps: agent.steps().to_vec(),
                        status_events: agent.judgements().to_vec(),
                        targets: agent.targets().to_vec(),
                        usage: agent.usage().clone(),
                    },
                    stats: agent.stats().clone(),
                })
            }
        }
    }
}

/// Wraps a reference agent to keep its trajectory (every action with its feedback and pose).
struct Recording {
    inner: Box<dyn Agent>,
    last: Option<Action>,
    steps: Vec<StepRecord>,
}

impl Recording {
    fn see(&mut self, sensors: &Sensors<'_>) {
        if let (Some(out), Some(action)) = (&sensors.last, self.last)
            && self.steps.last().is_none_or(|s| s.step < sensors.steps)
        {
            self.steps.push(StepRecord {
                step: sensors.steps,
                action,
                feedback: out.feedback,
                pose: out.pose,
                tempo: Tempo::Unspecified,
                subtask_index: 0,
            });
        }
    }
}

#[async_trait]
impl Agent for Recording {
    fn name(&self) -> &str {
        self.inner.name()
    }
    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        self.steps.clear();
        self.last = None;
        self.inner.reset(task).await
    }
    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        self.see(sensors);
        let d = self.inner.act(sensors).await?;
        self.last = d.map(|d| d.action);
        Ok(d)
    }
    async fn finish(&mut self, sensors: &Sensors<'_>) -> Result<(), BenchError> {
        self.see(sensors);
        self.inner.finish(sensors).await
    }
}

fn custom_unsupported() -> CoreError {
    CoreError::new(
        tpmddn_core::ErrorKind::FailedPrecondition,
        "custom episodes are not supported by this executor yet; submit dataset episodes",
    )
}

fn bench_error(e: BenchError) -> CoreError {
    match e {
        BenchError::Simulator(e) => e,
        BenchError::Settings(m) => CoreError::invalid_argument(m),
        other => CoreError::internal(other.to_string()),
    }
}

#[async_trait]
impl RunExecutor for Executor {
    fn capabilities(&self) -> Capabilities {
        Capabilities {
            methods: Method::ALL
                .iter()
                .map(|m| NamedOption {
                    name: m.name().to_string(),
                    description: m.description().to_string(),
                })
                .collect(),
            reasoner_backends: self.reasoner_backends.clone(),
            segmenters: self.segmenters.clone(),
        }
    }

    async fn resolve(&self, spec: &RunSpec) -> Result<Vec<String>, CoreError> {
        if spec.repeats == 0 {
            return Err(CoreError::invalid_argument("repeats must be at least 1"));
        }
        if spec.max_steps == Some(0) {
            return Err(CoreError::invalid_argument("max_steps must be at least 1"));
        }
        if let Some(d) = spec.success_distance_m
            && !(d.is_finite() && d > 0.0)
        {
            return Err(CoreError::invalid_argument(
                "success_distance_m must be a positive number of metres",
            ));
        }
        spec.planner.validate()?;
        if !spec.segmenter.is_empty() && !self.segmenters.contains(&spec.segmenter) {
            return Err(CoreError::invalid_argument(format!(
                "unknown segmenter {:?}; known: {}",
                spec.segmenter,
                self.segmenters.join(", ")
            )));
        }
        match &spec.selection {
            EpisodeSelection::Custom(_) => Err(custom_unsupported()),
            EpisodeSelection::Dataset {
                split,
                episode_ids,
                limit,
            } => {
                let Some(s) = self.dataset.split(split) else {
                    return Err(CoreError::invalid_argument(format!(
                        "unknown split {split:?}; known: {}",
                        self.dataset.split_names().join(", ")
                    )));
                };
                let mut ids: Vec<String> = if episode_ids.is_empty() {
                    s.episodes.iter().map(|e| e.episode_id.clone()).collect()
                } else {
                    for id in episode_ids {
                        if self.dataset.episode(split, id).is_none() {
                            return Err(CoreError::not_found(format!(
                                "no episode {id:?} in split {split:?}"
                            )));
                        }
                    }
                    episode_ids.clone()
                };
                if *limit > 0 {
                    ids.truncate(*limit as usize);
                }
                Ok(ids)
            }
        }
    }

    async fn run_episode(
        &self,
        spec: &RunSpec,
        episode_id: &str,
        repeat: u32,
        events: Option<UnboundedSender<EpisodeEvent>>,
    ) -> Result<EpisodeRun, CoreError> {
        Ok(self.run_one(spec, episode_id, repeat, events).await?.run)
    }

    fn top_down(
        &self,
        spec: &RunSpec,
        run: &EpisodeRun,
        max_side_px: u32,
    ) -> Result<TopDownPicture, CoreError> {
        let episode = self.episode(spec, &run.record.episode_id)?;
        let house = self
            .houses
            .house(&episode.house, &self.agent)
            .map_err(bench_error)?;
        picture::trajectory_picture(&house.scene, episode, run, max_side_px)
    }
}
