//! Motion planning over gRPC: [`PlannerGrpc`] and [`PolicyGrpc`] serve any [`Planner`] and
//! [`Policy`] port as `tpmddn.v1.Planner` and `tpmddn.v1.Policy`; [`PlannerClient`] and
//! [`PolicyClient`] implement the same ports against a remote server; and the conversions
//! between the planning domain types and the wire.
//!
//! Grids travel inline: a request's `grids` carry a `GRID_LAYER_NAVIGABLE` layer (required when
//! any grid is given) and optionally a `GRID_LAYER_OBSTACLE` layer of the same shape (U8 cells;
//! obstacle wins over navigable; other layers are ignored). A request without grids asks the
//! service to read the episode's grids from the memory bank; a planner without one answers
//! `NO_PATH_REASON_NO_MAP`. Serving the memory bank's grids comes with the memory bank.

use std::sync::Arc;

use async_trait::async_trait;
use tonic::service::Routes;
use tonic::transport::Channel;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::planning::{
    ActRequest, ActResponse, AffordanceGrid, CorrectOutcome, CorrectRequest, CorrectResponse,
    Correction, FailureEvent, GridCell, GridGeometry, LoopDetected, NoPath, NoPathReason, Plan,
    PlanOutcome, PlanRequest, PlanTarget, Planner, PlannerSettings, PlanningGrid, Policy,
};
use tpmddn_core::{AgentPose, CoreError, ErrorKind};
use tracing::Instrument;

use crate::MAX_MESSAGE_BYTES;
use crate::bounds;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::convert::{
    action_from_wire, action_to_wire, f32_from_le_bytes, f32_to_le_bytes, feedback_from_wire,
    feedback_to_wire, frame_from_wire,
};
use crate::server::{ServeError, grpc_router};
use crate::status::{error_from_status, server_status};
use crate::v1 as pb;
use crate::v1::planner_server::PlannerServer;
use crate::v1::policy_server::PolicyServer;

/// Fully-qualified gRPC name of the planner service (`tpmddn.v1.Planner`).
pub const PLANNER_SERVICE_NAME: &str = pb::planner_server::SERVICE_NAME;
/// Fully-qualified gRPC name of the fast policy service (`tpmddn.v1.Policy`).
pub const POLICY_SERVICE_NAME: &str = pb::policy_server::SERVICE_NAME;

fn invalid(field: &str, what: impl std::fmt::Display) -> CoreError {
    CoreError::invalid_argument(format!("{field}: {what}"))
}

fn required<T>(value: Option<T>, field: &str) -> Result<T, CoreError> {
    value.ok_or_else(|| invalid(field, "is required but missing"))
}

// ----------------------------------------------------------------------------------------------
// Settings, targets, grids.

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

// ----------------------------------------------------------------------------------------------
// Plans, no-path answers, corrections.

fn reason_to_wire(r: NoPathReason) -> pb::NoPathReason {
    match r {
        NoPathReason::NoMap => pb::NoPathReason::NoMap,
        NoPathReason::StartNotNavigable => pb::NoPathReason::StartNotNavigable,
        NoPathReason::TargetOutsideMap => pb::NoPathReason::TargetOutsideMap,
        NoPathReason::NoAffordance => pb::NoPathReason::NoAffordance,
        NoPathReason::Unreachable => pb::NoPathReason::Unreachable,
    }
}

fn reason_from_wire(value: i32, field: &str) -> Result<NoPathReason, CoreError> {
    match pb::NoPathReason::try_from(value) {
        Ok(pb::NoPathReason::NoMap) => Ok(NoPathReason::NoMap),
        Ok(pb::NoPathReason::StartNotNavigable) => Ok(NoPathReason::StartNotNavigable),
        Ok(pb::NoPathReason::TargetOutsideMap) => Ok(NoPathReason::TargetOutsideMap),
        Ok(pb::NoPathReason::NoAffordance) => Ok(NoPathReason::NoAffordance),
        Ok(pb::NoPathReason::Unreachable) => Ok(NoPathReason::Unreachable),
        Ok(pb::NoPathReason::Unspecified) | Err(_) => {
            Err(invalid(field, format!("{value} is not a no-path reason")))
        }
    }
}

/// A no-path answer on the wire.
pub fn no_path_to_wire(n: &NoPath) -> pb::NoPath {
    pb::NoPath {
        reason: reason_to_wire(n.reason) as i32,
        detail: n.detail.clone(),
    }
}

