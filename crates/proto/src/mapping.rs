//! MASMap over gRPC: [`MappingGrpc`] serves any [`Mapper`] port as `tpmddn.v1.Mapping`, and
//! [`MappingClient`] implements the port against a remote server. The conversions between the
//! mapping messages and the domain live here too.
//!
//! The mapper's state lives in the memory bank keyed by episode id, so several servers over one
//! database serve the same episodes.
//!
//! Long by design: its code (conversions, server and client of one service) is under 600 lines;
//! the unit test of the client's frame relay makes up the rest.

use std::future::Future;
use std::sync::Arc;

use async_trait::async_trait;
use tokio::net::TcpListener;
use tonic::service::Routes;
use tonic::transport::Channel;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::memory::ObjectMemoryEntry;
use tpmddn_core::perception::{
    Grid, GridCells, GridLayer, IntegrateReport, Mapper, MappingSettings,
};
use tpmddn_core::{CoreError, ErrorKind, Frame, Panorama};
use tracing::Instrument;

use crate::MAX_MESSAGE_BYTES;
use crate::bounds;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::convert::{
    f32_from_le_bytes, f32_to_le_bytes, frames_from_wire, u32_from_le_bytes, u32_to_le_bytes,
};
use crate::server::{ServeError, grpc_router, serve_router};
use crate::status::{error_from_status, server_status};
use crate::v1 as pb;
use crate::v1::mapping_server::MappingServer;

/// Fully-qualified gRPC name of the mapping service (`tpmddn.v1.Mapping`).
pub const MAPPING_SERVICE_NAME: &str = pb::mapping_server::SERVICE_NAME;

// ---------------------------------------------------------------------------------------------
// Conversions.

/// The domain settings of wire settings: every unset field takes its documented default
/// (an empty `ignored_classes` means the default list).
pub fn settings_from_wire(s: Option<pb::MappingSettings>) -> MappingSettings {
    let d = MappingSettings::default();
    let Some(s) = s else {
        return d;
    };
    MappingSettings {
        segmenter: s.segmenter,
        min_score: s.min_score.unwrap_or(d.min_score),
        new_object_os: s.new_object_os.unwrap_or(d.new_object_os),
        merge_os: s.merge_os.unwrap_or(d.merge_os),
        merge_ros: s.merge_ros.unwrap_or(d.merge_ros),
        overlap_distance_m: s.overlap_distance_m.unwrap_or(d.overlap_distance_m),
        match_iou: s.match_iou.unwrap_or(d.match_iou),
        grid_cell_m: s.grid_cell_m.unwrap_or(d.grid_cell_m),
        floor_max_height_m: s.floor_max_height_m.unwrap_or(d.floor_max_height_m),
        obstacle_max_height_m: s.obstacle_max_height_m.unwrap_or(d.obstacle_max_height_m),
        obstacle_dilation_m: s.obstacle_dilation_m.unwrap_or(d.obstacle_dilation_m),
        ignored_classes: if s.ignored_classes.is_empty() {
            d.ignored_classes
        } else {
            s.ignored_classes
        },
    }
}

/// The wire settings of domain settings (every field set).
pub fn settings_to_wire(s: &MappingSettings) -> pb::MappingSettings {
    pb::MappingSettings {
        segmenter: s.segmenter.clone(),
        min_score: Some(s.min_score),
        new_object_os: Some(s.new_object_os),
        merge_os: Some(s.merge_os),
        merge_ros: Some(s.merge_ros),
        overlap_distance_m: Some(s.overlap_distance_m),
        match_iou: Some(s.match_iou),
        grid_cell_m: Some(s.grid_cell_m),
        floor_max_height_m: Some(s.floor_max_height_m),
        obstacle_max_height_m: Some(s.obstacle_max_height_m),
        obstacle_dilation_m: Some(s.obstacle_dilation_m),
        ignored_classes: s.ignored_classes.clone(),
    }
}

