//! The `tpmddn.v1.Detector` contract both ways, so an external model server plugs into MASMap
//! by name and any in-process detector can be served to others:
//!
//! * [`DetectorClient`] implements the [`Detector`] port over a `tpmddn.v1.Detector` gRPC
//!   server (Grounded-SAM, YOLO... behind the contract). The server gets RGB only (no depth,
//!   no ground truth). Its answer is checked: one result per image, finite scores in [0, 1],
//!   valid boxes, masks of exactly `width * height` bytes (or none); anything else is
//!   [`ErrorKind::Internal`] ("malformed Detector/Detect response").
//! * [`DetectorGrpc`] (built by [`detector_service`], served by [`serve_detector`]) is the
//!   server adapter of any [`Detector`]: each request image becomes a [`Frame`] holding the
//!   RGB only (see [`frame_from_rgb_image`]), the detector's answer goes back with the
//!   request's `min_score`, `classes` and `want_masks` applied.

use std::future::Future;
use std::sync::Arc;

use async_trait::async_trait;
use nalgebra::Isometry3;
use tokio::net::TcpListener;
use tonic::service::Routes;
use tonic::transport::Channel;
use tonic::transport::server::Router;
use tonic::{Request, Response, Status};
use tonic_health::server::HealthReporter;
use tpmddn_core::perception::{Detection, Detector, DetectorInfo, PixelBox};
use tpmddn_core::{AgentPose, CoreError, ErrorKind, Frame, Intrinsics};
use tracing::Instrument;

use crate::MAX_MESSAGE_BYTES;
use crate::client::{CallPolicy, Safety, grpc_endpoint};
use crate::server::{ServeError, grpc_router, serve_router};
use crate::status::{error_from_status, server_status};
use crate::v1 as pb;
use crate::v1::detector_server::DetectorServer;

/// Fully-qualified gRPC name of the detector service (`tpmddn.v1.Detector`).
pub const DETECTOR_SERVICE_NAME: &str = pb::detector_server::SERVICE_NAME;

/// A remote detector over gRPC. Clones share the HTTP/2 connection.
#[derive(Debug, Clone)]
pub struct DetectorClient {
    inner: pb::detector_client::DetectorClient<Channel>,
    info: DetectorInfo,
    min_score: Option<f32>,
    calls: CallPolicy,
}

impl DetectorClient {
    /// Connects to the server at `endpoint` (`http://host:port` or `host:port`) and asks it what
    /// it is. A malformed endpoint is `InvalidArgument`; an unreachable server `Unavailable`.
    pub async fn connect(endpoint: &str) -> Result<Self, CoreError> {
        let channel = grpc_endpoint(endpoint)?.connect().await.map_err(|e| {
            CoreError::unavailable(format!("cannot connect to detector at {endpoint}: {e}"))
        })?;
        let mut client = Self::from_channel(channel, endpoint);
        let info = client
            .inner
            .describe(pb::DescribeDetectorRequest {})
            .await
            .map_err(|s| error_from_status(&s))?
            .into_inner();
        client.info = DetectorInfo {
            name: info.name,
            version: info.version,
            produces_masks: info.produces_masks,
        };
        Ok(client)
    }

    /// A client over an existing channel; `name` stands for the detector until described.
    pub fn from_channel(channel: Channel, name: &str) -> Self {
        DetectorClient {
            inner: pb::detector_client::DetectorClient::new(channel)
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            info: DetectorInfo {
                name: name.to_string(),
                version: String::new(),
                produces_masks: true,
            },
            min_score: None,
            calls: CallPolicy::default(),
        }
    }

    /// Asks the server to drop detections scoring below `min_score` (its default otherwise).
    pub fn with_min_score(mut self, min_score: f32) -> Self {
        self.min_score = Some(min_score);
        self
    }
}

fn malformed(what: impl std::fmt::Display) -> CoreError {
    CoreError::new(
        ErrorKind::Internal,
        format!("malformed Detector/Detect response: {what}"),
    )
}

/// The domain detection of a wire one for an image of `width` × `height`.
pub fn detection_from_wire(
    d: pb::Detection,
    width: u32,
    height: u32,
) -> Result<Detection, CoreError> {
    if !(d.score.is_finite() && (0.0..=1.0).contains(&d.score)) {
        return Err(malformed(format!(
            "score {} of {:?}",
            d.score, d.class_name
        )));
    }
    if d.class_name.is_empty() {
        return Err(malformed("a detection without a class name"));
    }
    let b = d
        .r#box
        .ok_or_else(|| malformed(format!("{:?} has no box", d.class_name)))?;
    let bbox = PixelBox {
        x_min: b.x_min,
        y_min: b.y_min,
        x_max: b.x_max,
        y_max: b.y_max,
    };
    if !bbox.is_valid() {
        return Err(malformed(format!("box of {:?} is not valid", d.class_name)));
    }
    let pixels = if d.mask.is_empty() {
        None
    } else {
        let n = width as usize * height as usize;
        if d.mask.len() != n {
            return Err(malformed(format!(
                "mask of {:?} has {} bytes for a {width}x{height} image",
                d.class_name,
                d.mask.len()
            )));
        }
        Some(
            d.mask
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0)
                .map(|(i, _)| i as u32)
                .collect(),
        )
    };
    Ok(Detection {
        class_name: d.class_name,
        score: d.score,
        bbox,
        pixels,
    })
}

