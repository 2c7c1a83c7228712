//! The guards every server sits behind, on real servers on 127.0.0.1:0: message and body
//! limits, load shedding over the in-flight cap, per-token rate limits, request timeouts, the
//! connection cap and the HTTP header-read timeout, over gRPC (a test policy service) and REST
//! (a test axum router).

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use axum::Router;
use axum::routing::{get, post};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tonic::{Code, Request, Response, Status};
use tpmddn_api::JsonBody;
use tpmddn_proto::client::{CallPolicy, Safety};
use tpmddn_proto::serving::{ServeSettings, Shutdown, TokenRate};
use tpmddn_proto::v1 as pb;
use tpmddn_proto::v1::policy_server::{Policy, PolicyServer};

/// A policy whose `act` waits for a permit of `gate` when its `policy` field is `wait`, and
/// fails with UNAVAILABLE (a dependency of its own down) when it is `unavailable`; it counts
/// its calls.
struct GatedPolicy {
    gate: Arc<Semaphore>,
    calls: Arc<AtomicU32>,
}

#[tonic::async_trait]
impl Policy for GatedPolicy {
    async fn act(
        &self,
        request: Request<pb::ActRequest>,
    ) -> Result<Response<pb::ActResponse>, Status> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        if request.get_ref().policy == "unavailable" {
            return Err(Status::unavailable("my own dependency is down"));
        }
        if request.get_ref().policy == "wait" {
            let permit = self
                .gate
                .acquire()
                .await
                .map_err(|_| Status::aborted("closed"))?;
            permit.forget();
        }
        Ok(Response::new(pb::ActResponse {
            action: pb::Action::Done.into(),
            ..Default::default()
        }))
    }
}

fn settings() -> ServeSettings {
    ServeSettings {
        token_rate: None,
        ..ServeSettings::default()
    }
}

/// Serves the gated policy behind `settings`; returns its address and the gate.
async fn grpc_server(settings: ServeSettings) -> (SocketAddr, Arc<Semaphore>) {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (gate, _calls) = serve_policy(listener, settings).await;
    (addr, gate)
}

/// Serves the gated policy on `listener`; returns its gate and its call count.
async fn serve_policy(
    listener: TcpListener,
    settings: ServeSettings,
) -> (Arc<Semaphore>, Arc<AtomicU32>) {
    let gate = Arc::new(Semaphore::new(0));
    let calls = Arc::new(AtomicU32::new(0));
    let service = PolicyServer::new(GatedPolicy {
        gate: Arc::clone(&gate),
        calls: Arc::clone(&calls),
    })
    .max_decoding_message_size(tpmddn_proto::MAX_MESSAGE_BYTES);
    let (router, _health) = tpmddn_proto::grpc_router_with(
        tonic::service::Routes::new(service),
        &["tpmddn.v1.Policy"],
        &settings,
    )
    .await
    .unwrap();
    tokio::spawn(async move {
        let never = Shutdown::new();
        tpmddn_proto::serve_router_with(router, listener, &settings, &never)
            .await
            .unwrap();
    });
    (gate, calls)
}

async fn client(addr: SocketAddr) -> pb::policy_client::PolicyClient<tonic::transport::Channel> {
    pb::policy_client::PolicyClient::connect(format!("http://{addr}"))
        .await
        .unwrap()
        .max_encoding_message_size(tpmddn_proto::MAX_MESSAGE_BYTES)
}

fn act(policy: &str) -> pb::ActRequest {
    pb::ActRequest {
        policy: policy.to_string(),
        ..Default::default()
    }
}

#[tokio::test]
async fn a_grpc_message_over_the_limit_is_resource_exhausted_and_one_under_it_is_served() {
    let (addr, _gate) = grpc_server(ServeSettings {
        max_request_bytes: 1000,
        ..settings()
    })
    .await;
    let mut c = client(addr).await;
    c.act(act(&"x".repeat(900))).await.unwrap();
    let refused = c.act(act(&"x".repeat(5_000_000))).await.unwrap_err();
    assert_eq!(refused.code(), Code::ResourceExhausted, "{refused:?}");
    assert!(
        refused
            .message()
            .starts_with("request message: at most 1000 bytes, got 5000"),
        "{}",
        refused.message()
    );
    // The connection is still good.
    c.act(act("")).await.unwrap();
}

