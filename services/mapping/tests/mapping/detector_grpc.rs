//! The ground-truth detector served over the `tpmddn.v1.Detector` contract on 127.0.0.1:0
//! (`tpmddn_proto::detector::serve_detector`) and used through `DetectorClient`: the client
//! gets exactly the in-process detections, and MASMap builds the same object memory with it.

use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_core::memory::{MemoryBank, NewEpisode};
use tpmddn_core::perception::{Detection, Detector, DetectorInfo, Mapper, MappingSettings};
use tpmddn_core::{CoreError, ErrorKind, Frame};
use tpmddn_mapping::detectors::{GT_MIN_PIXELS, ground_truth_detections};
use tpmddn_mapping::eval::EvalHouse;
use tpmddn_mapping::{GROUND_TRUTH, GroundTruthDetector, MappingEngine};
use tpmddn_memory::SqlMemoryBank;
use tpmddn_proto::detector::{DetectorClient, serve_detector};
use tpmddn_simulator::SimulatorEngine;

use crate::support::SimHouse;

/// The ground-truth detector behind the wire. A served detector gets RGB only, so this one
/// recovers each request image's frame (with its instance segmentation) by its RGB among the
/// frames it was given, and answers the ground-truth detections of that frame.
struct GroundTruthByRgb {
    frames: Vec<Frame>,
}

#[async_trait]
impl Detector for GroundTruthByRgb {
    fn info(&self) -> DetectorInfo {
        GroundTruthDetector.info()
    }

    async fn detect(&self, frames: &[Frame]) -> Result<Vec<Vec<Detection>>, CoreError> {
        frames
            .iter()
            .map(|f| {
                let known = self
                    .frames
                    .iter()
                    .find(|k| (k.width, k.height) == (f.width, f.height) && k.rgb == f.rgb)
                    .ok_or_else(|| CoreError::invalid_argument("an image this test never made"))?;
                Ok(ground_truth_detections(known, GT_MIN_PIXELS))
            })
            .collect()
    }
}

async fn episode(bank: &dyn MemoryBank) {
    bank.create_episode(NewEpisode {
        episode_id: "e".into(),
        house_id: "gen".into(),
        instruction: String::new(),
    })
    .await
    .unwrap();
}

#[tokio::test]
async fn the_served_ground_truth_detector_answers_as_in_process() {
    let sim = SimulatorEngine::default();
    let house = SimHouse::generated(&sim, 21);
    let frames = house.panorama(&house.random_pose(100).unwrap());

    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(serve_detector(
        Arc::new(GroundTruthByRgb {
            frames: frames.clone(),
        }),
        listener,
        async {
            let _ = stopped.await;
        },
    ));
    let client = DetectorClient::connect(&format!("http://{addr}"))
        .await
        .unwrap();
    assert_eq!(client.info(), GroundTruthDetector.info());

    let local = GroundTruthDetector.detect(&frames).await.unwrap();
    let remote = client.detect(&frames).await.unwrap();
    assert_eq!(remote.len(), frames.len());
    assert!(local.iter().map(Vec::len).sum::<usize>() > 12, "{local:?}");
    assert_eq!(remote, local);

    // An image the served detector cannot answer: its error kind crosses the wire.
    let mut unknown = frames[0].clone();
    unknown.rgb.iter_mut().for_each(|v| *v = v.wrapping_add(1));
    let e = client.detect(&[unknown]).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument, "{e:?}");

    // MASMap through the remote detector builds the in-process object memory.
    let mut objects = Vec::new();
    for remote_detector in [false, true] {
        let bank: Arc<dyn MemoryBank> =
            Arc::new(SqlMemoryBank::connect("sqlite::memory:").await.unwrap());
        episode(bank.as_ref()).await;
        let mut engine = MappingEngine::new(bank);
        if remote_detector {
            engine = engine.with_detector(GROUND_TRUTH, Arc::new(client.clone()));
        }
        engine
            .integrate("e", 0, &frames, &MappingSettings::default())
            .await
            .unwrap();
        objects.push(engine.objects("e", &[]).await.unwrap());
    }
    assert!(!objects[0].is_empty());
    assert_eq!(objects[0], objects[1]);

    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}
