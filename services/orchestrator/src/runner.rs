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
use tpmddn_bench::custom::PreparedEpisodeHouse;
use tpmddn_bench::episode::{Dataset, Episode, EpisodeHouse, SubtaskSpec};
use tpmddn_bench::error::BenchError;
use tpmddn_bench::eval::{EvalSettings, Evaluator};
use tpmddn_bench::measures::DEFAULT_SUCCESS_DISTANCE_M;
use tpmddn_bench::picture::trajectory_picture;
use tpmddn_bench::record::EpisodeRecord;
use tpmddn_core::decision::{ReasonerSpec, ReasonerUsage};
use tpmddn_core::memory::TargetMemoryEntry;
use tpmddn_core::perception::{GROUND_TRUTH_SEGMENTER, MappingSettings, NOISY_SEGMENTER};
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::AgentConfig;
use tpmddn_core::scene::SceneSource;
use tpmddn_core::{Action, AgentPose, CoreError};

use crate::agent::{AgentSettings, Services, TempoStats, Variant, method_agent};
use crate::executor::{
    Capabilities, CustomEpisode, EpisodeEvent, EpisodeRun, EpisodeSelection, NamedOption,
    RunExecutor, RunSpec, StepRecord, Tempo, TopDownPicture,
};
use crate::method::Method;
use crate::picture;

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
            segmenters: vec![GROUND_TRUTH_SEGMENTER.into(), NOISY_SEGMENTER.into()],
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

    fn episode(&self, spec: &RunSpec, episode_id: &str) -> Result<Episode, CoreError> {
        match &spec.selection {
            EpisodeSelection::Dataset { split, .. } => self
                .dataset
                .episode(split, episode_id)
                .cloned()
                .ok_or_else(|| {
                    CoreError::not_found(format!("no episode {episode_id:?} in split {split:?}"))
                }),
            EpisodeSelection::Custom(custom) if episode_id == CUSTOM_EPISODE_ID => {
                self.custom_episode(custom, spec.max_steps)
            }
            EpisodeSelection::Custom(_) => Err(CoreError::not_found(format!(
                "a custom run has the one episode {CUSTOM_EPISODE_ID:?}, not {episode_id:?}"
            ))),
        }
    }

    /// The episode a custom request describes: the start pose given or drawn (seeded) among
    /// the navigable cells, each goal's satisfying objects looked up in the house. The house is
    /// a generated house, a house in the AI2-THOR house JSON schema, an iTHOR room, or a dataset
    /// episode's house (whose start pose is used when the request gives none). A house that
    /// does not load (malformed house JSON, an unknown asset) and goals the house cannot satisfy
    /// are `InvalidArgument`, an unknown iTHOR room or dataset episode `NotFound`.
    pub fn custom_episode(
        &self,
        custom: &CustomEpisode,
        max_steps: Option<u32>,
    ) -> Result<Episode, CoreError> {
        if custom.instruction.trim().is_empty() {
            return Err(CoreError::invalid_argument("custom.instruction is empty"));
        }
        if custom.goals.is_empty() {
            return Err(CoreError::invalid_argument(
                "custom.goals is empty: give the object types that satisfy each subtask, so the \
                 episode can be scored",
            ));
        }
        let (prepared, episode_start) = self.custom_house(&custom.scene)?;
        let start = match custom.start_pose.or(episode_start) {
            Some(p) => {
                if !p.is_finite() {
                    return Err(CoreError::invalid_argument(
                        "custom.start_pose is not finite",
                    ));
                }
                if let Some(why) = prepared.pose_error(&p, &self.agent) {
                    return Err(CoreError::invalid_argument(format!(
                        "custom.start_pose in house {}: {why}",
                        prepared.house.house_id
                    )));
                }
                p
            }
            None => prepared.random_start(custom.start_seed).ok_or_else(|| {
                CoreError::invalid_argument(format!(
                    "house {} has no navigable cell",
                    prepared.house.house_id
                ))
            })?,
        };
        let mut subtasks = Vec::new();
        for (i, goal) in custom.goals.iter().enumerate() {
            let objects = prepared.objects_of_types(&goal.object_types);
            if objects.is_empty() {
                return Err(CoreError::invalid_argument(format!(
                    "custom.goals[{i}]: house {} holds no object of the types {:?}",
                    prepared.house.house_id, goal.object_types
                )));
            }
            subtasks.push(SubtaskSpec {
                text: goal.text.clone(),
                demand_id: format!("custom-{i}"),
                object_types: goal.object_types.clone(),
                objects,
            });
        }
        Ok(Episode {
            episode_id: CUSTOM_EPISODE_ID.to_string(),
            split: "custom".to_string(),
            start_room: prepared.room_at(start.x, start.z).unwrap_or_default(),
            house: prepared.house,
            start_pose: start,
            max_steps: max_steps.unwrap_or(DEFAULT_MAX_STEPS),
            instruction: custom.instruction.clone(),
            subtasks,
            oracle_steps: 0,
        })
    }

    /// The house of a custom episode's `scene`, prepared, with the dataset episode's start
    /// pose when the scene is a dataset episode's house.
    fn custom_house(
        &self,
        scene: &SceneSource,
    ) -> Result<(PreparedEpisodeHouse, Option<AgentPose>), CoreError> {
        let (house, episode_start) = match scene {
            SceneSource::Generated {
                seed,
                rooms,
                asset_split,
            } => {
                let split = asset_split.as_deref().unwrap_or("test");
                let house =
                    EpisodeHouse::generated(*seed, rooms.unwrap_or(4), split).map_err(|e| {
                        CoreError::invalid_argument(format!("custom.scene.asset_split: {e}"))
                    })?;
                (house, None)
            }
            SceneSource::HouseJson { name, json } => {
                if json.trim().is_empty() {
                    return Err(CoreError::invalid_argument(
                        "custom.scene.house_json.json is empty: give the house in the AI2-THOR \
                         house JSON schema",
                    ));
                }
                let name = if name.trim().is_empty() {
                    CUSTOM_HOUSE_NAME.to_string()
                } else {
                    name.clone()
                };
                let scene = SceneSource::HouseJson {
                    name,
                    json: json.clone(),
                };
                return self.scene_house(scene, "custom.scene.house_json");
            }
            SceneSource::Ithor { .. } => {
                return self.scene_house(scene.clone(), "custom.scene.ithor");
            }
            SceneSource::Episode { split, episode_id } => {
                let episode = self.dataset.episode(split, episode_id).ok_or_else(|| {
                    CoreError::not_found(format!(
                        "custom.scene.episode: no episode {episode_id:?} in split {split:?}"
                    ))
                })?;
                (episode.house.clone(), Some(episode.start_pose))
            }
        };
        let house = PreparedEpisodeHouse::prepare(&*self.houses, house, &self.agent)
            .map_err(bench_error)?;
        Ok((house, episode_start))
    }

    /// The house of a `scene` that is not generated, prepared (its house id and room count the
    /// simulator's); errors keep their kind and say which request field (`what`) held it.
    fn scene_house(
        &self,
        scene: SceneSource,
        what: &str,
    ) -> Result<(PreparedEpisodeHouse, Option<AgentPose>), CoreError> {
        let house = PreparedEpisodeHouse::prepare_scene(&*self.houses, scene, &self.agent)
            .map_err(bench_error)
            .map_err(|e| CoreError::new(e.kind, format!("{what}: {}", e.message)))?;
        Ok((house, None))
    }

    /// The agent settings of `spec`'s method ([`agent_settings`] under this executor's run
    /// prefix).
    pub fn agent_settings(&self, spec: &RunSpec, repeat: u32) -> AgentSettings {
        agent_settings(spec, repeat, &self.run_prefix)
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

    /// The record of an episode of `spec` that could not be run at all: stop reason `Error`,
    /// the cause in `error`, nothing scored.
    pub fn failed_run(
        &self,
        spec: &RunSpec,
        episode_id: &str,
        repeat: u32,
        error: &CoreError,
    ) -> EpisodeRun {
        let episode = self.episode(spec, episode_id).ok();
        EpisodeRun::failed(EpisodeRecord::failed(
            episode_id,
            episode.as_ref(),
            spec.method.name(),
            repeat,
            spec.max_steps
                .or(episode.as_ref().map(|e| e.max_steps))
                .unwrap_or(DEFAULT_MAX_STEPS),
            error.to_string(),
            error.kind,
        ))
    }

    /// Runs one episode of `spec` and returns the outcome with the tempo counters.
    pub async fn run_one(
        &self,
        spec: &RunSpec,
        episode_id: &str,
        repeat: u32,
        events: Option<UnboundedSender<EpisodeEvent>>,
    ) -> Result<EpisodeOutcome, CoreError> {
        let episode = &self.episode(spec, episode_id)?;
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
                let steps = world_steps(&agent.steps, [episode.start_pose.x, episode.start_pose.z]);
                Ok(EpisodeOutcome {
                    run: EpisodeRun {
                        record,
                        subtasks: Vec::new(),
                        steps,
                        status_events: Vec::new(),
                        targets: Vec::new(),
                        usage: ReasonerUsage::default(),
                        slow_tempo_s: 0.0,
                        fast_tempo_s: 0.0,
                    },
                    stats: TempoStats::default(),
                })
            }
            _ => {
                let settings = self.agent_settings(spec, repeat);
                let mut agent = method_agent(spec.method.name(), self.services.clone(), settings);
                agent.set_events(events);
                let mut record = evaluator
                    .run_episode(agent.as_mut(), episode, repeat)
                    .await
                    .map_err(bench_error)?;
                record.agent = spec.method.name().to_string();
                let log = agent.log();
                // The agent senses poses relative to the start; the API shows the world's.
                let origin = [episode.start_pose.x, episode.start_pose.z];
                Ok(EpisodeOutcome {
                    run: EpisodeRun {
                        record,
                        subtasks: log.subtasks().to_vec(),
                        steps: world_steps(log.steps(), origin),
                        status_events: log.judgements().to_vec(),
                        targets: log
                            .targets()
                            .iter()
                            .map(|t| TargetMemoryEntry {
                                position_xz: [
                                    t.position_xz[0] + origin[0],
                                    t.position_xz[1] + origin[1],
                                ],
                                ..t.clone()
                            })
                            .collect(),
                        usage: log.usage().clone(),
                        slow_tempo_s: log.stats().slow_s,
                        fast_tempo_s: log.stats().fast_s,
                    },
                    stats: log.stats().clone(),
                })
            }
        }
    }
}