#[tokio::test]
async fn grpc_requests_over_the_in_flight_cap_are_shed_with_unavailable_and_a_pushback() {
    let (addr, gate) = grpc_server(ServeSettings {
        max_in_flight: 2,
        ..settings()
    })
    .await;
    let c = client(addr).await;
    let mut waiting = Vec::new();
    for _ in 0..2 {
        let mut c = c.clone();
        waiting.push(tokio::spawn(async move { c.act(act("wait")).await }));
    }
    // Until both are in flight, a third may still get through; once they are, it is shed.
    let mut c3 = c.clone();
    let shed = loop {
        match c3.act(act("")).await {
            Ok(_) => tokio::time::sleep(Duration::from_millis(20)).await,
            Err(status) => break status,
        }
    };
    assert_eq!(shed.code(), Code::Unavailable, "{shed:?}");
    assert!(
        shed.message().contains("2 requests in flight"),
        "{}",
        shed.message()
    );
    assert_eq!(
        shed.metadata().get("grpc-retry-pushback-ms").unwrap(),
        "1000"
    );
    gate.add_permits(2);
    for w in waiting {
        w.await.unwrap().unwrap();
    }
    c3.act(act("")).await.unwrap();
}

#[tokio::test]
async fn a_grpc_token_over_its_rate_is_resource_exhausted_and_other_tokens_are_served() {
    let (addr, _gate) = grpc_server(ServeSettings {
        token_rate: Some(TokenRate {
            per_second: 0.001,
            burst: 2,
        }),
        ..settings()
    })
    .await;
    let mut c = client(addr).await;
    let with_token = |token: &str| {
        let mut r = Request::new(act(""));
        r.metadata_mut()
            .insert("authorization", format!("Bearer {token}").parse().unwrap());
        r
    };
    c.act(with_token("alice")).await.unwrap();
    c.act(with_token("alice")).await.unwrap();
    let refused = c.act(with_token("alice")).await.unwrap_err();
    assert_eq!(refused.code(), Code::ResourceExhausted, "{refused:?}");
    assert!(refused.metadata().get("grpc-retry-pushback-ms").is_some());
    c.act(with_token("bob")).await.unwrap();
    c.act(act("")).await.unwrap();
}

#[tokio::test]
async fn a_grpc_call_past_the_request_timeout_ends_and_the_server_goes_on() {
    let (addr, gate) = grpc_server(ServeSettings {
        request_timeout: Duration::from_millis(200),
        ..settings()
    })
    .await;
    let mut c = client(addr).await;
    let ended = c.act(act("wait")).await.unwrap_err();
    assert_eq!(ended.code(), Code::Cancelled, "{ended:?}");
    assert!(
        ended.message().contains("Timeout expired"),
        "{}",
        ended.message()
    );
    gate.add_permits(1);
    c.act(act("")).await.unwrap();
}

#[tokio::test]
async fn grpc_connections_over_the_cap_are_closed_and_taken_again_once_one_closes() {
    let (addr, _gate) = grpc_server(ServeSettings {
        max_connections: 1,
        ..settings()
    })
    .await;
    let mut first = client(addr).await;
    first.act(act("")).await.unwrap();
    // A second connection is closed as soon as it is accepted.
    let refused = match pb::policy_client::PolicyClient::connect(format!("http://{addr}")).await {
        Ok(mut second) => second.act(act("")).await.unwrap_err(),
        Err(e) => Status::unavailable(e.to_string()),
    };
    // The client sees the connection closed (tonic says UNAVAILABLE or CANCELLED).
    assert!(
        matches!(refused.code(), Code::Unavailable | Code::Cancelled),
        "{refused:?}"
    );
    drop(first);
    // Once the first is gone, a new connection is served (the server sees the close soon).
    let mut served = false;
    for _ in 0..100 {
        if let Ok(mut c) = pb::policy_client::PolicyClient::connect(format!("http://{addr}")).await
            && c.act(act("")).await.is_ok()
        {
            served = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(served, "no connection was served after the first closed");
}

// Client deadlines and retries

/// A call policy with short waits, for tests.
fn quick_retries(max_retries: u32) -> CallPolicy {
    CallPolicy::default().with_retries(
        max_retries,
        Duration::from_millis(20),
        Duration::from_millis(200),
    )
}

#[tokio::test]
async fn a_call_waits_out_a_server_that_comes_up_late() {
    // A free port, with nothing listening on it yet.
    let addr = TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap()
        .local_addr()
        .unwrap();
    let channel = tpmddn_proto::grpc_endpoint(&addr.to_string())
        .unwrap()
        .connect_lazy();
    let raw = pb::policy_client::PolicyClient::new(channel);
    let starting = tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(300)).await;
        let listener = TcpListener::bind(addr).await.unwrap();
        serve_policy(listener, settings()).await
    });
    // Not idempotent, yet retried: the connection could not be made, so nothing was sent.
    let answer = quick_retries(20)
        .unary(
            "Policy/Act",
            Safety::UnsentOnly,
            &raw,
            act(""),
            |mut c, r| async move { c.act(r).await },
        )
        .await
        .unwrap();
    assert_eq!(answer.into_inner().action, i32::from(pb::Action::Done));
    let (_gate, calls) = starting.await.unwrap();
    assert_eq!(calls.load(Ordering::SeqCst), 1);
}