/// A no-path answer from the wire.
pub fn no_path_from_wire(n: pb::NoPath, field: &str) -> Result<NoPath, CoreError> {
    Ok(NoPath {
        reason: reason_from_wire(n.reason, &format!("{field}.reason"))?,
        detail: n.detail,
    })
}

/// A plan on the wire.
pub fn plan_to_wire(p: &Plan) -> pb::Plan {
    pb::Plan {
        path: p.path.iter().map(|q| (*q).into()).collect(),
        waypoints: p.waypoints.iter().map(|q| (*q).into()).collect(),
        actions: p.actions.iter().map(|a| action_to_wire(*a)).collect(),
        waypoint_action_ends: p.waypoint_action_ends.clone(),
        path_length_m: p.path_length_m,
        goal: Some(p.goal.into()),
        affordance: p.affordance.as_ref().map(affordance_to_wire),
    }
}

/// A plan from the wire (actions valid, one action end per waypoint, the goal present).
pub fn plan_from_wire(p: pb::Plan, field: &str) -> Result<Plan, CoreError> {
    let actions = p
        .actions
        .iter()
        .enumerate()
        .map(|(i, a)| action_from_wire(*a, &format!("{field}.actions[{i}]")))
        .collect::<Result<Vec<_>, _>>()?;
    if p.waypoint_action_ends.len() != p.waypoints.len() {
        return Err(invalid(
            field,
            "needs one waypoint_action_ends entry per waypoint",
        ));
    }
    let affordance = p
        .affordance
        .as_ref()
        .map(|g| affordance_from_wire(g, &format!("{field}.affordance")))
        .transpose()?;
    Ok(Plan {
        path: p.path.into_iter().map(Into::into).collect(),
        waypoints: p.waypoints.into_iter().map(Into::into).collect(),
        actions,
        waypoint_action_ends: p.waypoint_action_ends,
        path_length_m: p.path_length_m,
        goal: required(p.goal, &format!("{field}.goal"))?.into(),
        affordance,
    })
}

/// A plan outcome on the wire.
pub fn plan_outcome_to_wire(o: &PlanOutcome) -> pb::PlanResponse {
    use pb::plan_response::Outcome;
    pb::PlanResponse {
        outcome: Some(match o {
            PlanOutcome::Plan(p) => Outcome::Plan(plan_to_wire(p)),
            PlanOutcome::NoPath(n) => Outcome::NoPath(no_path_to_wire(n)),
        }),
    }
}

/// A plan outcome from the wire.
pub fn plan_outcome_from_wire(r: pb::PlanResponse) -> Result<PlanOutcome, CoreError> {
    use pb::plan_response::Outcome;
    match required(r.outcome, "outcome")? {
        Outcome::Plan(p) => Ok(PlanOutcome::Plan(plan_from_wire(p, "plan")?)),
        Outcome::NoPath(n) => Ok(PlanOutcome::NoPath(no_path_from_wire(n, "no_path")?)),
    }
}

fn correction_to_wire(c: Correction) -> pb::Correction {
    match c {
        Correction::BlockCorrect => pb::Correction::BlockCorrect,
        Correction::BeyondCorrect => pb::Correction::BeyondCorrect,
        Correction::Disabled => pb::Correction::Disabled,
    }
}

/// A corrector's answer on the wire.
pub fn correct_response_to_wire(r: &CorrectResponse) -> pb::CorrectResponse {
    use pb::correct_response::Outcome;
    pb::CorrectResponse {
        correction: correction_to_wire(r.correction) as i32,
        outcome: r.outcome.as_ref().map(|o| match o {
            CorrectOutcome::Plan(p) => Outcome::Plan(plan_to_wire(p)),
            CorrectOutcome::Loop(l) => Outcome::Loop(pb::LoopDetected {
                position: Some(l.position.into()),
                repeats: l.repeats,
                detail: l.detail.clone(),
            }),
            CorrectOutcome::NoPath(n) => Outcome::NoPath(no_path_to_wire(n)),
        }),
    }
}

