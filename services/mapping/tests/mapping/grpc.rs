//! The mapping service over real gRPC servers on 127.0.0.1:0: two replicas over one database
//! serve the same episode; bad input is rejected with the memory bank unchanged; an external
//! detector plugs in through the Detector contract.
//!
//! The database is Postgres when `DATABASE_URL` is a `postgres://` URL, else one SQLite file
//! opened by both replicas (separate pools).

use std::sync::Arc;

use tonic::service::Routes;
use tpmddn_core::memory::{MemoryBank, NewEpisode};
use tpmddn_core::perception::{GridLayer, Mapper, MappingSettings};
use tpmddn_core::{ErrorKind, Frame};
use tpmddn_mapping::MappingEngine;
use tpmddn_mapping::eval::EvalHouse;
use tpmddn_memory::SqlMemoryBank;
use tpmddn_proto::detector::DetectorClient;
use tpmddn_proto::mapping::{MappingClient, serve_mapping};
use tpmddn_proto::v1 as pb;
use tpmddn_simulator::SimulatorEngine;

use crate::support::SimHouse;

/// Starts a mapping server over `engine`; returns its endpoint and the stop switch.
async fn serve(engine: MappingEngine) -> (String, tokio::sync::oneshot::Sender<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(async move {
        serve_mapping(Arc::new(engine), listener, async {
            let _ = rx.await;
        })
        .await
        .unwrap();
    });
    (format!("http://{addr}"), tx)
}

/// One database URL shared by the replicas, and the temp dir keeping a SQLite file alive.
fn database() -> (String, Option<tempfile::TempDir>) {
    match std::env::var("DATABASE_URL") {
        Ok(u) if u.starts_with("postgres") => (u, None),
        _ => {
            let dir = tempfile::tempdir().unwrap();
            let url = format!("sqlite://{}", dir.path().join("shared.db").display());
            (url, Some(dir))
        }
    }
}

fn episode_id(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    format!("grpc-{tag}-{}-{nanos}", std::process::id())
}

async fn new_episode(bank: &dyn MemoryBank, id: &str) {
    bank.create_episode(NewEpisode {
        episode_id: id.into(),
        house_id: "gen".into(),
        instruction: String::new(),
    })
    .await
    .unwrap();
}

fn panoramas(n: u64) -> Vec<Vec<Frame>> {
    let sim = SimulatorEngine::default();
    let house = SimHouse::generated(&sim, 21);
    (0..n)
        .map(|k| house.panorama(&house.random_pose(100 + k).unwrap()))
        .collect()
}