#[tokio::test]
async fn a_handler_failure_is_retried_only_when_the_call_is_idempotent() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (_gate, calls) = serve_policy(listener, settings()).await;
    let raw = client(addr).await;
    let call = |safety| {
        let raw = raw.clone();
        async move {
            quick_retries(3)
                .unary(
                    "Policy/Act",
                    safety,
                    &raw,
                    act("unavailable"),
                    |mut c, r| async move { c.act(r).await },
                )
                .await
        }
    };
    let failed = call(Safety::UnsentOnly).await.unwrap_err();
    assert_eq!(failed.code(), Code::Unavailable);
    assert_eq!(
        calls.swap(0, Ordering::SeqCst),
        1,
        "a state-changing call was sent again"
    );
    let failed = call(Safety::Idempotent).await.unwrap_err();
    assert_eq!(failed.message(), "my own dependency is down");
    assert_eq!(
        calls.load(Ordering::SeqCst),
        4,
        "the first attempt and 3 retries"
    );
}

#[tokio::test]
async fn every_attempt_carries_the_deadline_so_the_server_gives_up_too() {
    let (addr, gate) = grpc_server(settings()).await;
    let raw = client(addr).await;
    let policy = quick_retries(0).with_deadline(Duration::from_millis(200));
    let ended = policy
        .unary(
            "Policy/Act",
            Safety::Idempotent,
            &raw,
            act("wait"),
            |mut c, r| async move { c.act(r).await },
        )
        .await
        .unwrap_err();
    // The server's grpc-timeout handling (or the client's own) ends the call.
    assert!(
        matches!(ended.code(), Code::Cancelled | Code::DeadlineExceeded),
        "{ended:?}"
    );
    gate.add_permits(1);
}

// REST

/// A router: `GET /ok`, `GET /wait` (waits for a permit of the gate), `POST /echo` (a JSON
/// body through [`JsonBody`]).
fn rest_router(gate: Arc<Semaphore>) -> Router {
    Router::new()
        .route("/ok", get(|| async { "ok" }))
        .route(
            "/wait",
            get(move || {
                let gate = Arc::clone(&gate);
                async move {
                    if let Ok(p) = gate.acquire().await {
                        p.forget();
                    }
                    "waited"
                }
            }),
        )
        .route(
            "/echo",
            post(|JsonBody(v): JsonBody<serde_json::Value>| async move { axum::Json(v) }),
        )
}

async fn rest_server(settings: ServeSettings) -> (SocketAddr, Arc<Semaphore>) {
    let gate = Arc::new(Semaphore::new(0));
    let addr = tpmddn_api::spawn_rest_on_loopback_with(rest_router(Arc::clone(&gate)), settings)
        .await
        .unwrap();
    (addr, gate)
}

#[allow(deprecated)] // ring without post-quantum key exchange is fine for plain-HTTP tests
fn http() -> reqwest::Client {
    let _ = rustls::crypto::ring::default_provider().install_default();
    reqwest::Client::new()
}

async fn error_code(r: reqwest::Response) -> String {
    let body: serde_json::Value = r.json().await.unwrap();
    body["code"].as_str().unwrap_or_default().to_string()
}

#[tokio::test]
async fn a_rest_body_over_the_limit_is_413_whether_or_not_its_length_is_sent() {
    let (addr, _gate) = rest_server(ServeSettings {
        max_request_bytes: 1000,
        ..settings()
    })
    .await;
    let url = format!("http://{addr}/echo");
    let small = serde_json::json!({"a": "x".repeat(100)});
    let r = http().post(&url).json(&small).send().await.unwrap();
    assert_eq!(r.status(), 200);
    let big = serde_json::to_vec(&serde_json::json!({"a": "x".repeat(5000)})).unwrap();
    let r = http()
        .post(&url)
        .header("content-type", "application/json")
        .body(big.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 413);
    assert_eq!(error_code(r).await, "ResourceExhausted");
    // Chunked: no content-length; refused as the body is read.
    let stream = tokio_stream::iter(
        big.chunks(100)
            .map(|c| Ok::<_, std::io::Error>(c.to_vec()))
            .collect::<Vec<_>>(),
    );
    let r = http()
        .post(&url)
        .header("content-type", "application/json")
        .body(reqwest::Body::wrap_stream(stream))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 413);
    assert_eq!(error_code(r).await, "ResourceExhausted");
    // Malformed JSON is still 400.
    let r = http()
        .post(&url)
        .header("content-type", "application/json")
        .body("{nope")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    assert_eq!(error_code(r).await, "InvalidArgument");
}

