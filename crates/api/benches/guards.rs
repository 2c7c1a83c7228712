//! What the guards of every server cost a call: a unary gRPC call (a small one, and one
//! carrying 3 MB, a coded 12-view panorama's size) and a REST GET, each against the same
//! service served bare (tonic's and axum's plain servers) and behind the guards
//! (`tpmddn_proto::grpc_router_with` / `serve_router_with`, `tpmddn_api::serve_rest_with`,
//! default settings), on loopback.
//!
//! Run: `cargo bench -p tpmddn-api --bench guards`.

use std::hint::black_box;
use std::net::SocketAddr;

use criterion::{Criterion, criterion_group, criterion_main};
use tokio::net::TcpListener;
use tonic::{Request, Response, Status};
use tpmddn_proto::serving::{ServeSettings, Shutdown};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::policy_server::{Policy, PolicyServer};

/// Answers every `act` at once.
struct Echo;

#[tonic::async_trait]
impl Policy for Echo {
    async fn act(&self, _: Request<pb::ActRequest>) -> Result<Response<pb::ActResponse>, Status> {
        Ok(Response::new(pb::ActResponse::default()))
    }
}

fn service() -> PolicyServer<Echo> {
    PolicyServer::new(Echo).max_decoding_message_size(tpmddn_proto::MAX_MESSAGE_BYTES)
}

async fn bare_grpc() -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let incoming = tonic::transport::server::TcpIncoming::from(listener).with_nodelay(Some(true));
    tokio::spawn(
        tonic::transport::Server::builder()
            .add_service(service())
            .serve_with_incoming(incoming),
    );
    addr
}

async fn guarded_grpc() -> SocketAddr {
    let settings = ServeSettings::default();
    let (router, _) = tpmddn_proto::grpc_router_with(
        tonic::service::Routes::new(service()),
        &["tpmddn.v1.Policy"],
        &settings,
    )
    .await
    .unwrap();
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        let never = Shutdown::new();
        tpmddn_proto::serve_router_with(router, listener, &settings, &never).await
    });
    addr
}

fn rest_app() -> axum::Router {
    axum::Router::new().route("/ok", axum::routing::get(|| async { "ok" }))
}

async fn bare_rest() -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move { axum::serve(listener, rest_app()).await });
    addr
}

async fn guarded_rest() -> SocketAddr {
    tpmddn_api::spawn_rest_on_loopback_with(rest_app(), ServeSettings::api())
        .await
        .unwrap()
}

fn bench(c: &mut Criterion) {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let small = pb::ActRequest::default();
    let large = pb::ActRequest {
        policy: "x".repeat(3 * 1024 * 1024),
        ..Default::default()
    };
    for (name, addr) in [
        ("bare", runtime.block_on(bare_grpc())),
        ("guarded", runtime.block_on(guarded_grpc())),
    ] {
        let client = runtime.block_on(async {
            pb::policy_client::PolicyClient::connect(format!("http://{addr}"))
                .await
                .unwrap()
                .max_encoding_message_size(tpmddn_proto::MAX_MESSAGE_BYTES)
        });
        c.bench_function(&format!("grpc unary small, {name}"), |b| {
            b.iter(|| {
                let mut client = client.clone();
                let request = small.clone();
                runtime.block_on(async move { black_box(client.act(request).await.unwrap()) })
            })
        });
        c.bench_function(&format!("grpc unary 3 MB, {name}"), |b| {
            b.iter(|| {
                let mut client = client.clone();
                let request = large.clone();
                runtime.block_on(async move { black_box(client.act(request).await.unwrap()) })
            })
        });
    }
    // ring without post-quantum key exchange is fine for plain HTTP on loopback.
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
    let http = reqwest::Client::new();
    for (name, addr) in [
        ("bare", runtime.block_on(bare_rest())),
        ("guarded", runtime.block_on(guarded_rest())),
    ] {
        let url = format!("http://{addr}/ok");
        c.bench_function(&format!("rest get, {name}"), |b| {
            b.iter(|| {
                let request = http.get(&url).send();
                runtime.block_on(async move { black_box(request.await.unwrap().status()) })
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