impl From<ObjectMemoryEntry> for pb::ObjectMemoryEntry {
    fn from(o: ObjectMemoryEntry) -> Self {
        pb::ObjectMemoryEntry {
            object_id: o.object_id,
            object_class: o.object_class,
            center: Some(o.center_xz.into()),
            bbox: Some(o.bbox_xz.into()),
            center_y: o.center_y,
            score: o.score,
            observations: o.observations,
            first_seen_step: o.first_seen_step,
            last_seen_step: o.last_seen_step,
        }
    }
}

/// The domain entry of a wire one; `field` names it in errors.
pub fn object_from_wire(
    o: pb::ObjectMemoryEntry,
    field: &str,
) -> Result<ObjectMemoryEntry, CoreError> {
    let center = o.center.ok_or_else(|| {
        CoreError::invalid_argument(format!("{field}.center: is required but missing"))
    })?;
    let bbox = o.bbox.ok_or_else(|| {
        CoreError::invalid_argument(format!("{field}.bbox: is required but missing"))
    })?;
    Ok(ObjectMemoryEntry {
        object_id: o.object_id,
        object_class: o.object_class,
        center_xz: center.into(),
        bbox_xz: bbox.into(),
        center_y: o.center_y,
        score: o.score,
        observations: o.observations,
        first_seen_step: o.first_seen_step,
        last_seen_step: o.last_seen_step,
    })
}

/// The wire number of a layer.
pub fn grid_layer_to_wire(layer: GridLayer) -> i32 {
    (match layer {
        GridLayer::Navigable => pb::GridLayer::Navigable,
        GridLayer::Obstacle => pb::GridLayer::Obstacle,
        GridLayer::Explored => pb::GridLayer::Explored,
        GridLayer::Semantic => pb::GridLayer::Semantic,
        GridLayer::Affordance => pb::GridLayer::Affordance,
    }) as i32
}

/// The layer of a wire number; unknown or unspecified values are `InvalidArgument`.
pub fn grid_layer_from_wire(value: i32, field: &str) -> Result<GridLayer, CoreError> {
    match pb::GridLayer::try_from(value) {
        Ok(pb::GridLayer::Navigable) => Ok(GridLayer::Navigable),
        Ok(pb::GridLayer::Obstacle) => Ok(GridLayer::Obstacle),
        Ok(pb::GridLayer::Explored) => Ok(GridLayer::Explored),
        Ok(pb::GridLayer::Semantic) => Ok(GridLayer::Semantic),
        Ok(pb::GridLayer::Affordance) => Ok(GridLayer::Affordance),
        _ => Err(CoreError::invalid_argument(format!(
            "{field}: {value} is not a grid layer"
        ))),
    }
}

impl From<Grid> for pb::Grid {
    fn from(g: Grid) -> Self {
        let (cell_type, data) = match &g.cells {
            GridCells::U8(v) => (pb::GridCellType::U8, v.clone()),
            GridCells::U32(v) => (pb::GridCellType::U32, u32_to_le_bytes(v)),
            GridCells::F32(v) => (pb::GridCellType::F32, f32_to_le_bytes(v)),
        };
        pb::Grid {
            layer: grid_layer_to_wire(g.layer),
            cell_type: cell_type as i32,
            cols: g.cols,
            rows: g.rows,
            cell_m: g.cell_m,
            origin_x: g.origin_xz[0],
            origin_z: g.origin_xz[1],
            data,
        }
    }
}

