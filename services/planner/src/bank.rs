//! The planner reading an episode's grids from MASMap when a request carries none.
//!
//! [`MappedPlanner`] wraps [`AffordancePlanner`] with a [`Mapper`] (in process over the memory
//! bank, or a gRPC client of the mapping service): a plan or correct request without an inline
//! grid is planned on the episode's MASMap grids ([`tpmddn_core::mapped_grid::planning_grid_from_mapped`]),
//! with the failures in the request's history marked on it as the corrector marks them, so a
//! stateless planner replica gives the same answer as one that kept the marked grid. A request
//! with a grid is planned on that grid.

use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_core::CoreError;
use tpmddn_core::mapped_grid::{mark_failures, planning_grid_from_mapped};
use tpmddn_core::perception::{Grid, GridLayer, Mapper};
use tpmddn_core::planning::{
    CorrectRequest, CorrectResponse, FailureEvent, PlanOutcome, PlanRequest, Planner,
    PlannerSettings, PlanningGrid,
};

use crate::planner::AffordancePlanner;

/// The affordance planner over the episode grids a [`Mapper`] serves.
#[derive(Clone)]
pub struct MappedPlanner {
    mapper: Arc<dyn Mapper>,
    planner: AffordancePlanner,
}

impl MappedPlanner {
    /// A planner reading grids from `mapper` when a request has none.
    pub fn new(mapper: Arc<dyn Mapper>) -> Self {
        MappedPlanner {
            mapper,
            planner: AffordancePlanner,
        }
    }

    /// The planning grid of `episode_id` from MASMap with `history`'s failures marked;
    /// `None` when nothing was mapped yet.
    pub async fn episode_grid(
        &self,
        episode_id: &str,
        history: &[FailureEvent],
        settings: &PlannerSettings,
    ) -> Result<Option<PlanningGrid>, CoreError> {
        let grids = self
            .mapper
            .grids(episode_id, &[GridLayer::Navigable, GridLayer::Obstacle])
            .await?;
        planning_grid_with_failures(&grids, history, settings)
    }
}

/// [`planning_grid_from_mapped`] with the failures of `history` marked on it as the Adaptive
/// Error Corrector marks them (what they revealed stays on every later grid of the episode).
fn planning_grid_with_failures(
    grids: &[Grid],
    history: &[FailureEvent],
    settings: &PlannerSettings,
) -> Result<Option<PlanningGrid>, CoreError> {
    let mut grid = planning_grid_from_mapped(grids)?;
    if let Some(g) = grid.as_mut() {
        mark_failures(g, history, settings);
    }
    Ok(grid)
}

#[async_trait]
impl Planner for MappedPlanner {
    async fn plan(&self, mut request: PlanRequest) -> Result<PlanOutcome, CoreError> {
        if request.grid.is_none() {
            request.grid = self
                .episode_grid(&request.episode_id, &[], &request.settings)
                .await?;
        }
        self.planner.plan(request).await
    }

    async fn correct(&self, mut request: CorrectRequest) -> Result<CorrectResponse, CoreError> {
        if request.grid.is_none() {
            request.grid = self
                .episode_grid(&request.episode_id, &request.history, &request.settings)
                .await?;
        }
        self.planner.correct(request).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;
    use tpmddn_core::perception::{Grid, GridCells, IntegrateReport, MappingSettings};
    use tpmddn_core::planning::{NoPathReason, PlanTarget};
    use tpmddn_core::{AgentPose, Frame};

    /// A mapper test double serving fixed grids for episode `e1` and none for others.
    struct FixedMapper {
        grids: Vec<Grid>,
        asked: Mutex<Vec<String>>,
    }

    #[async_trait]
    impl Mapper for FixedMapper {
        async fn integrate(
            &self,
            _: &str,
            _: u32,
            _: &[Frame],
            _: &MappingSettings,
        ) -> Result<IntegrateReport, CoreError> {
            Err(CoreError::invalid_argument("not used"))
        }
        async fn objects(
            &self,
            _: &str,
            _: &[String],
        ) -> Result<Vec<tpmddn_core::memory::ObjectMemoryEntry>, CoreError> {
            Ok(Vec::new())
        }
        async fn grids(&self, episode: &str, _: &[GridLayer]) -> Result<Vec<Grid>, CoreError> {
            if let Ok(mut a) = self.asked.lock() {
                a.push(episode.to_string());
            }
            Ok(if episode == "e1" {
                self.grids.clone()
            } else {
                Vec::new()
            })
        }
        async fn reset(&self, _: &str) -> Result<u32, CoreError> {
            Ok(0)
        }
    }

    /// A 4 m × 4 m room at 0.1 m cells, all seen floor, with a wall row at z = 2 leaving a gap.
    fn room() -> Vec<Grid> {
        let (cols, rows) = (40u32, 40u32);
        let mut nav = vec![1u8; (cols * rows) as usize];
        let mut obs = vec![0u8; (cols * rows) as usize];
        for c in 0..cols {
            if !(18..26).contains(&c) {
                obs[(20 * cols + c) as usize] = 1;
                nav[(20 * cols + c) as usize] = 0;
            }
        }
        let layer = |layer, cells| Grid {
            layer,
            cols,
            rows,
            cell_m: 0.1,
            origin_xz: [0.0, 0.0],
            cells: GridCells::U8(cells),
        };
        vec![
            layer(GridLayer::Navigable, nav),
            layer(GridLayer::Obstacle, obs),
        ]
    }

    fn request(episode: &str, grid: Option<PlanningGrid>) -> PlanRequest {
        PlanRequest {
            episode_id: episode.into(),
            start: AgentPose::new(1.0, 0.5, 0.0),
            target: PlanTarget::point([1.0, 3.5], "Sofa"),
            settings: PlannerSettings::default(),
            grid,
            include_affordance: false,
        }
    }

    #[tokio::test]
    async fn a_request_without_a_grid_plans_on_the_mapped_grid() {
        let mapper = Arc::new(FixedMapper {
            grids: room(),
            asked: Mutex::new(Vec::new()),
        });
        let planner = MappedPlanner::new(mapper.clone());
        let inline = planning_grid_from_mapped(&room()).ok().flatten();
        let from_bank = planner.plan(request("e1", None)).await.expect("plans");
        let direct = AffordancePlanner
            .plan(request("e1", inline))
            .await
            .expect("plans");
        assert!(matches!(from_bank, PlanOutcome::Plan(_)));
        assert_eq!(from_bank, direct);
        // Nothing mapped for another episode: no map, said so.
        match planner.plan(request("e2", None)).await.expect("answers") {
            PlanOutcome::NoPath(n) => assert_eq!(n.reason, NoPathReason::NoMap),
            other => panic!("expected no map, got {other:?}"),
        }
        assert_eq!(
            mapper.asked.lock().map(|a| a.clone()).unwrap_or_default(),
            vec!["e1".to_string(), "e2".to_string()]
        );
    }
}
