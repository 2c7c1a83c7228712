//! Settings, targets and grids: planner settings and plan targets both ways, the inline
//! navigable and obstacle layers of a request, and the affordance grid.

use tpmddn_core::CoreError;
use tpmddn_core::planning::{
    AffordanceGrid, GridCell, GridGeometry, PlanTarget, PlannerSettings, PlanningGrid,
};

use super::{invalid, required};
use crate::convert::{f32_from_le_bytes, f32_to_le_bytes};
use crate::v1 as pb;

/// Planner settings from the wire: every unset field takes its default
/// ([`PlannerSettings::default`]); the result is validated.
pub fn settings_from_wire(
    settings: Option<pb::PlannerSettings>,
    field: &str,
) -> Result<PlannerSettings, CoreError> {
    let d = PlannerSettings::default();
    let Some(s) = settings else {
        return Ok(d);
    };
    let out = PlannerSettings {
        tau_obs_m: s.tau_obs_m.unwrap_or(d.tau_obs_m),
        n_waypoint: s.n_waypoint.unwrap_or(d.n_waypoint),
        n_block: s.n_block.unwrap_or(d.n_block),
        block_segment_waypoints: s
            .block_segment_waypoints
            .unwrap_or(d.block_segment_waypoints),
        block_correct: s.block_correct.unwrap_or(d.block_correct),
        beyond_correct: s.beyond_correct.unwrap_or(d.beyond_correct),
        move_step_m: s.move_step_m.unwrap_or(d.move_step_m),
        rotate_step_deg: s.rotate_step_deg.unwrap_or(d.rotate_step_deg),
        agent_radius_m: s.agent_radius_m.unwrap_or(d.agent_radius_m),
        loop_radius_m: s.loop_radius_m.unwrap_or(d.loop_radius_m),
        loop_repeats: s.loop_repeats.unwrap_or(d.loop_repeats),
        goal_radius_m: s.goal_radius_m.unwrap_or(d.goal_radius_m),
        ..d
    };
    out.validate().map_err(|e| invalid(field, e.message))?;
    Ok(out)
}

/// Planner settings on the wire, every field set. The fields that are not on the wire
/// (`affordance_weight`, `max_expansions`) are dropped: the service uses its defaults.
pub fn settings_to_wire(s: &PlannerSettings) -> pb::PlannerSettings {
    pb::PlannerSettings {
        tau_obs_m: Some(s.tau_obs_m),
        n_waypoint: Some(s.n_waypoint),
        n_block: Some(s.n_block),
        block_segment_waypoints: Some(s.block_segment_waypoints),
        block_correct: Some(s.block_correct),
        beyond_correct: Some(s.beyond_correct),
        move_step_m: Some(s.move_step_m),
        rotate_step_deg: Some(s.rotate_step_deg),
        agent_radius_m: Some(s.agent_radius_m),
        loop_radius_m: Some(s.loop_radius_m),
        loop_repeats: Some(s.loop_repeats),
        goal_radius_m: Some(s.goal_radius_m),
    }
}

/// A plan target from the wire (`position` required, finite; a box, when given, not inverted).
pub fn target_from_wire(
    target: Option<pb::PlanTarget>,
    field: &str,
) -> Result<PlanTarget, CoreError> {
    let t = required(target, field)?;
    let position = required(t.position, &format!("{field}.position"))?;
    let out = PlanTarget {
        position: position.into(),
        object_bbox: t.object_bbox.map(Into::into),
        object_class: t.object_class,
    };
    out.validate().map_err(|e| invalid(field, e.message))?;
    Ok(out)
}

/// A plan target on the wire.
pub fn target_to_wire(t: &PlanTarget) -> pb::PlanTarget {
    pb::PlanTarget {
        position: Some(t.position.into()),
        object_bbox: t.object_bbox.map(Into::into),
        object_class: t.object_class.clone(),
    }
}

fn geometry_of(g: &pb::Grid, field: &str) -> Result<GridGeometry, CoreError> {
    let geometry = GridGeometry {
        origin_xz: [g.origin_x, g.origin_z],
        cell_m: g.cell_m,
        cols: g.cols as usize,
        rows: g.rows as usize,
    };
    geometry
        .validate()
        .map_err(|e| CoreError::new(e.kind, format!("{field}: {}", e.message)))?;
    Ok(geometry)
}

fn u8_layer(g: &pb::Grid, geometry: &GridGeometry, field: &str) -> Result<(), CoreError> {
    if g.cell_type != pb::GridCellType::U8 as i32 {
        return Err(invalid(
            field,
            "navigable and obstacle grids must have GRID_CELL_TYPE_U8 cells",
        ));
    }
    if g.data.len() != geometry.len() {
        return Err(invalid(
            field,
            format!(
                "data has {} bytes but {} x {} U8 cells need {}",
                g.data.len(),
                g.cols,
                g.rows,
                geometry.len()
            ),
        ));
    }
    Ok(())
}

