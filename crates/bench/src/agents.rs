//! Agents the evaluator can drive, and the two reference agents: `oracle` (ground-truth
//! shortest paths, best subtask order) and `random` (uniform over the six actions, seeded).

use std::collections::BTreeMap;
use std::sync::Arc;

use async_trait::async_trait;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{AgentConfig, StepOutcome};
use tpmddn_core::{Action, AgentPose, Frame, Panorama};
use tpmddn_simulator::SimulatorEngine;
use tpmddn_simulator::engine::PreparedHouse;

use crate::episode::{Episode, EpisodeHouse};
use crate::error::{BenchError, fnv1a64};
use crate::goals::Footprint;
use crate::plan::{PlanTarget, Planner};

/// What an agent is told at the start of an episode.
pub struct AgentTask<'a> {
    /// The episode. Only reference agents (the oracle) may read its ground truth (subtask
    /// object types and objects); an agent under evaluation reads `instruction` only.
    pub episode: &'a Episode,
    /// The instruction.
    pub instruction: &'a str,
    /// The start pose as the agent senses it ([`Sensors::start_pose`]: position 0, 0; the
    /// start's yaw and horizon). Reference agents find the world pose in `episode`.
    pub start_pose: AgentPose,
    /// The step budget (Len_max).
    pub max_steps: u32,
    /// The success distance ε_dis, metres.
    pub success_distance_m: f64,
    /// The agent's body and camera.
    pub agent: &'a AgentConfig,
    /// Which repeat of the episode this is, from 0.
    pub repeat: u32,
}

/// An agent's choice for the next step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// The primitive action.
    pub action: Action,
    /// For `Done`: the subtask the agent declares satisfied; `None` lets the evaluator check
    /// every pending subtask.
    pub subtask: Option<usize>,
}

impl Decision {
    /// `action` with no declared subtask.
    pub fn act(action: Action) -> Self {
        Decision {
            action,
            subtask: None,
        }
    }
}

/// What an agent can sense during an episode: its last step's outcome and the camera, as a
/// robot's odometry gives them: every pose (and every frame's camera pose) is relative to the
/// episode's start position, the start's floor point being the origin, axes and yaw those of
/// the house (a compass). Panoramas are free (not steps) and counted separately.
pub struct Sensors<'a> {
    sim: &'a dyn Simulator,
    session_id: &'a str,
    /// The start's world floor point (x, z), metres: the origin of what the agent senses.
    origin_xz: [f64; 2],
    /// The agent's pose now, relative to the start.
    pub pose: AgentPose,
    /// The outcome of the last action (its pose relative to the start), if any.
    pub last: Option<StepOutcome>,
    /// Steps taken so far.
    pub steps: u32,
    /// Panoramas taken so far.
    pub panoramas: u32,
}

impl<'a> Sensors<'a> {
    /// Sensors on session `session_id` of `sim`, whose agent starts at `start` (world frame).
    pub fn new(sim: &'a dyn Simulator, session_id: &'a str, start: AgentPose) -> Self {
        let origin_xz = [start.x, start.z];
        Sensors {
            sim,
            session_id,
            origin_xz,
            pose: start.relative_to(origin_xz),
            last: None,
            steps: 0,
            panoramas: 0,
        }
    }

    /// The start pose as the agent senses it (position 0, 0; the start's yaw and horizon).
    pub fn start_pose(start: AgentPose) -> AgentPose {
        start.relative_to([start.x, start.z])
    }

    /// Takes in the outcome of one more step (`outcome.pose` in the world frame).
    pub fn record_step(&mut self, outcome: StepOutcome) {
        self.pose = outcome.pose.relative_to(self.origin_xz);
        self.last = Some(StepOutcome {
            pose: self.pose,
            ..outcome
        });
        self.steps += 1;
    }

    /// The current camera frame, relative to the start.
    pub async fn observe(&self) -> Result<Frame, BenchError> {
        Ok(self
            .sim
            .observe(self.session_id)
            .await?
            .relative_to(self.origin_xz))
    }

