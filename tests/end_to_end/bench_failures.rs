//! `run_bench` records an episode that cannot run (its simulator session cannot be opened) as
//! failed with the cause, and goes on with the others.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use async_trait::async_trait;
use tpmddn_bench::episode::Dataset;
use tpmddn_bench::record::StopReason;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SceneInfo, SessionInfo, SessionSpec, StepOutcome};
use tpmddn_core::{Action, AgentPose, CoreError, Frame};
use tpmddn_orchestrator::Method;
use tpmddn_orchestrator::bench::run_bench;
use tpmddn_orchestrator::executor::{EpisodeSelection, RunSpec};
use tpmddn_orchestrator::runner::Executor;
use tpmddn_planner::AffordancePlanner;
use tpmddn_simulator::SimulatorEngine;

use crate::support::NoReasoner;

/// A simulator that refuses every second session (a stand-in for a service that died).
struct FlakySimulator {
    inner: SimulatorEngine,
    opened: AtomicU32,
}

#[async_trait]
impl Simulator for FlakySimulator {
    async fn create_session(&self, spec: SessionSpec) -> Result<SessionInfo, CoreError> {
        if self.opened.fetch_add(1, Ordering::SeqCst) % 2 == 1 {
            return Err(CoreError::unavailable("simulator went away"));
        }
        self.inner.create_session(spec).await
    }
    async fn reset(&self, id: &str, pose: Option<AgentPose>) -> Result<SessionInfo, CoreError> {
        self.inner.reset(id, pose).await
    }
    async fn step(&self, id: &str, action: Action) -> Result<StepOutcome, CoreError> {
        self.inner.step(id, action).await
    }
    async fn observe(&self, id: &str) -> Result<Frame, CoreError> {
        self.inner.observe(id).await
    }
    async fn panorama(&self, id: &str) -> Result<Vec<Frame>, CoreError> {
        self.inner.panorama(id).await
    }
    async fn scene_info(&self, id: &str) -> Result<SceneInfo, CoreError> {
        self.inner.scene_info(id).await
    }
    async fn geodesic_distance(
        &self,
        id: &str,
        a: [f64; 2],
        b: [f64; 2],
    ) -> Result<Option<f64>, CoreError> {
        self.inner.geodesic_distance(id, a, b).await
    }
    async fn close_session(&self, id: &str) -> Result<(), CoreError> {
        self.inner.close_session(id).await
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_episode_that_cannot_run_is_recorded_as_failed_and_the_run_goes_on() {
    let dataset = Arc::new(Dataset::new([crate::support::val_split()]));
    let services =
        crate::support::in_memory_services(Arc::new(NoReasoner), Arc::new(AffordancePlanner)).await;
    let simulator = Arc::new(FlakySimulator {
        inner: SimulatorEngine::default(),
        opened: AtomicU32::new(0),
    });
    let houses = Arc::new(SimulatorEngine::default());
    let executor = Arc::new(Executor::new(dataset, simulator, houses, services, "f/"));
    let mut spec = RunSpec::split("val", Method::Random);
    spec.selection = EpisodeSelection::Dataset {
        split: "val".into(),
        episode_ids: Vec::new(),
        limit: 4,
    };
    let mut kept = Vec::new();
    let report = run_bench(
        executor,
        &spec,
        &[Method::Random],
        1,
        &|_, _, _| {},
        &mut |_, r| kept.push(r.clone()),
    )
    .await
    .expect("the run goes on");
    assert_eq!(kept.len(), 4);
    let failed: Vec<_> = kept
        .iter()
        .filter(|r| r.record.stop_reason == StopReason::Error)
        .collect();
    assert_eq!(failed.len(), 2);
    for r in &failed {
        let cause = r.record.error.as_deref().unwrap_or_default();
        assert!(cause.contains("simulator went away"), "{cause}");
        assert!(!r.record.house_id.is_empty());
    }
    assert_eq!(report.methods[0].errors, 2);
    assert_eq!(report.methods[0].episodes, 4);
}
