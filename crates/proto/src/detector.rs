//! A remote segmenter: [`DetectorClient`] implements the [`Detector`] port over a
//! `tpmddn.v1.Detector` gRPC server (Grounded-SAM, YOLO... behind the contract), so an external
//! model server plugs into MASMap by name.
//!
//! The server gets RGB only (no depth, no ground truth). Its answer is checked: one result per
//! image, finite scores in [0, 1], valid boxes, masks of exactly `width * height` bytes (or
//! none); anything else is [`ErrorKind::Internal`] ("malformed Detector/Detect response").

use async_trait::async_trait;
use tonic::transport::Channel;
use tpmddn_core::perception::{Detection, Detector, DetectorInfo, PixelBox};
use tpmddn_core::{CoreError, ErrorKind, Frame};

use crate::MAX_MESSAGE_BYTES;
use crate::client::grpc_endpoint;
use crate::status::error_from_status;
use crate::v1 as pb;

/// Fully-qualified gRPC name of the detector service (`tpmddn.v1.Detector`).
pub const DETECTOR_SERVICE_NAME: &str = pb::detector_server::SERVICE_NAME;

/// A remote detector over gRPC. Clones share the HTTP/2 connection.
#[derive(Debug, Clone)]
pub struct DetectorClient {
    inner: pb::detector_client::DetectorClient<Channel>,
    info: DetectorInfo,
    min_score: Option<f32>,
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
            .inner
            .clone()
            .detect(request)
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
