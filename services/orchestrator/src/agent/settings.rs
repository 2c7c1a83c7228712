//! The agent's settings: every constant the paper names, and which parts run.

use tpmddn_core::decision::ReasonerSpec;
use tpmddn_core::perception::MappingSettings;
use tpmddn_core::planning::PlannerSettings;

/// Which parts of AWMSystem run: AWMSystem itself, its ablations and the baselines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// AWMSystem (ablations switch the corrector parts in the planner settings, StatusMLLM
    /// with `status_mllm`, the detector with the mapping segmenter).
    Awm,
    /// The reasoner every step: panorama, MASMap, LocateLLM and a new plan each step, its first
    /// action taken; no corrector, no fast policy, no StatusMLLM (a stand-in for InstructNav).
    InstructNavLike,
    /// MASMap and the fast policy without LocateLLM: the nearest remembered object of a pending
    /// subtask's candidate types, else the nearest frontier (a stand-in for MO-DDN).
    MoDdnLike,
    /// The fast policy alone over the instruction's candidate types: no map, no planner, no
    /// StatusMLLM (a stand-in for DDN).
    DdnLike,
}

/// Settings of a [`TempoAgent`](super::TempoAgent): every constant the paper names, with its values by default.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSettings {
    /// The parts that run.
    pub variant: Variant,
    /// τ_obs, n_waypoint, n_block and the corrector switches.
    pub planner: PlannerSettings,
    /// MASMap's settings (the segmenter among them).
    pub mapping: MappingSettings,
    /// The reasoner backend for the three decision modules.
    pub reasoner: ReasonerSpec,
    /// n_tolerance: consecutive failures of a target before LocateLLM avoids it (2).
    pub n_tolerance: u32,
    /// Whether StatusMLLM judges each Done (off: the pursued subtask is declared done).
    pub status_mllm: bool,
    /// The fast tempo takes over within this planar distance of the target object, metres
    /// (ε_dis, 1.5).
    pub fast_radius_m: f64,
    /// Most fast-tempo actions spent on one target before it is given up (8).
    pub fast_max_steps: u32,
    /// The fast policy's name; empty: the service's default.
    pub policy: String,
    /// Prefix of the memory-bank episode ids (a run id), so runs never collide.
    pub episode_prefix: String,
    /// Seed of the fast policy's exploration.
    pub seed: u64,
    /// Whether AWMSystem stops (Done, StatusMLLM judging the view) when its path passes within
    /// ε_dis of a remembered object of a pending subtask's candidate types (once per object).
    pub stop_in_passing: bool,
    /// Unseen cells within this distance of a place the agent stood are planned through,
    /// metres: a level camera 1.5 m up with a 90° field of view sees the floor only from
    /// 1.5 m away (1.5).
    pub blind_radius_m: f64,
}

impl Default for AgentSettings {
    fn default() -> Self {
        AgentSettings {
            variant: Variant::Awm,
            planner: PlannerSettings::default(),
            mapping: MappingSettings::default(),
            reasoner: ReasonerSpec::default(),
            n_tolerance: tpmddn_core::decision::N_TOLERANCE,
            status_mllm: true,
            fast_radius_m: 1.5,
            fast_max_steps: 8,
            policy: String::new(),
            episode_prefix: String::new(),
            seed: 0,
            stop_in_passing: true,
            blind_radius_m: 1.5,
        }
    }
}