/// `steps` as sensed (poses relative to the start, whose world floor point is `origin_xz`), in
/// the world frame.
fn world_steps(steps: &[StepRecord], origin_xz: [f64; 2]) -> Vec<StepRecord> {
    steps
        .iter()
        .map(|s| StepRecord {
            pose: s.pose.from_relative(origin_xz),
            ..*s
        })
        .collect()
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

/// The id of a custom run's one episode.
pub const CUSTOM_EPISODE_ID: &str = "custom";

/// The house id of a custom episode's house JSON given without a name.
pub const CUSTOM_HOUSE_NAME: &str = "custom-house";

/// Len_max of a custom episode when the run gives none (the paper's 50).
pub const DEFAULT_MAX_STEPS: u32 = 50;

fn bench_error(e: BenchError) -> CoreError {
    match e {
        BenchError::Simulator(e) => e,
        other => CoreError::new(other.kind(), other.to_string()),
    }
}

/// Checks a run's settings (repeats, Len_max, ε_dis, n_tolerance, the planner's), which need
/// no dataset or service: the message names the setting that is out of range.
pub fn check_settings(spec: &RunSpec) -> Result<(), CoreError> {
    if spec.repeats == 0 {
        return Err(CoreError::invalid_argument("repeats must be at least 1"));
    }
    if spec.max_steps == Some(0) {
        return Err(CoreError::invalid_argument("max_steps must be at least 1"));
    }
    if spec.n_tolerance == 0 {
        return Err(CoreError::invalid_argument(
            "n_tolerance must be at least 1 (failures on a target before it is avoided)",
        ));
    }
    if let Some(d) = spec.success_distance_m {
        // The same range the fast policy and StatusMLLM accept, so a run that starts never
        // has its requests refused for it.
        tpmddn_core::planning::check_success_distance(d, "success_distance_m")?;
    }
    spec.planner.validate()?;
    Ok(())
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
        check_settings(spec)?;
        if !spec.segmenter.is_empty() && !self.segmenters.contains(&spec.segmenter) {
            return Err(CoreError::invalid_argument(format!(
                "agent.segmenter: unknown segmenter {:?}; known: {}",
                spec.segmenter,
                self.segmenters.join(", ")
            )));
        }
        if !spec.reasoner_backend.is_empty()
            && !self.reasoner_backends.contains(&spec.reasoner_backend)
        {
            return Err(CoreError::invalid_argument(format!(
                "agent.reasoner.backend: unknown backend {:?}; known: {}",
                spec.reasoner_backend,
                self.reasoner_backends.join(", ")
            )));
        }
        match &spec.selection {
            EpisodeSelection::Custom(custom) => {
                self.custom_episode(custom, spec.max_steps)?;
                Ok(vec![CUSTOM_EPISODE_ID.to_string()])
            }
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
        let steps = picture::drawn_steps(&run.steps);
        trajectory_picture(
            &house,
            &episode,
            &run.record,
            &steps,
            &run.targets,
            max_side_px,
        )
    }
}

/// The agent settings of `spec`'s method for its `repeat`-th run, episodes named under
/// `run_prefix` in the memory bank.
pub fn agent_settings(spec: &RunSpec, repeat: u32, run_prefix: &str) -> AgentSettings {
    let success_distance_m = spec
        .success_distance_m
        .unwrap_or(DEFAULT_SUCCESS_DISTANCE_M);
    let mut planner = spec.planner;
    // Plans end where a Done counts: within ε_dis, less the last move's rounding.
    planner.goal_radius_m = tpmddn_core::planning::goal_radius_for(success_distance_m);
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
        fast_radius_m: success_distance_m,
        episode_prefix: format!("{}{}/", run_prefix, spec.method.name()),
        seed: spec.seed ^ u64::from(repeat).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        ..AgentSettings::default()
    }
}