/// The domain grid of a wire one, its data length checked against shape and cell type.
pub fn grid_from_wire(g: pb::Grid, field: &str) -> Result<Grid, CoreError> {
    let layer = grid_layer_from_wire(g.layer, &format!("{field}.layer"))?;
    let n = g.cols as usize * g.rows as usize;
    let (size, cell_type) = match pb::GridCellType::try_from(g.cell_type) {
        Ok(pb::GridCellType::U8) => (1, pb::GridCellType::U8),
        Ok(pb::GridCellType::U32) => (4, pb::GridCellType::U32),
        Ok(pb::GridCellType::F32) => (4, pb::GridCellType::F32),
        _ => {
            return Err(CoreError::invalid_argument(format!(
                "{field}.cell_type: {} is not a cell type",
                g.cell_type
            )));
        }
    };
    if g.data.len() != n * size {
        return Err(CoreError::invalid_argument(format!(
            "{field}.data: {} bytes but {}x{} cells of {size} bytes need {}",
            g.data.len(),
            g.cols,
            g.rows,
            n * size
        )));
    }
    let cells = match cell_type {
        pb::GridCellType::U32 => GridCells::U32(u32_from_le_bytes(&g.data)),
        pb::GridCellType::F32 => GridCells::F32(f32_from_le_bytes(&g.data)),
        _ => GridCells::U8(g.data),
    };
    Ok(Grid {
        layer,
        cols: g.cols,
        rows: g.rows,
        cell_m: g.cell_m,
        origin_xz: [g.origin_x, g.origin_z],
        cells,
    })
}

impl From<IntegrateReport> for pb::IntegrateResponse {
    fn from(r: IntegrateReport) -> Self {
        pb::IntegrateResponse {
            detections: r.detections,
            objects_added: r.objects_added,
            objects_updated: r.objects_updated,
            objects_total: r.objects_total,
            changed: r.changed.into_iter().map(Into::into).collect(),
        }
    }
}

/// The domain report of a wire response.
pub fn report_from_wire(r: pb::IntegrateResponse) -> Result<IntegrateReport, CoreError> {
    Ok(IntegrateReport {
        detections: r.detections,
        objects_added: r.objects_added,
        objects_updated: r.objects_updated,
        objects_total: r.objects_total,
        changed: r
            .changed
            .into_iter()
            .enumerate()
            .map(|(i, o)| object_from_wire(o, &format!("changed[{i}]")))
            .collect::<Result<_, _>>()?,
    })
}

// ---------------------------------------------------------------------------------------------
// Server.

/// The gRPC server adapter of a [`Mapper`]: convert, call, convert, inside a `tracing` span
/// carrying the episode id.
#[derive(Debug)]
pub struct MappingGrpc<M: ?Sized> {
    inner: Arc<M>,
}