/// A corrector's answer from the wire.
pub fn correct_response_from_wire(r: pb::CorrectResponse) -> Result<CorrectResponse, CoreError> {
    use pb::correct_response::Outcome;
    let correction = match pb::Correction::try_from(r.correction) {
        Ok(pb::Correction::BlockCorrect) => Correction::BlockCorrect,
        Ok(pb::Correction::BeyondCorrect) => Correction::BeyondCorrect,
        Ok(pb::Correction::Disabled) => Correction::Disabled,
        _ => {
            return Err(invalid(
                "correction",
                format!("{} is not a correction", r.correction),
            ));
        }
    };
    let outcome = r
        .outcome
        .map(|o| -> Result<CorrectOutcome, CoreError> {
            Ok(match o {
                Outcome::Plan(p) => CorrectOutcome::Plan(plan_from_wire(p, "plan")?),
                Outcome::Loop(l) => CorrectOutcome::Loop(LoopDetected {
                    position: required(l.position, "loop.position")?.into(),
                    repeats: l.repeats,
                    detail: l.detail,
                }),
                Outcome::NoPath(n) => CorrectOutcome::NoPath(no_path_from_wire(n, "no_path")?),
            })
        })
        .transpose()?;
    Ok(CorrectResponse {
        correction,
        outcome,
    })
}

fn pose_from_wire(p: Option<pb::AgentPose>, field: &str) -> Result<AgentPose, CoreError> {
    let pose = AgentPose::from(required(p, field)?);
    if !pose.is_finite() {
        return Err(invalid(field, "has a non-finite field"));
    }
    Ok(pose)
}

/// A plan request from the wire.
pub fn plan_request_from_wire(r: pb::PlanRequest) -> Result<PlanRequest, CoreError> {
    Ok(PlanRequest {
        start: pose_from_wire(r.start, "start")?,
        target: target_from_wire(r.target, "target")?,
        settings: settings_from_wire(r.settings, "settings")?,
        grid: grid_from_wire(&r.grids, "grids")?,
        include_affordance: r.include_affordance,
        episode_id: r.episode_id,
    })
}

/// A plan request on the wire.
pub fn plan_request_to_wire(r: &PlanRequest) -> pb::PlanRequest {
    pb::PlanRequest {
        episode_id: r.episode_id.clone(),
        start: Some(r.start.into()),
        target: Some(target_to_wire(&r.target)),
        settings: Some(settings_to_wire(&r.settings)),
        grids: r.grid.as_ref().map(grid_to_wire).unwrap_or_default(),
        include_affordance: r.include_affordance,
    }
}

/// A correct request from the wire.
pub fn correct_request_from_wire(r: pb::CorrectRequest) -> Result<CorrectRequest, CoreError> {
    let history = r
        .history
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let f = format!("history[{i}]");
            Ok(FailureEvent {
                pose: pose_from_wire(e.pose, &format!("{f}.pose"))?,
                action: action_from_wire(e.action, &format!("{f}.action"))?,
                feedback: feedback_from_wire(e.feedback, &format!("{f}.feedback"))?,
                step: e.step,
            })
        })
        .collect::<Result<Vec<_>, CoreError>>()?;
    Ok(CorrectRequest {
        pose: pose_from_wire(r.pose, "pose")?,
        failed_action: action_from_wire(r.failed_action, "failed_action")?,
        feedback: feedback_from_wire(r.feedback, "feedback")?,
        target: target_from_wire(r.target, "target")?,
        settings: settings_from_wire(r.settings, "settings")?,
        history,
        grid: grid_from_wire(&r.grids, "grids")?,
        episode_id: r.episode_id,
    })
}

/// A correct request on the wire.
pub fn correct_request_to_wire(r: &CorrectRequest) -> pb::CorrectRequest {
    pb::CorrectRequest {
        episode_id: r.episode_id.clone(),
        pose: Some(r.pose.into()),
        failed_action: action_to_wire(r.failed_action),
        feedback: feedback_to_wire(r.feedback),
        target: Some(target_to_wire(&r.target)),
        settings: Some(settings_to_wire(&r.settings)),
        history: r
            .history
            .iter()
            .map(|e| pb::FailureEvent {
                pose: Some(e.pose.into()),
                action: action_to_wire(e.action),
                feedback: feedback_to_wire(e.feedback),
                step: e.step,
            })
            .collect(),
        grids: r.grid.as_ref().map(grid_to_wire).unwrap_or_default(),
    }
}

/// An act request from the wire: the frame is required; the candidate types are the request's,
/// or the subtask's when the request lists none.
pub fn act_request_from_wire(r: pb::ActRequest) -> Result<ActRequest, CoreError> {
    let frame = frame_from_wire(required(r.frame, "frame")?, "frame")?;
    let (subtask_text, subtask_types) = r
        .subtask
        .map(|s| (s.text, s.candidate_types))
        .unwrap_or_default();
    let candidate_types = if r.candidate_types.is_empty() {
        subtask_types
    } else {
        r.candidate_types
    };
    Ok(ActRequest {
        episode_id: r.episode_id,
        frame,
        subtask_text,
        candidate_types,
        step: r.step,
        policy: r.policy,
        seed: r.seed,
        success_distance_m: r.success_distance_m,
    })
}