#[tokio::test]
async fn two_replicas_on_one_database_serve_the_same_episode() {
    let (url, _dir) = database();
    let bank_a: Arc<dyn MemoryBank> = Arc::new(SqlMemoryBank::connect(&url).await.unwrap());
    let bank_b: Arc<dyn MemoryBank> = Arc::new(SqlMemoryBank::connect(&url).await.unwrap());
    let (a, _stop_a) = serve(MappingEngine::new(bank_a.clone())).await;
    let (b, _stop_b) = serve(MappingEngine::new(bank_b)).await;
    let (a, b) = (
        MappingClient::connect(&a).await.unwrap(),
        MappingClient::connect(&b).await.unwrap(),
    );
    let id = episode_id("replicas");
    new_episode(bank_a.as_ref(), &id).await;
    let views = panoramas(4);
    let s = MappingSettings::default();

    let first = a.integrate(&id, 0, &views[0], &s).await.unwrap();
    assert!(first.objects_added > 0, "{first:?}");
    // The other replica continues the same episode from the bank.
    let second = b.integrate(&id, 10, &views[1], &s).await.unwrap();
    assert_eq!(
        second.objects_total,
        first.objects_total + second.objects_added
    );
    let seen_a = a.objects(&id, &[]).await.unwrap();
    let seen_b = b.objects(&id, &[]).await.unwrap();
    assert_eq!(seen_a, seen_b);
    assert_eq!(seen_a.len() as u32, second.objects_total);
    let grids_a = a.grids(&id, &[]).await.unwrap();
    let grids_b = b.grids(&id, &[]).await.unwrap();
    assert_eq!(grids_a, grids_b);
    assert_eq!(
        grids_a.iter().map(|g| g.layer).collect::<Vec<_>>(),
        GridLayer::MAPPED
    );

    // Both replicas at once on the same episode: both land (one recomputes after losing the
    // race), nothing is lost.
    let (r1, r2) = tokio::join!(
        a.integrate(&id, 20, &views[2], &s),
        b.integrate(&id, 30, &views[3], &s)
    );
    let (r1, r2) = (r1.unwrap(), r2.unwrap());
    let after = a.objects(&id, &[]).await.unwrap();
    assert_eq!(after.len() as u32, r1.objects_total.max(r2.objects_total));
    let revision = bank_a.episode(&id).await.unwrap().map_revision;
    assert_eq!(revision, 4, "four commits, none lost");
    assert!(after.iter().any(|o| o.last_seen_step == 20));
    assert!(after.iter().any(|o| o.last_seen_step == 30));

    // Reset through one replica, seen by the other.
    assert_eq!(b.reset(&id).await.unwrap() as usize, after.len());
    assert!(a.objects(&id, &[]).await.unwrap().is_empty());
    assert!(a.grids(&id, &[]).await.unwrap().is_empty());
}

#[tokio::test]
async fn bad_input_is_rejected_and_changes_nothing() {
    let (url, _dir) = database();
    let bank: Arc<dyn MemoryBank> = Arc::new(SqlMemoryBank::connect(&url).await.unwrap());
    let (endpoint, _stop) = serve(MappingEngine::new(bank.clone())).await;
    let client = MappingClient::connect(&endpoint).await.unwrap();
    let id = episode_id("bad");
    new_episode(bank.as_ref(), &id).await;
    let views = panoramas(1);
    let s = MappingSettings::default();
    client.integrate(&id, 0, &views[0], &s).await.unwrap();
    let before = bank.map_snapshot(&id).await.unwrap();

    // Buffers disagreeing with the shape, on the wire (the client sends what it is given).
    let mut short = views[0].clone();
    short[3].rgb.truncate(100);
    let e = client.integrate(&id, 1, &short, &s).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("frames[3].rgb"), "{}", e.message);

    let mut nan = views[0].clone();
    nan[5].depth_m[1234] = f32::NAN;
    let e = client.integrate(&id, 1, &nan, &s).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(
        e.message.contains("frames[5]") && e.message.contains("depth"),
        "{}",
        e.message
    );

    let mut wide = views[0].clone();
    wide[0].width += 1;
    let e = client.integrate(&id, 1, &wide, &s).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument, "{}", e.message);

    let e = client.integrate(&id, 1, &[], &s).await.unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);

    let bad_settings = MappingSettings {
        merge_os: 2.0,
        ..MappingSettings::default()
    };
    let e = client
        .integrate(&id, 1, &views[0], &bad_settings)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);

    let unknown_segmenter = MappingSettings {
        segmenter: "sam-9000".into(),
        ..MappingSettings::default()
    };
    let e = client
        .integrate(&id, 1, &views[0], &unknown_segmenter)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    assert!(e.message.contains("ground-truth"), "{}", e.message);

    // Unknown episodes: NotFound on every call.
    let ghost = episode_id("ghost");
    let e = client
        .integrate(&ghost, 1, &views[0], &s)
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::NotFound);
    assert_eq!(
        client.objects(&ghost, &[]).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(
        client.grids(&ghost, &[]).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    assert_eq!(
        client.reset(&ghost).await.unwrap_err().kind,
        ErrorKind::NotFound
    );
    let e = client
        .grids(&id, &[GridLayer::Affordance])
        .await
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);

    assert_eq!(bank.map_snapshot(&id).await.unwrap(), before);
}