impl<M: ?Sized> Clone for MappingGrpc<M> {
    fn clone(&self) -> Self {
        MappingGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<M: ?Sized> MappingGrpc<M> {
    /// An adapter serving `mapper`.
    pub fn new(mapper: Arc<M>) -> Self {
        MappingGrpc { inner: mapper }
    }
}

/// The tonic service of `mapper` with [`MAX_MESSAGE_BYTES`] limits.
pub fn mapping_service<M>(mapper: Arc<M>) -> MappingServer<MappingGrpc<M>>
where
    M: Mapper + ?Sized + 'static,
{
    MappingServer::new(MappingGrpc::new(mapper))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `mapper` as `tpmddn.v1.Mapping`, with health (SERVING) and reflection.
pub async fn mapping_router<M>(mapper: Arc<M>) -> Result<(Router, HealthReporter), ServeError>
where
    M: Mapper + ?Sized + 'static,
{
    grpc_router(
        Routes::new(mapping_service(mapper)),
        &[MAPPING_SERVICE_NAME],
    )
    .await
}

/// Serves `mapper` (with health and reflection) on `listener` until `shutdown` completes.
pub async fn serve_mapping<M>(
    mapper: Arc<M>,
    listener: TcpListener,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError>
where
    M: Mapper + ?Sized + 'static,
{
    let (router, _health) = mapping_router(mapper).await?;
    serve_router(router, listener, shutdown).await
}

fn rpc_span(rpc: &'static str, episode_id: &str) -> tracing::Span {
    tracing::info_span!("grpc", service = "tpmddn.v1.Mapping", rpc, episode_id)
}

fn fail(error: CoreError) -> Status {
    server_status(&error)
}

#[async_trait]
impl<M> pb::mapping_server::Mapping for MappingGrpc<M>
where
    M: Mapper + ?Sized + 'static,
{
    async fn integrate(
        &self,
        request: Request<pb::IntegrateRequest>,
    ) -> Result<Response<pb::IntegrateResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("Integrate", &request.episode_id);
        async move {
            bounds::check_integrate(&request).map_err(fail)?;
            let frames = frames_from_wire(request.frames, "frames").map_err(fail)?;
            let settings = settings_from_wire(request.settings);
            let report = self
                .inner
                .integrate(&request.episode_id, request.step, &frames, &settings)
                .await
                .map_err(fail)?;
            Ok(Response::new(report.into()))
        }
        .instrument(span)
        .await
    }

    async fn list_objects(
        &self,
        request: Request<pb::ListObjectsRequest>,
    ) -> Result<Response<pb::ListObjectsResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("ListObjects", &request.episode_id);
        async move {
            bounds::check_list_objects(&request).map_err(fail)?;
            let objects = self
                .inner
                .objects(&request.episode_id, &request.object_classes)
                .await
                .map_err(fail)?;
            Ok(Response::new(pb::ListObjectsResponse {
                objects: objects.into_iter().map(Into::into).collect(),
            }))
        }
        .instrument(span)
        .await
    }

    async fn get_grids(
        &self,
        request: Request<pb::GetGridsRequest>,
    ) -> Result<Response<pb::GetGridsResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("GetGrids", &request.episode_id);
        async move {
            bounds::check_episode_id(&request.episode_id).map_err(fail)?;
            let layers = request
                .layers
                .iter()
                .enumerate()
                .map(|(i, &l)| grid_layer_from_wire(l, &format!("layers[{i}]")))
                .collect::<Result<Vec<_>, _>>()
                .map_err(fail)?;
            let grids = self
                .inner
                .grids(&request.episode_id, &layers)
                .await
                .map_err(fail)?;
            Ok(Response::new(pb::GetGridsResponse {
                grids: grids.into_iter().map(Into::into).collect(),
            }))
        }
        .instrument(span)
        .await
    }

    async fn reset(
        &self,
        request: Request<pb::ResetMapRequest>,
    ) -> Result<Response<pb::ResetMapResponse>, Status> {
        let request = request.into_inner();
        let span = rpc_span("Reset", &request.episode_id);
        async move {
            bounds::check_episode_id(&request.episode_id).map_err(fail)?;
            let objects_removed = self.inner.reset(&request.episode_id).await.map_err(fail)?;
            Ok(Response::new(pb::ResetMapResponse { objects_removed }))
        }
        .instrument(span)
        .await
    }
}

// ---------------------------------------------------------------------------------------------
// Client.

/// A remote mapper: implements [`Mapper`] over a `tpmddn.v1.Mapping` server. Clones share the
/// connection; server errors arrive with their kind and message.
#[derive(Debug, Clone)]
pub struct MappingClient {
    inner: pb::mapping_client::MappingClient<Channel>,
    calls: CallPolicy,
}

/// The wire frames of `panorama`: as they arrived when it came over gRPC (their pixel buffers
/// shared, their poses moved to the panorama's frame), coded otherwise.
fn wire_frames(panorama: &Panorama) -> Result<Vec<pb::Frame>, CoreError> {
    Ok(match panorama.wire::<Vec<pb::Frame>>() {
        Some(wire) => {
            let origin = panorama.wire_origin_xz();
            wire.iter()
                .map(|f| wire_frame_relative_to(f.clone(), origin))
                .collect()
        }
        None => panorama.frames()?.iter().map(pb::Frame::from).collect(),
    })
}

/// Wire frame `f` seen from the floor point `origin_xz`, as [`tpmddn_core::Frame::relative_to`]
/// moves a frame: the camera's and the agent's x and z by −`origin_xz` (the same subtraction
/// on the same values, so decoding either gives the same frame).
fn wire_frame_relative_to(mut f: pb::Frame, origin_xz: [f64; 2]) -> pb::Frame {
    // Row-major 4x4: the translation's x and z are entries (0, 3) and (2, 3).
    if let [_, _, _, x, _, _, _, _, _, _, _, z, ..] = f.world_from_camera.as_mut_slice() {
        *x -= origin_xz[0];
        *z -= origin_xz[1];
    }
    if let Some(p) = f.agent_pose.as_mut() {
        p.x -= origin_xz[0];
        p.z -= origin_xz[1];
    }
    f
}

impl MappingClient {
    /// Sends `Integrate` with wire `frames`.
    async fn send_integrate(
        &self,
        episode_id: &str,
        step: u32,
        frames: Vec<pb::Frame>,
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError> {
        let response = self
            .calls
            .unary(
                "Mapping/Integrate",
                Safety::UnsentOnly,
                &self.inner,
                pb::IntegrateRequest {
                    episode_id: episode_id.to_string(),
                    step,
                    frames,
                    settings: Some(settings_to_wire(settings)),
                },
                |mut c, r| async move { c.integrate(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        report_from_wire(response.into_inner()).map_err(|e| bad_response("Integrate", e))
    }

    /// Connects to `endpoint` (`http://host:port` or `host:port`); `InvalidArgument` for a
    /// malformed endpoint, `Unavailable` when unreachable.
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to mapping at {endpoint}: {e}"))
        })?;
        Ok(Self::from_channel(channel))
    }

    /// A client that connects on first use.
    pub fn connect_lazy(endpoint: &str) -> Result<Self, CoreError> {
        Ok(Self::from_channel(grpc_endpoint(endpoint)?.connect_lazy()))
    }

    /// A client over an existing channel.
    pub fn from_channel(channel: Channel) -> Self {
        MappingClient {
            inner: pb::mapping_client::MappingClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            calls: CallPolicy::default(),
        }
    }
}

fn bad_response(rpc: &str, error: CoreError) -> CoreError {
    CoreError::new(
        ErrorKind::Internal,
        format!("malformed Mapping/{rpc} response: {}", error.message),
    )
}

#[async_trait]
impl Mapper for MappingClient {
    async fn integrate(
        &self,
        episode_id: &str,
        step: u32,
        frames: &[Frame],
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError> {
        let frames = frames.iter().map(pb::Frame::from).collect();
        self.send_integrate(episode_id, step, frames, settings)
            .await
    }

    /// A panorama that came over gRPC (from [`crate::simulator::SimulatorClient`]) goes on as
    /// it arrived, neither decoded nor coded again (the mapping service validates what it
    /// receives); any other is coded as [`Mapper::integrate`] codes frames.
    async fn integrate_panorama(
        &self,
        episode_id: &str,
        step: u32,
        panorama: &Panorama,
        settings: &MappingSettings,
    ) -> Result<IntegrateReport, CoreError> {
        self.send_integrate(episode_id, step, wire_frames(panorama)?, settings)
            .await
    }

    async fn objects(
        &self,
        episode_id: &str,
        classes: &[String],
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError> {
        let response = self
            .calls
            .unary(
                "Mapping/ListObjects",
                Safety::Idempotent,
                &self.inner,
                pb::ListObjectsRequest {
                    episode_id: episode_id.to_string(),
                    object_classes: classes.to_vec(),
                },
                |mut c, r| async move { c.list_objects(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        response
            .into_inner()
            .objects
            .into_iter()
            .enumerate()
            .map(|(i, o)| object_from_wire(o, &format!("objects[{i}]")))
            .collect::<Result<_, _>>()
            .map_err(|e| bad_response("ListObjects", e))
    }

    async fn grids(&self, episode_id: &str, layers: &[GridLayer]) -> Result<Vec<Grid>, CoreError> {
        let response = self
            .calls
            .unary(
                "Mapping/GetGrids",
                Safety::Idempotent,
                &self.inner,
                pb::GetGridsRequest {
                    episode_id: episode_id.to_string(),
                    layers: layers.iter().map(|&l| grid_layer_to_wire(l)).collect(),
                },
                |mut c, r| async move { c.get_grids(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        response
            .into_inner()
            .grids
            .into_iter()
            .enumerate()
            .map(|(i, g)| grid_from_wire(g, &format!("grids[{i}]")))
            .collect::<Result<_, _>>()
            .map_err(|e| bad_response("GetGrids", e))
    }

    async fn reset(&self, episode_id: &str) -> Result<u32, CoreError> {
        let response = self
            .calls
            .unary(
                "Mapping/Reset",
                Safety::Idempotent,
                &self.inner,
                pb::ResetMapRequest {
                    episode_id: episode_id.to_string(),
                },
                |mut c, r| async move { c.reset(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?;
        Ok(response.into_inner().objects_removed)
    }
}

#[cfg(test)]
mod tests {
    use bytes::Bytes;
    use tpmddn_core::{AgentPose, Intrinsics};

    use super::*;

    fn uniform_frame() -> Frame {
        let (width, height) = (8, 4);
        let n = (width * height) as usize;
        Frame {
            width,
            height,
            rgb: vec![90; n * 3],
            depth_m: vec![2.0; n],
            instance: vec![7; n],
            instance_types: [(7, "Sofa".to_string())].into(),
            intrinsics: Intrinsics::from_hfov(width, height, 90.0),
            world_from_camera: nalgebra::Isometry3::identity(),
            agent_pose: AgentPose::new(1.0, 2.0, 90.0),
        }
    }

    #[test]
    fn a_panorama_from_the_wire_goes_on_as_it_came_and_others_are_coded() {
        let frame = uniform_frame();
        // Sent with its RGB raw although runs would be smaller: a relay keeps it raw, where
        // coding the frame again would send runs.
        let mut raw = pb::Frame::from(&frame);
        raw.rgb = Bytes::from(frame.rgb.clone());
        raw.rgb_runs = Bytes::new();
        let relayed = Panorama::from_wire(
            vec![raw.clone()],
            |_: &Vec<pb::Frame>| -> Result<Vec<Frame>, CoreError> {
                panic!("a relay must not decode the frames")
            },
        );
        assert_eq!(wire_frames(&relayed).unwrap(), vec![raw]);
        assert!(!relayed.is_decoded());

        // Seen from its start, a relayed panorama stays undecoded; the relay moves the wire
        // poses exactly as decoding and moving the frames does.
        let mut placed = frame.clone();
        placed.world_from_camera.translation.vector = nalgebra::Vector3::new(4.35, 1.5, 2.95);
        placed.agent_pose = AgentPose::new(4.35, 2.95, 30.0);
        let wire = pb::Frame::from(&placed);
        let origin = [4.35, 2.95];
        let moved = Panorama::from_wire(vec![wire.clone()], |w: &Vec<pb::Frame>| {
            crate::convert::frames_from_wire(w.clone(), "frames")
        })
        .relative_to(origin);
        let relayed = wire_frames(&moved).unwrap();
        assert!(!moved.is_decoded(), "the relay did not decode the panorama");
        assert_eq!(
            relayed[0].rgb_runs, wire.rgb_runs,
            "pixels go on as they came"
        );
        let expected = placed.relative_to(origin);
        assert_eq!(
            crate::convert::frame_from_wire(relayed[0].clone(), "f").unwrap(),
            expected
        );
        assert_eq!(moved.frames().unwrap(), [expected]);

        let coded = wire_frames(&Panorama::from_frames(vec![frame.clone()])).unwrap();
        assert!(coded[0].rgb.is_empty() && !coded[0].rgb_runs.is_empty());
        assert_eq!(
            crate::convert::frame_from_wire(coded[0].clone(), "f").unwrap(),
            frame
        );
    }
}
