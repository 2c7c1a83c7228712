//! The detector server adapter on 127.0.0.1:0 serving an in-test ground-truth detector, used
//! through `DetectorClient` (the `Detector` port over gRPC) and the raw generated client: the
//! client gets exactly the in-process detections; `min_score`, `classes` and `want_masks`
//! are applied; bad images and detector failures come back with their error kinds.

use std::collections::BTreeMap;
use std::sync::Arc;

use async_trait::async_trait;
use nalgebra::Isometry3;
use tpmddn_core::perception::{Detection, Detector, DetectorInfo, PixelBox};
use tpmddn_core::{AgentPose, CoreError, ErrorKind, Frame, Intrinsics};
use tpmddn_proto::detector::{DETECTOR_SERVICE_NAME, DetectorClient, serve_detector};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::{error_from_status, grpc_endpoint};

/// Classes of the instances, by id.
const CLASSES: [(u8, &str); 3] = [(1, "Sofa"), (2, "Cup"), (3, "Chair")];

/// A ground-truth detector for this test's frames: their instance segmentation is painted
/// into the red channel (red = instance id, 0 background), so it crosses the wire with the
/// RGB. One detection an instance, exact mask, score `1 - id / 10`, highest score first.
struct PaintedGroundTruth;

#[async_trait]
impl Detector for PaintedGroundTruth {
    fn info(&self) -> DetectorInfo {
        DetectorInfo {
            name: "ground-truth".into(),
            version: "painted segmentation".into(),
            produces_masks: true,
        }
    }

    async fn detect(&self, frames: &[Frame]) -> Result<Vec<Vec<Detection>>, CoreError> {
        frames
            .iter()
            .map(|f| {
                if f.rgb.iter().skip(1).step_by(3).any(|g| *g == 255) {
                    return Err(CoreError::new(ErrorKind::Unavailable, "model not loaded"));
                }
                let mut pixels: BTreeMap<u8, Vec<u32>> = BTreeMap::new();
                for (i, px) in f.rgb.chunks_exact(3).enumerate() {
                    if px[0] != 0 {
                        pixels.entry(px[0]).or_default().push(i as u32);
                    }
                }
                let w = f.width;
                Ok(pixels
                    .into_iter()
                    .map(|(id, p)| {
                        let (cs, rs) = (p.iter().map(|i| i % w), p.iter().map(|i| i / w));
                        let bbox = PixelBox {
                            x_min: cs.clone().min().unwrap() as f32,
                            y_min: rs.clone().min().unwrap() as f32,
                            x_max: (cs.max().unwrap() + 1) as f32,
                            y_max: (rs.max().unwrap() + 1) as f32,
                        };
                        Detection {
                            class_name: CLASSES
                                .iter()
                                .find(|(k, _)| *k == id)
                                .map_or("Thing", |(_, c)| *c)
                                .into(),
                            score: 1.0 - f32::from(id) / 10.0,
                            bbox,
                            pixels: Some(p),
                        }
                    })
                    .collect())
            })
            .collect()
    }
}

/// A 40×30 frame with rectangles of instances painted at `offset`.
fn frame(offset: u32) -> Frame {
    let (w, h) = (40u32, 30u32);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let mut paint = |id: u8, cols: std::ops::Range<u32>, rows: std::ops::Range<u32>| {
        for r in rows {
            for c in cols.clone() {
                rgb[((r * w + c) * 3) as usize] = id;
            }
        }
    };
    paint(1, offset..offset + 20, 5..15);
    paint(2, 30..34, 20..23);
    paint(3, 2..6, offset..offset + 8);
    Frame {
        width: w,
        height: h,
        rgb,
        depth_m: vec![2.0; (w * h) as usize],
        instance: vec![0; (w * h) as usize],
        instance_types: BTreeMap::new(),
        intrinsics: Intrinsics::from_hfov(w, h, 90.0),
        world_from_camera: Isometry3::identity(),
        agent_pose: AgentPose::new(1.0, 2.0, 30.0),
    }
}

#[tokio::test]
async fn the_served_detector_answers_as_in_process() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let endpoint = format!("http://{}", listener.local_addr().unwrap());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(serve_detector(
        Arc::new(PaintedGroundTruth),
        listener,
        async {
            let _ = stopped.await;
        },
    ));

    let client = DetectorClient::connect(&endpoint).await.unwrap();
    assert_eq!(client.info(), PaintedGroundTruth.info());
    let frames = [frame(3), frame(8)];
    let local = PaintedGroundTruth.detect(&frames).await.unwrap();
    let remote = client.detect(&frames).await.unwrap();
    assert_eq!(local[0].len(), 3);
    assert_eq!(remote, local);

    // The request's filters, through the generated client.
    let channel = grpc_endpoint(&endpoint).unwrap().connect().await.unwrap();
    let mut raw = pb::detector_client::DetectorClient::new(channel);
    let image = |f: &Frame| pb::RgbImage {
        width: f.width,
        height: f.height,
        rgb: f.rgb.clone(),
    };
    let answer = raw
        .detect(pb::DetectRequest {
            images: vec![image(&frames[0])],
            classes: vec!["sofa".into(), "chair".into()],
            min_score: Some(0.8),
            want_masks: false,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(answer.detector, "ground-truth");
    let kept: Vec<(&str, bool)> = answer.results[0]
        .detections
        .iter()
        .map(|d| (d.class_name.as_str(), d.mask.is_empty()))
        .collect();
    assert_eq!(kept, [("Sofa", true)]);
    let info = raw
        .describe(pb::DescribeDetectorRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.name, "ground-truth");
    assert!(info.produces_masks);

    // Bad requests and detector failures keep their kinds.
    let bad = |images: Vec<pb::RgbImage>, min_score: Option<f32>| pb::DetectRequest {
        images,
        classes: Vec::new(),
        min_score,
        want_masks: true,
    };
    let mut short = image(&frames[0]);
    short.rgb.pop();
    for request in [
        bad(Vec::new(), None),
        bad(vec![short], None),
        bad(vec![image(&frames[0])], Some(1.5)),
    ] {
        let status = raw.detect(request).await.unwrap_err();
        assert_eq!(
            error_from_status(&status).kind,
            ErrorKind::InvalidArgument,
            "{status:?}"
        );
    }
    let mut failing = frame(3);
    failing.rgb[1] = 255;
    let e = client.detect(&[failing]).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::Unavailable, "{e:?}");
    assert_eq!(DETECTOR_SERVICE_NAME, "tpmddn.v1.Detector");

    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}