/// An external segmenter: reports the central 20×20 pixels of every image as a `Thing` (with
/// a mask) and a box-only `Box` around the central 40×40.
#[derive(Debug, Default)]
struct CentreDetector;

#[tonic::async_trait]
impl pb::detector_server::Detector for CentreDetector {
    async fn detect(
        &self,
        request: tonic::Request<pb::DetectRequest>,
    ) -> Result<tonic::Response<pb::DetectResponse>, tonic::Status> {
        let results = request
            .into_inner()
            .images
            .iter()
            .map(|img| {
                let (w, h) = (img.width as usize, img.height as usize);
                let mut mask = vec![0u8; w * h];
                for r in h / 2 - 10..h / 2 + 10 {
                    for c in w / 2 - 10..w / 2 + 10 {
                        mask[r * w + c] = 1;
                    }
                }
                let centre_box = |half: f32| pb::PixelBox {
                    x_min: w as f32 / 2.0 - half,
                    y_min: h as f32 / 2.0 - half,
                    x_max: w as f32 / 2.0 + half,
                    y_max: h as f32 / 2.0 + half,
                };
                pb::ImageDetections {
                    detections: vec![
                        pb::Detection {
                            class_name: "Thing".into(),
                            score: 0.9,
                            r#box: Some(centre_box(10.0)),
                            mask,
                        },
                        pb::Detection {
                            class_name: "Box".into(),
                            score: 0.8,
                            r#box: Some(centre_box(20.0)),
                            mask: Vec::new(),
                        },
                    ],
                }
            })
            .collect();
        Ok(tonic::Response::new(pb::DetectResponse {
            results,
            detector: "centre".into(),
        }))
    }

    async fn describe(
        &self,
        _request: tonic::Request<pb::DescribeDetectorRequest>,
    ) -> Result<tonic::Response<pb::DetectorInfo>, tonic::Status> {
        Ok(tonic::Response::new(pb::DetectorInfo {
            name: "centre".into(),
            version: "test".into(),
            open_vocabulary: false,
            classes: vec!["Thing".into(), "Box".into()],
            produces_masks: true,
        }))
    }
}

#[tokio::test]
async fn an_external_detector_plugs_in_over_the_detector_contract() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (router, _health) = tpmddn_proto::server::grpc_router(
        Routes::new(pb::detector_server::DetectorServer::new(CentreDetector)),
        &[tpmddn_proto::detector::DETECTOR_SERVICE_NAME],
    )
    .await
    .unwrap();
    tokio::spawn(tpmddn_proto::server::serve_router(
        router,
        listener,
        std::future::pending(),
    ));
    let detector = DetectorClient::connect(&format!("http://{addr}"))
        .await
        .unwrap();
    assert_eq!(
        tpmddn_core::perception::Detector::info(&detector).name,
        "centre"
    );

    let bank: Arc<dyn MemoryBank> =
        Arc::new(SqlMemoryBank::connect("sqlite::memory:").await.unwrap());
    // The centre patch of each view is another surface, seen once: serve single sightings.
    let engine = MappingEngine::new(bank.clone())
        .with_detector("centre", Arc::new(detector))
        .with_min_sightings(1);
    let id = episode_id("remote");
    new_episode(bank.as_ref(), &id).await;
    let views = panoramas(1);
    let settings = MappingSettings {
        segmenter: "centre".into(),
        ..MappingSettings::default()
    };
    let report = engine
        .integrate(&id, 0, &views[0], &settings)
        .await
        .unwrap();
    assert_eq!(report.detections, 24);
    let objects = engine.objects(&id, &[]).await.unwrap();
    assert!(
        objects.iter().any(|o| o.object_class == "Thing"),
        "{objects:?}"
    );
    assert!(
        objects.iter().any(|o| o.object_class == "Box"),
        "{objects:?}"
    );
    assert!(objects.iter().all(|o| o.score < 1.0));
}