/// The planning grid of a request's `grids`: `None` when none is given; else the navigable
/// layer (required) with the obstacle layer (optional, same shape) over it.
pub fn grid_from_wire(grids: &[pb::Grid], field: &str) -> Result<Option<PlanningGrid>, CoreError> {
    if grids.is_empty() {
        return Ok(None);
    }
    let find = |layer: pb::GridLayer| {
        let mut found = grids
            .iter()
            .enumerate()
            .filter(move |(_, g)| g.layer == layer as i32);
        let first = found.next();
        (first, found.next().is_some())
    };
    for (i, g) in grids.iter().enumerate() {
        if g.layer == pb::GridLayer::Unspecified as i32 || pb::GridLayer::try_from(g.layer).is_err()
        {
            return Err(invalid(
                &format!("{field}[{i}].layer"),
                "is not a valid grid layer",
            ));
        }
    }
    let (navigable, twice) = find(pb::GridLayer::Navigable);
    if twice {
        return Err(invalid(
            field,
            "has more than one GRID_LAYER_NAVIGABLE grid",
        ));
    }
    let Some((ni, nav)) = navigable else {
        return Err(invalid(field, "has no GRID_LAYER_NAVIGABLE grid"));
    };
    let nfield = format!("{field}[{ni}]");
    let geometry = geometry_of(nav, &nfield)?;
    u8_layer(nav, &geometry, &nfield)?;
    let mut cells: Vec<GridCell> = nav
        .data
        .iter()
        .map(|v| {
            if *v != 0 {
                GridCell::Navigable
            } else {
                GridCell::Unknown
            }
        })
        .collect();
    let (obstacle, twice) = find(pb::GridLayer::Obstacle);
    if twice {
        return Err(invalid(field, "has more than one GRID_LAYER_OBSTACLE grid"));
    }
    if let Some((oi, obs)) = obstacle {
        let ofield = format!("{field}[{oi}]");
        let og = geometry_of(obs, &ofield)?;
        if og != geometry {
            return Err(invalid(
                &ofield,
                "must have the navigable grid's shape, cell size and origin",
            ));
        }
        u8_layer(obs, &geometry, &ofield)?;
        for (c, v) in cells.iter_mut().zip(&obs.data) {
            if *v != 0 {
                *c = GridCell::Obstacle;
            }
        }
    }
    PlanningGrid::new(geometry, cells).map(Some)
}

fn wire_grid(
    geometry: &GridGeometry,
    layer: pb::GridLayer,
    cell_type: pb::GridCellType,
    data: Vec<u8>,
) -> pb::Grid {
    pb::Grid {
        layer: layer as i32,
        cell_type: cell_type as i32,
        cols: geometry.cols as u32,
        rows: geometry.rows as u32,
        cell_m: geometry.cell_m,
        origin_x: geometry.origin_xz[0],
        origin_z: geometry.origin_xz[1],
        data,
    }
}

/// A planning grid on the wire: its navigable and obstacle layers (U8).
pub fn grid_to_wire(grid: &PlanningGrid) -> Vec<pb::Grid> {
    let layer = |want: GridCell| grid.cells.iter().map(|c| u8::from(*c == want)).collect();
    vec![
        wire_grid(
            &grid.geometry,
            pb::GridLayer::Navigable,
            pb::GridCellType::U8,
            layer(GridCell::Navigable),
        ),
        wire_grid(
            &grid.geometry,
            pb::GridLayer::Obstacle,
            pb::GridCellType::U8,
            layer(GridCell::Obstacle),
        ),
    ]
}

/// An affordance map on the wire (`GRID_LAYER_AFFORDANCE`, F32 cells).
pub fn affordance_to_wire(a: &AffordanceGrid) -> pb::Grid {
    wire_grid(
        &a.geometry,
        pb::GridLayer::Affordance,
        pb::GridCellType::F32,
        f32_to_le_bytes(&a.values),
    )
}

/// An affordance map from the wire.
pub fn affordance_from_wire(g: &pb::Grid, field: &str) -> Result<AffordanceGrid, CoreError> {
    let geometry = geometry_of(g, field)?;
    if g.layer != pb::GridLayer::Affordance as i32 || g.cell_type != pb::GridCellType::F32 as i32 {
        return Err(invalid(
            field,
            "must be a GRID_LAYER_AFFORDANCE grid of F32 cells",
        ));
    }
    if g.data.len() != geometry.len() * 4 {
        return Err(invalid(
            field,
            format!(
                "data has {} bytes, {} F32 cells need {}",
                g.data.len(),
                geometry.len(),
                geometry.len() * 4
            ),
        ));
    }
    let values = f32_from_le_bytes(&g.data);
    Ok(AffordanceGrid { geometry, values })
}
