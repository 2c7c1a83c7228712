//! The episodes API over HTTP/JSON (axum). Bodies are the [`super::model`] types in JSON
//! (field names as in `episodes.proto`); errors are `{"code": KIND, "message": TEXT}` with the
//! HTTP status of the core error table ([`tpmddn_core::ErrorKind::mapping`]).
//!
//! | Method | Path | |
//! |---|---|---|
//! | POST | `/v1/runs` | submit a run ([`SubmitRun`]) |
//! | GET | `/v1/runs?states=queued,running&page_size=N&page_token=T` | list runs |
//! | GET | `/v1/runs/{id}?include_episodes=true` | one run |
//! | POST | `/v1/runs/{id}:cancel` or `/v1/runs/{id}/cancel` | cancel |
//! | GET | `/v1/runs/{id}/events?include_steps=true` | progress, server-sent events |
//! | GET | `/v1/runs/{id}/episodes/{episode_id}/{repeat}/trajectory` | a trajectory |
//! | GET | `/v1/runs/{id}/episodes/{episode_id}/{repeat}/topdown.png?max_side_px=N` | a PNG |
//! | GET | `/v1/capabilities` | methods, backends, segmenters |
//! | GET | `/openapi.json` | the OpenAPI 3 description of all this |

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::future::Future;

use axum::extract::rejection::{JsonRejection, PathRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use tokio::net::TcpListener;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;
use tpmddn_core::CoreError;
use tpmddn_core::runs::RunState;

use super::manager::RunManager;
use super::model::{ErrorView, RunList, RunView, SubmitRun, TrajectoryView};
use crate::executor::NamedOption;

/// The OpenAPI 3 document of this API (`services/orchestrator/openapi.json`).
pub const OPENAPI_JSON: &str = include_str!("../../openapi.json");

/// An API error: a [`CoreError`] rendered as JSON with its table HTTP status.
#[derive(Debug)]
pub struct ApiError(pub CoreError);

impl From<CoreError> for ApiError {
    fn from(e: CoreError) -> Self {
        ApiError(e)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let e = self.0;
        if !e.kind.is_client_error() {
            tracing::error!(kind = %e.kind, error = %e.message, "request failed");
        }
        let status = StatusCode::from_u16(e.kind.mapping().http_status)
            .unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        (status, Json(ErrorView::from(&e))).into_response()
    }
}

fn bad_request(what: &str, e: impl std::fmt::Display) -> ApiError {
    ApiError(CoreError::invalid_argument(format!("{what}: {e}")))
}

/// The router of the episodes REST API over `manager`.
pub fn rest_router(manager: RunManager) -> Router {
    Router::new()
        .route("/v1/runs", post(submit).get(list))
        .route("/v1/runs/{id}", get(get_run).post(run_action))
        .route("/v1/runs/{id}/cancel", post(cancel))
        .route("/v1/runs/{id}/events", get(events))
        .route(
            "/v1/runs/{id}/episodes/{episode_id}/{repeat}/trajectory",
            get(trajectory),
        )
        .route(
            "/v1/runs/{id}/episodes/{episode_id}/{repeat}/topdown.png",
            get(top_down),
        )
        .route("/v1/capabilities", get(capabilities))
        .route("/openapi.json", get(openapi))
        .fallback(not_found)
        .with_state(manager)
}

/// Serves `router` on `listener` until `shutdown` completes. Bind the listener first (port 0
/// in tests) and read its address before calling this.
pub async fn serve_rest(
    router: Router,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(listener, router)
        .with_graceful_shutdown(shutdown)
        .await
}

/// Serves `rest` (an axum router) in a background task on a freshly bound `127.0.0.1` port 0
/// until the runtime stops (a failure is logged); returns the bound address.
pub async fn spawn_rest_on_loopback(rest: Router) -> std::io::Result<std::net::SocketAddr> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let addr = listener.local_addr()?;
    tokio::spawn(async move {
        if let Err(e) = serve_rest(rest, listener, std::future::pending()).await {
            tracing::error!(error = %e, %addr, "a loopback REST server failed");
        }
    });
    Ok(addr)
}

/// Serves `grpc` (a tonic router) and `rest` (an axum router) each on its own loopback port 0
/// ([`tpmddn_proto::server::spawn_on_loopback`], [`spawn_rest_on_loopback`]); returns the gRPC
/// address and the REST address (what the end-to-end tests of the episodes API and the
/// leaderboard need).
pub async fn spawn_api_on_loopback(
    grpc: tonic::transport::server::Router,
    rest: Router,
) -> std::io::Result<(std::net::SocketAddr, std::net::SocketAddr)> {
    let grpc_addr = tpmddn_proto::server::spawn_on_loopback(grpc).await?;
    let rest_addr = spawn_rest_on_loopback(rest).await?;
    Ok((grpc_addr, rest_addr))
}

async fn not_found() -> ApiError {
    ApiError(CoreError::not_found("no such route"))
}

async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI_JSON)
}