/// The wire detection of a domain one for an image of `width` × `height`.
pub fn detection_to_wire(d: &Detection, width: u32, height: u32) -> pb::Detection {
    let mask = d
        .pixels
        .as_ref()
        .map(|p| {
            let mut m = vec![0u8; width as usize * height as usize];
            for &i in p {
                if let Some(v) = m.get_mut(i as usize) {
                    *v = 1;
                }
            }
            m
        })
        .unwrap_or_default();
    pb::Detection {
        class_name: d.class_name.clone(),
        score: d.score,
        r#box: Some(pb::PixelBox {
            x_min: d.bbox.x_min,
            y_min: d.bbox.y_min,
            x_max: d.bbox.x_max,
            y_max: d.bbox.y_max,
        }),
        mask,
    }
}

#[async_trait]
impl Detector for DetectorClient {
    fn info(&self) -> DetectorInfo {
        self.info.clone()
    }

    async fn detect(&self, frames: &[Frame]) -> Result<Vec<Vec<Detection>>, CoreError> {
        let request = pb::DetectRequest {
            images: frames
                .iter()
                .map(|f| pb::RgbImage {
                    width: f.width,
                    height: f.height,
                    rgb: f.rgb.clone(),
                })
                .collect(),
            classes: Vec::new(),
            min_score: self.min_score,
            want_masks: true,
        };
        let response = self
            .calls
            .unary(
                "Detector/Detect",
                Safety::Idempotent,
                &self.inner,
                request,
                |mut c, r| async move { c.detect(r).await },
            )
            .await
            .map_err(|s| error_from_status(&s))?
            .into_inner();
        if response.results.len() != frames.len() {
            return Err(malformed(format!(
                "{} results for {} images",
                response.results.len(),
                frames.len()
            )));
        }
        response
            .results
            .into_iter()
            .zip(frames)
            .map(|(r, f)| {
                r.detections
                    .into_iter()
                    .map(|d| detection_from_wire(d, f.width, f.height))
                    .collect()
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------
// Server.

/// Horizontal field of view given to the frames built from request images, degrees (the
/// agent's default; the wire image carries no intrinsics, and a detector over RGB needs none).
pub const SERVED_FRAME_HFOV_DEG: f64 = 90.0;

/// Most images one `Detect` request may carry (a panorama is 12; the mapper takes 64).
pub const MAX_DETECT_IMAGES: usize = 64;

/// The frame a served detector sees for a request image: the image's RGB, depth 0 (no hit)
/// and an empty instance segmentation (no ground truth crosses the wire), square-pixel
/// intrinsics of [`SERVED_FRAME_HFOV_DEG`], identity `world_from_camera` and the agent at the
/// origin. `InvalidArgument` when the size is zero or the RGB is not `width * height * 3`
/// bytes.
pub fn frame_from_rgb_image(image: pb::RgbImage) -> Result<Frame, CoreError> {
    let (w, h) = (image.width, image.height);
    let pixels = u64::from(w) * u64::from(h);
    if pixels == 0 {
        return Err(CoreError::invalid_argument(format!(
            "image of {w}x{h} pixels is empty"
        )));
    }
    if image.rgb.len() as u64 != pixels * 3 {
        return Err(CoreError::invalid_argument(format!(
            "image rgb has {} bytes but a {w}x{h} image needs {}",
            image.rgb.len(),
            pixels * 3
        )));
    }
    let n = pixels as usize;
    Ok(Frame {
        width: w,
        height: h,
        rgb: image.rgb,
        depth_m: vec![0.0; n],
        instance: vec![0; n],
        instance_types: Default::default(),
        intrinsics: Intrinsics::from_hfov(w, h, SERVED_FRAME_HFOV_DEG),
        world_from_camera: Isometry3::identity(),
        agent_pose: AgentPose::new(0.0, 0.0, 0.0),
    })
}

/// Serves any [`Detector`] as `tpmddn.v1.Detector` (see the module documentation).
pub struct DetectorGrpc<D: ?Sized> {
    inner: Arc<D>,
}

impl<D: ?Sized> Clone for DetectorGrpc<D> {
    fn clone(&self) -> Self {
        DetectorGrpc {
            inner: Arc::clone(&self.inner),
        }
    }
}

impl<D: ?Sized> DetectorGrpc<D> {
    /// An adapter serving `detector`.
    pub fn new(detector: Arc<D>) -> Self {
        DetectorGrpc { inner: detector }
    }

    /// The detector served.
    pub fn detector(&self) -> &Arc<D> {
        &self.inner
    }
}

/// The `tpmddn.v1.Detector` service over `detector`, with this crate's message limits.
pub fn detector_service<D>(detector: Arc<D>) -> DetectorServer<DetectorGrpc<D>>
where
    D: Detector + ?Sized + 'static,
{
    DetectorServer::new(DetectorGrpc::new(detector))
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// A router serving `detector` as `tpmddn.v1.Detector`, with health (SERVING) and reflection.
pub async fn detector_router<D>(detector: Arc<D>) -> Result<(Router, HealthReporter), ServeError>
where
    D: Detector + ?Sized + 'static,
{
    grpc_router(
        Routes::new(detector_service(detector)),
        &[DETECTOR_SERVICE_NAME],
    )
    .await
}

/// Serves `detector` (with health and reflection) on `listener` until `shutdown` completes.
pub async fn serve_detector<D>(
    detector: Arc<D>,
    listener: TcpListener,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError>
where
    D: Detector + ?Sized + 'static,
{
    let (router, _health) = detector_router(detector).await?;
    serve_router(router, listener, shutdown).await
}

/// The detector's answer for one image as the wire result: detections below `min_score` or
/// outside `classes` (case-insensitive; empty: all) dropped, masks only when `want_masks`.
fn image_detections_to_wire(
    detections: Vec<Detection>,
    frame: &Frame,
    min_score: Option<f32>,
    classes: &[String],
    want_masks: bool,
) -> pb::ImageDetections {
    pb::ImageDetections {
        detections: detections
            .into_iter()
            .filter(|d| min_score.is_none_or(|m| d.score >= m))
            .filter(|d| {
                classes.is_empty()
                    || classes
                        .iter()
                        .any(|c| c.eq_ignore_ascii_case(&d.class_name))
            })
            .map(|mut d| {
                if !want_masks {
                    d.pixels = None;
                }
                detection_to_wire(&d, frame.width, frame.height)
            })
            .collect(),
    }
}

#[async_trait]
impl<D> pb::detector_server::Detector for DetectorGrpc<D>
where
    D: Detector + ?Sized + 'static,
{
    async fn detect(
        &self,
        request: Request<pb::DetectRequest>,
    ) -> Result<Response<pb::DetectResponse>, Status> {
        let span = tracing::info_span!("grpc", service = "tpmddn.v1.Detector", rpc = "Detect");
        self.detect_inner(request.into_inner())
            .instrument(span)
            .await
    }

    async fn describe(
        &self,
        _request: Request<pb::DescribeDetectorRequest>,
    ) -> Result<Response<pb::DetectorInfo>, Status> {
        let info = self.inner.info();
        Ok(Response::new(pb::DetectorInfo {
            name: info.name,
            version: info.version,
            open_vocabulary: false,
            classes: Vec::new(),
            produces_masks: info.produces_masks,
        }))
    }
}

impl<D> DetectorGrpc<D>
where
    D: Detector + ?Sized + 'static,
{
    /// `Detect`: validates the request, detects, applies the request's filters.
    async fn detect_inner(
        &self,
        request: pb::DetectRequest,
    ) -> Result<Response<pb::DetectResponse>, Status> {
        crate::bounds::check_detect(&request).map_err(|e| server_status(&e))?;
        let pb::DetectRequest {
            images,
            classes,
            min_score,
            want_masks,
        } = request;
        if images.is_empty() || images.len() > MAX_DETECT_IMAGES {
            return Err(server_status(&CoreError::invalid_argument(format!(
                "images: {} images, 1 to {MAX_DETECT_IMAGES} a request",
                images.len()
            ))));
        }
        if let Some(m) = min_score
            && !(m.is_finite() && (0.0..=1.0).contains(&m))
        {
            return Err(server_status(&CoreError::invalid_argument(format!(
                "min_score {m} is not in [0, 1]"
            ))));
        }
        let frames = images
            .into_iter()
            .enumerate()
            .map(|(i, img)| {
                frame_from_rgb_image(img).map_err(|e| {
                    server_status(&CoreError::invalid_argument(format!(
                        "images[{i}]: {}",
                        e.message
                    )))
                })
            })
            .collect::<Result<Vec<Frame>, Status>>()?;
        let detections = self
            .inner
            .detect(&frames)
            .await
            .map_err(|e| server_status(&e))?;
        if detections.len() != frames.len() {
            return Err(server_status(&CoreError::internal(format!(
                "the detector answered {} results for {} images",
                detections.len(),
                frames.len()
            ))));
        }
        let results = detections
            .into_iter()
            .zip(&frames)
            .map(|(ds, f)| image_detections_to_wire(ds, f, min_score, &classes, want_masks))
            .collect();
        Ok(Response::new(pb::DetectResponse {
            results,
            detector: self.inner.info().name,
        }))
    }
}