#[tokio::test]
async fn rest_requests_over_the_in_flight_cap_are_503_with_retry_after() {
    let (addr, gate) = rest_server(ServeSettings {
        max_in_flight: 2,
        ..settings()
    })
    .await;
    let waiting: Vec<_> = (0..2)
        .map(|_| tokio::spawn(http().get(format!("http://{addr}/wait")).send()))
        .collect();
    let shed = loop {
        let r = http()
            .get(format!("http://{addr}/ok"))
            .send()
            .await
            .unwrap();
        if r.status() == 503 {
            break r;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_eq!(shed.headers()["retry-after"], "1");
    assert_eq!(error_code(shed).await, "Unavailable");
    gate.add_permits(2);
    for w in waiting {
        assert_eq!(w.await.unwrap().unwrap().status(), 200);
    }
    let r = http()
        .get(format!("http://{addr}/ok"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn a_rest_request_past_the_timeout_is_504_and_a_token_over_its_rate_429() {
    let (addr, _gate) = rest_server(ServeSettings {
        request_timeout: Duration::from_millis(200),
        token_rate: Some(TokenRate {
            per_second: 0.001,
            burst: 2,
        }),
        ..settings()
    })
    .await;
    let r = http()
        .get(format!("http://{addr}/wait"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 504);
    assert_eq!(error_code(r).await, "DeadlineExceeded");
    let get = |token: &'static str| {
        http()
            .get(format!("http://{addr}/ok"))
            .bearer_auth(token)
            .send()
    };
    assert_eq!(get("alice").await.unwrap().status(), 200);
    assert_eq!(get("alice").await.unwrap().status(), 200);
    let r = get("alice").await.unwrap();
    assert_eq!(r.status(), 429);
    assert!(r.headers().contains_key("retry-after"));
    assert_eq!(error_code(r).await, "ResourceExhausted");
    assert_eq!(get("bob").await.unwrap().status(), 200);
}

/// Reads from `stream` until it is closed (`true`) or `limit` passes (`false`).
async fn closed_within(stream: &mut TcpStream, limit: Duration) -> bool {
    let mut buf = [0u8; 1024];
    let read = async {
        loop {
            match stream.read(&mut buf).await {
                Ok(0) | Err(_) => return,
                Ok(_) => {}
            }
        }
    };
    tokio::time::timeout(limit, read).await.is_ok()
}

#[tokio::test]
async fn a_slow_http_client_is_cut_at_the_header_timeout_while_others_are_answered() {
    let (addr, _gate) = rest_server(ServeSettings {
        header_read_timeout: Duration::from_millis(300),
        ..settings()
    })
    .await;
    let mut slow = TcpStream::connect(addr).await.unwrap();
    slow.write_all(b"GET /ok HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    let r = http()
        .get(format!("http://{addr}/ok"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert!(
        closed_within(&mut slow, Duration::from_secs(30)).await,
        "the half-sent request was not cut"
    );
}

#[tokio::test]
async fn rest_connections_over_the_cap_are_closed_at_once() {
    let (addr, _gate) = rest_server(ServeSettings {
        max_connections: 1,
        header_read_timeout: Duration::from_secs(60),
        ..settings()
    })
    .await;
    let mut first = TcpStream::connect(addr).await.unwrap();
    first
        .write_all(b"GET /ok HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let mut buf = [0u8; 256];
    let n = first.read(&mut buf).await.unwrap();
    assert!(String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 200"));
    // The first is kept alive; a second is closed without an answer.
    let mut second = TcpStream::connect(addr).await.unwrap();
    let _ = second
        .write_all(b"GET /ok HTTP/1.1\r\nHost: x\r\n\r\n")
        .await;
    let mut answer = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(30), second.read_to_end(&mut answer)).await;
    assert!(
        answer.is_empty(),
        "got {:?}",
        String::from_utf8_lossy(&answer)
    );
    drop(first);
}