async fn submit(
    State(manager): State<RunManager>,
    body: Result<Json<SubmitRun>, JsonRejection>,
) -> Result<Json<RunView>, ApiError> {
    let Json(body) = body.map_err(|e| bad_request("request body", e.body_text()))?;
    Ok(Json(manager.submit(body).await?))
}

/// Query of `GET /v1/runs`.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct ListQuery {
    /// Comma-separated states; empty: all.
    states: String,
    page_size: u32,
    page_token: String,
}

async fn list(
    State(manager): State<RunManager>,
    query: Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<RunList>, ApiError> {
    let Query(q) = query.map_err(|e| bad_request("query", e.body_text()))?;
    let states = q
        .states
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<RunState>())
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Json(
        manager.list(&states, q.page_size, &q.page_token).await?,
    ))
}

/// Query of `GET /v1/runs/{id}`.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct GetQuery {
    include_episodes: bool,
}

async fn get_run(
    State(manager): State<RunManager>,
    path: Result<Path<String>, PathRejection>,
    query: Result<Query<GetQuery>, QueryRejection>,
) -> Result<Json<RunView>, ApiError> {
    let Path(id) = path.map_err(|e| bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| bad_request("query", e.body_text()))?;
    Ok(Json(manager.get(&id, q.include_episodes).await?))
}

/// `POST /v1/runs/{id}:cancel` (Google-style custom method).
async fn run_action(
    State(manager): State<RunManager>,
    path: Result<Path<String>, PathRejection>,
) -> Result<Json<RunView>, ApiError> {
    let Path(id) = path.map_err(|e| bad_request("path", e.body_text()))?;
    match id.strip_suffix(":cancel") {
        Some(run_id) => Ok(Json(manager.cancel(run_id).await?)),
        None => Err(ApiError(CoreError::not_found(format!(
            "no action in {id:?}: POST /v1/runs/{{id}}:cancel"
        )))),
    }
}

async fn cancel(
    State(manager): State<RunManager>,
    path: Result<Path<String>, PathRejection>,
) -> Result<Json<RunView>, ApiError> {
    let Path(id) = path.map_err(|e| bad_request("path", e.body_text()))?;
    Ok(Json(manager.cancel(&id).await?))
}

/// Query of `GET /v1/runs/{id}/events`.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct EventsQuery {
    include_steps: bool,
}

async fn events(
    State(manager): State<RunManager>,
    path: Result<Path<String>, PathRejection>,
    query: Result<Query<EventsQuery>, QueryRejection>,
) -> Result<Sse<impl tokio_stream::Stream<Item = Result<Event, Infallible>>>, ApiError> {
    let Path(id) = path.map_err(|e| bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| bad_request("query", e.body_text()))?;
    let rx = manager.watch(&id, q.include_steps).await?;
    let stream = ReceiverStream::new(rx).map(|e| {
        let data = serde_json::to_string(&e).unwrap_or_else(|err| {
            format!("{{\"code\":\"Internal\",\"message\":\"encoding the event: {err}\"}}")
        });
        Ok(Event::default()
            .event(e.event.name())
            .id(e.sequence.to_string())
            .data(data))
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}

async fn trajectory(
    State(manager): State<RunManager>,
    path: Result<Path<(String, String, u32)>, PathRejection>,
) -> Result<Json<TrajectoryView>, ApiError> {
    let Path((id, episode_id, repeat)) = path.map_err(|e| bad_request("path", e.body_text()))?;
    let run = manager.episode(&id, &episode_id, repeat).await?;
    Ok(Json(TrajectoryView::new(&id, &run)))
}

/// Query of `GET .../topdown.png`.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct TopDownQuery {
    max_side_px: u32,
}

async fn top_down(
    State(manager): State<RunManager>,
    path: Result<Path<(String, String, u32)>, PathRejection>,
    query: Result<Query<TopDownQuery>, QueryRejection>,
) -> Result<Response, ApiError> {
    let Path((id, episode_id, repeat)) = path.map_err(|e| bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| bad_request("query", e.body_text()))?;
    let picture = manager
        .top_down(&id, &episode_id, repeat, q.max_side_px)
        .await?;
    let mut response = picture.png.into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("image/png"));
    for (name, value) in [
        ("x-metres-per-pixel", picture.metres_per_pixel),
        ("x-left-x", picture.left_x),
        ("x-top-z", picture.top_z),
    ] {
        if let Ok(v) = HeaderValue::from_str(&value.to_string()) {
            headers.insert(name, v);
        }
    }
    Ok(response)
}

/// What the server offers (`Capabilities`).
#[derive(Debug, Serialize)]
struct CapabilitiesView {
    methods: Vec<NamedOption>,
    reasoner_backends: Vec<String>,
    segmenters: Vec<String>,
    dataset_splits: BTreeMap<String, u32>,
}

async fn capabilities(State(manager): State<RunManager>) -> Json<CapabilitiesView> {
    let c = manager.capabilities();
    Json(CapabilitiesView {
        methods: c.methods,
        reasoner_backends: c.reasoner_backends,
        segmenters: c.segmenters,
        dataset_splits: BTreeMap::new(),
    })
}