    /// A panorama at the current pose (counted in `panoramas`, not in steps), relative to the
    /// start. When the start is the world's origin it comes in the form the simulator's
    /// transport delivered it ([`Simulator::panorama_to_relay`]), for a mapper of the same
    /// transport to take as it is; otherwise decoded and moved.
    pub async fn panorama(&mut self) -> Result<Panorama, BenchError> {
        let panorama = self.sim.panorama_to_relay(self.session_id).await?;
        self.panoramas += 1;
        Ok(panorama.relative_to(self.origin_xz))
    }
}

/// An agent the evaluator can drive.
#[async_trait]
pub trait Agent: Send {
    /// The agent's name for reports (`oracle`, `random`).
    fn name(&self) -> &str;
    /// Starts an episode.
    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError>;
    /// The next action, or `None` when the agent stops on its own (the episode ends with
    /// `StopReason::GaveUp`).
    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError>;
    /// Sees the sensors once more after the episode's last action (its outcome, the final
    /// pose); the default does nothing.
    async fn finish(&mut self, _sensors: &Sensors<'_>) -> Result<(), BenchError> {
        Ok(())
    }
}

/// Where the ground truth of an episode's house comes from (for the oracle and the
/// path-length measures).
pub trait HouseSource: Send + Sync {
    /// The prepared house (scene, collision world, navigable grid) of `house` for `agent`.
    fn house(
        &self,
        house: &EpisodeHouse,
        agent: &AgentConfig,
    ) -> Result<Arc<PreparedHouse>, BenchError>;
}

impl HouseSource for SimulatorEngine {
    fn house(
        &self,
        house: &EpisodeHouse,
        agent: &AgentConfig,
    ) -> Result<Arc<PreparedHouse>, BenchError> {
        Ok(self.prepare(&house.scene_source(), agent)?)
    }
}

/// The footprints of each subtask's satisfying objects in `house`, by the episode's instance
/// ids; an error names an object missing from the house.
pub fn subtask_footprints(
    house: &PreparedHouse,
    episode: &Episode,
) -> Result<Vec<Vec<Footprint>>, BenchError> {
    episode
        .subtasks
        .iter()
        .map(|s| {
            s.objects
                .iter()
                .map(|o| {
                    house
                        .scene
                        .object(o.id)
                        .filter(|so| so.name == o.name)
                        .map(Footprint::of)
                        .ok_or_else(|| {
                            BenchError::episode(
                                &episode.episode_id,
                                format!(
                                    "object {} (id {}) is not in house {}",
                                    o.name, o.id, episode.house.house_id
                                ),
                            )
                        })
                })
                .collect()
        })
        .collect()
}

/// The reference oracle: plans the shortest action sequence over every subtask order on the
/// ground truth (see [`crate::plan`]) and executes it, replanning if the simulator ever
/// disagrees with the plan.
pub struct OracleAgent {
    houses: Arc<dyn HouseSource>,
    house: Option<Arc<PreparedHouse>>,
    targets: Vec<PlanTarget>,
    pending: Vec<usize>,
    agent: AgentConfig,
    eps_m: f64,
    budget: u32,
    plan: Vec<Action>,
    poses: Vec<AgentPose>,
    credits: Vec<Vec<usize>>,
    cursor: usize,
    done_count: usize,
    /// The episode's start, world floor point (x, z): sensed poses are relative to it.
    origin_xz: [f64; 2],
}

impl OracleAgent {
    /// An oracle reading ground truth from `houses`.
    pub fn new(houses: Arc<dyn HouseSource>) -> Self {
        OracleAgent {
            houses,
            house: None,
            targets: Vec::new(),
            pending: Vec::new(),
            agent: AgentConfig::default(),
            eps_m: 0.0,
            budget: 0,
            plan: Vec::new(),
            poses: Vec::new(),
            credits: Vec::new(),
            cursor: 0,
            done_count: 0,
            origin_xz: [0.0, 0.0],
        }
    }

    fn replan(&mut self, from: AgentPose, steps_taken: u32) {
        self.plan.clear();
        self.poses.clear();
        self.credits.clear();
        self.cursor = 0;
        self.done_count = 0;
        let Some(house) = &self.house else {
            return;
        };
        let planner = Planner::new(house, &self.agent, self.eps_m);
        let targets: Vec<PlanTarget> = self
            .pending
            .iter()
            .map(|&i| self.targets[i].clone())
            .collect();
        let budget = self.budget.saturating_sub(steps_taken);
        if let Some(plan) = planner.best_plan(from, &targets, budget) {
            self.plan = plan.actions;
            self.poses = plan.poses;
            self.credits = plan
                .credits
                .into_iter()
                .map(|c| c.into_iter().map(|k| self.pending[k]).collect())
                .collect();
        } else {
            tracing::warn!("oracle found no plan within {budget} steps");
        }
    }
}