/// An act request on the wire (the subtask carries the text and the candidate types).
pub fn act_request_to_wire(r: &ActRequest) -> pb::ActRequest {
    pb::ActRequest {
        episode_id: r.episode_id.clone(),
        frame: Some(pb::Frame::from(&r.frame)),
        subtask: Some(pb::Subtask {
            text: r.subtask_text.clone(),
            candidate_types: r.candidate_types.clone(),
            ..Default::default()
        }),
        candidate_types: r.candidate_types.clone(),
        step: r.step,
        policy: r.policy.clone(),
        seed: r.seed,
        success_distance_m: r.success_distance_m,
    }
}

// ----------------------------------------------------------------------------------------------
// Servers.

/// The gRPC server adapter of a [`Planner`] (`tpmddn.v1.Planner`): each handler converts the
/// request, calls the port and converts the answer, inside a `tracing` span carrying the
/// episode id.
#[derive(Debug)]
pub struct PlannerGrpc<P: ?Sized> {
    inner: Arc<P>,
}

impl<P: ?Sized> Clone for PlannerGrpc<P> {
    fn clone(&self) -> Self {
        PlannerGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<P: ?Sized> PlannerGrpc<P> {
    /// An adapter serving `planner`.
    pub fn new(planner: Arc<P>) -> Self {
        PlannerGrpc { inner: planner }
    }
}

/// The gRPC server adapter of a [`Policy`] (`tpmddn.v1.Policy`).
#[derive(Debug)]
pub struct PolicyGrpc<Q: ?Sized> {
    inner: Arc<Q>,
}

impl<Q: ?Sized> Clone for PolicyGrpc<Q> {
    fn clone(&self) -> Self {
        PolicyGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<Q: ?Sized> PolicyGrpc<Q> {
    /// An adapter serving `policy`.
    pub fn new(policy: Arc<Q>) -> Self {
        PolicyGrpc { inner: policy }
    }
}

/// The tonic service of `planner`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn planner_service<P>(planner: Arc<P>) -> PlannerServer<PlannerGrpc<P>>
where
    P: Planner + ?Sized + 'static,
{
    PlannerServer::new(PlannerGrpc::new(planner))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// The tonic service of `policy`, with [`MAX_MESSAGE_BYTES`] limits.
pub fn policy_service<Q>(policy: Arc<Q>) -> PolicyServer<PolicyGrpc<Q>>
where
    Q: Policy + ?Sized + 'static,
{
    PolicyServer::new(PolicyGrpc::new(policy))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `planner` as `tpmddn.v1.Planner` and `policy` as `tpmddn.v1.Policy`, with
/// gRPC health (both SERVING) and reflection.
pub async fn planner_router<P, Q>(
    planner: Arc<P>,
    policy: Arc<Q>,
) -> Result<(Router, HealthReporter), ServeError>
where
    P: Planner + ?Sized + 'static,
    Q: Policy + ?Sized + 'static,
{
    let routes = Routes::new(planner_service(planner)).add_service(policy_service(policy));
    grpc_router(routes, &[PLANNER_SERVICE_NAME, POLICY_SERVICE_NAME]).await
}

fn span(service: &'static str, rpc: &'static str, episode_id: &str) -> tracing::Span {
    tracing::info_span!("grpc", service, rpc, episode_id)
}

#[async_trait]
impl<P> pb::planner_server::Planner for PlannerGrpc<P>
where
    P: Planner + ?Sized + 'static,
{
    async fn plan(
        &self,
        request: Request<pb::PlanRequest>,
    ) -> Result<Response<pb::PlanResponse>, Status> {
        let request = request.into_inner();
        let span = span(PLANNER_SERVICE_NAME, "Plan", &request.episode_id);
        async move {
            bounds::check_plan(&request).map_err(|e| server_status(&e))?;
            let request = plan_request_from_wire(request).map_err(|e| server_status(&e))?;
            let outcome = self
                .inner
                .plan(request)
                .await
                .map_err(|e| server_status(&e))?;
            Ok(Response::new(plan_outcome_to_wire(&outcome)))
        }
        .instrument(span)
        .await
    }

    async fn correct(
        &self,
        request: Request<pb::CorrectRequest>,
    ) -> Result<Response<pb::CorrectResponse>, Status> {
        let request = request.into_inner();
        let span = span(PLANNER_SERVICE_NAME, "Correct", &request.episode_id);
        async move {
            bounds::check_correct(&request).map_err(|e| server_status(&e))?;
            let request = correct_request_from_wire(request).map_err(|e| server_status(&e))?;
            let response = self
                .inner
                .correct(request)
                .await
                .map_err(|e| server_status(&e))?;
            Ok(Response::new(correct_response_to_wire(&response)))
        }
        .instrument(span)
        .await
    }
}

#[async_trait]
impl<Q> pb::policy_server::Policy for PolicyGrpc<Q>
where
    Q: Policy + ?Sized + 'static,
{
    async fn act(
        &self,
        request: Request<pb::ActRequest>,
    ) -> Result<Response<pb::ActResponse>, Status> {
        let request = request.into_inner();
        let span = span(POLICY_SERVICE_NAME, "Act", &request.episode_id);
        async move {
            bounds::check_act(&request).map_err(|e| server_status(&e))?;
            let request = act_request_from_wire(request).map_err(|e| server_status(&e))?;
            let response = self
                .inner
                .act(request)
                .await
                .map_err(|e| server_status(&e))?;
            Ok(Response::new(pb::ActResponse {
                action: action_to_wire(response.action),
                probabilities: response.probabilities,
                policy: response.policy,
            }))
        }
        .instrument(span)
        .await
    }
}

// ----------------------------------------------------------------------------------------------
// Clients.

fn bad_response(rpc: &str, error: CoreError) -> CoreError {
    CoreError::new(
        ErrorKind::Internal,
        format!("malformed {rpc} response: {}", error.message),
    )
}

/// A remote planner: implements the [`Planner`] port over a `tpmddn.v1.Planner` server. Clones
/// share the connection; server errors arrive with their kind and message.
#[derive(Debug, Clone)]
pub struct PlannerClient {
    inner: pb::planner_client::PlannerClient<Channel>,
    calls: CallPolicy,
}

impl PlannerClient {
    /// Connects to `endpoint` (`http://host:port` or `host:port`); a malformed endpoint is
    /// `InvalidArgument`, an unreachable server `Unavailable`.
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to planner at {endpoint}: {e}"))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client over an existing channel.
    pub fn from_channel(channel: Channel) -> Self {
        PlannerClient {
            inner: pb::planner_client::PlannerClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            calls: CallPolicy::default(),
        }
    }
}

#[async_trait]
impl Planner for PlannerClient {
    async fn plan(&self, request: PlanRequest) -> Result<PlanOutcome, CoreError> {
        let response = self
            .calls
            .unary(
                "Planner/Plan",
                Safety::Idempotent,
                &self.inner,
                plan_request_to_wire(&request),
                |mut c, r| async move { c.plan(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        plan_outcome_from_wire(response.into_inner()).map_err(|e| bad_response("Planner/Plan", e))
    }

    async fn correct(&self, request: CorrectRequest) -> Result<CorrectResponse, CoreError> {
        let response = self
            .calls
            .unary(
                "Planner/Correct",
                Safety::Idempotent,
                &self.inner,
                correct_request_to_wire(&request),
                |mut c, r| async move { c.correct(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        correct_response_from_wire(response.into_inner())
            .map_err(|e| bad_response("Planner/Correct", e))
    }
}

/// A remote fast policy: implements the [`Policy`] port over a `tpmddn.v1.Policy` server.
#[derive(Debug, Clone)]
pub struct PolicyClient {
    inner: pb::policy_client::PolicyClient<Channel>,
    calls: CallPolicy,
}

impl PolicyClient {
    /// Connects to `endpoint` (`http://host:port` or `host:port`).
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to policy at {endpoint}: {e}"))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client over an existing channel.
    pub fn from_channel(channel: Channel) -> Self {
        PolicyClient {
            inner: pb::policy_client::PolicyClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            calls: CallPolicy::default(),
        }
    }
}

#[async_trait]
impl Policy for PolicyClient {
    async fn act(&self, request: ActRequest) -> Result<ActResponse, CoreError> {
        let response = self
            .calls
            .unary(
                "Policy/Act",
                Safety::Idempotent,
                &self.inner,
                act_request_to_wire(&request),
                |mut c, r| async move { c.act(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?
            .into_inner();
        Ok(ActResponse {
            action: action_from_wire(response.action, "action")
                .map_err(|e| bad_response("Policy/Act", e))?,
            probabilities: response.probabilities,
            policy: response.policy,
        })
    }
}