#[async_trait]
impl Agent for OracleAgent {
    fn name(&self) -> &str {
        "oracle"
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        let house = self.houses.house(&task.episode.house, task.agent)?;
        let footprints = subtask_footprints(&house, task.episode)?;
        self.targets = footprints
            .into_iter()
            .map(|f| PlanTarget::new(&house, f, task.success_distance_m))
            .collect();
        self.pending = (0..self.targets.len()).collect();
        self.house = Some(house);
        self.agent = *task.agent;
        self.eps_m = task.success_distance_m;
        self.budget = task.max_steps;
        let start = task.episode.start_pose;
        self.origin_xz = [start.x, start.z];
        self.replan(start, 0);
        Ok(())
    }

    async fn act(&mut self, sensors: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        // The pose the plan expected after the previous action.
        if self.cursor > 0 {
            let expected = self.poses[self.cursor - 1];
            if self.plan[self.cursor - 1] == Action::Done {
                let credited = self
                    .credits
                    .get(self.done_count)
                    .cloned()
                    .unwrap_or_default();
                self.pending.retain(|k| !credited.contains(k));
                self.done_count += 1;
            }
            let p = sensors.pose.from_relative(self.origin_xz);
            if (expected.x - p.x).abs() > 1e-9
                || (expected.z - p.z).abs() > 1e-9
                || (expected.yaw_deg - p.yaw_deg).abs() > 1e-9
            {
                tracing::warn!("oracle: the simulator disagrees with the plan; replanning");
                self.replan(p, sensors.steps);
            }
        }
        let Some(&action) = self.plan.get(self.cursor) else {
            return Ok(Some(Decision::act(Action::Done)));
        };
        self.cursor += 1;
        Ok(Some(Decision::act(action)))
    }
}

/// The random reference agent: each step one of the six actions, uniformly, from a generator
/// seeded by the run seed, the episode id and the repeat.
pub struct RandomAgent {
    seed: u64,
    rng: ChaCha8Rng,
}

impl RandomAgent {
    /// A random agent for run seed `seed`.
    pub fn new(seed: u64) -> Self {
        RandomAgent {
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

#[async_trait]
impl Agent for RandomAgent {
    fn name(&self) -> &str {
        "random"
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        let key = format!("{}:{}:{}", self.seed, task.episode.episode_id, task.repeat);
        self.rng = ChaCha8Rng::seed_from_u64(fnv1a64(key.as_bytes()));
        Ok(())
    }

    async fn act(&mut self, _: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        let i = self.rng.random_range(0..Action::ALL.len());
        Ok(Some(Decision::act(Action::ALL[i])))
    }
}

/// Replays recorded actions (a leaderboard submission, a saved trajectory): per episode id,
/// the decisions in order; it stops when they run out (an unknown episode has none).
pub struct ReplayAgent {
    episodes: BTreeMap<String, Vec<Decision>>,
    current: Vec<Decision>,
    cursor: usize,
}

impl ReplayAgent {
    /// A replay of `episodes` (episode id to its decisions).
    pub fn new(episodes: BTreeMap<String, Vec<Decision>>) -> Self {
        ReplayAgent {
            episodes,
            current: Vec::new(),
            cursor: 0,
        }
    }
}

#[async_trait]
impl Agent for ReplayAgent {
    fn name(&self) -> &str {
        "replay"
    }

    async fn reset(&mut self, task: &AgentTask<'_>) -> Result<(), BenchError> {
        self.current = self
            .episodes
            .get(&task.episode.episode_id)
            .cloned()
            .unwrap_or_default();
        self.cursor = 0;
        Ok(())
    }

    async fn act(&mut self, _: &mut Sensors<'_>) -> Result<Option<Decision>, BenchError> {
        let next = self.current.get(self.cursor).copied();
        self.cursor += 1;
        Ok(next)
    }
}
