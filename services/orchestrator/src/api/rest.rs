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
//!
//! A submission's submitter (whose turn it takes in the run queue) is its `Authorization:
//! Bearer TOKEN` header when sent, else its peer address, which axum knows only when the router
//! is served with `into_make_service_with_connect_info::<SocketAddr>()`; else `anonymous`.
//! Ids in paths, page tokens, page sizes and picture sizes past their bounds are 400 naming
//! the field (`run_id: at most 128 bytes, got 300`), before any query.

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::net::SocketAddr;

use axum::Extension;
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{ConnectInfo, Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;
use tpmddn_core::runs::RunState;

use tpmddn_api::{ApiError, JsonBody, no_such_route};

use super::manager::RunManager;
use super::model::{RunList, RunView, SubmitRun, TrajectoryView};
use super::submitter::Submitter;
use crate::executor::NamedOption;

/// The OpenAPI 3 document of this API (`services/orchestrator/openapi.json`).
pub const OPENAPI_JSON: &str = include_str!("../../openapi.json");

/// The router of the episodes REST API over `manager`.
pub fn rest_router(manager: RunManager) -> Router {
    Router::new()
        .route("/v1/runs", post(submit).get(list))
        .route(
            "/v1/runs/{id}",
            get(get_run)
                .post(run_action)
                .fallback(run_method_not_allowed),
        )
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
        .fallback(no_such_route)
        .with_state(manager)
}

async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI_JSON)
}

/// Who sent a request: its `authorization: Bearer TOKEN` header, else its peer address (known
/// when the router is served with `into_make_service_with_connect_info::<SocketAddr>()`),
/// else anonymous.
fn submitter_of(
    headers: &HeaderMap,
    peer: Option<Extension<ConnectInfo<SocketAddr>>>,
) -> Submitter {
    Submitter::of(
        headers
            .get(header::AUTHORIZATION)
            .map(HeaderValue::as_bytes),
        peer.map(|Extension(ConnectInfo(addr))| addr.ip()),
    )
}

async fn submit(
    State(manager): State<RunManager>,
    peer: Option<Extension<ConnectInfo<SocketAddr>>>,
    headers: HeaderMap,
    JsonBody(body): JsonBody<SubmitRun>,
) -> Result<Json<RunView>, ApiError> {
    let submitter = submitter_of(&headers, peer);
    Ok(Json(manager.submit(body, &submitter).await?))
}

/// Longest `states` query of `GET /v1/runs`, bytes (every state name once, with commas).
const STATES_QUERY_BYTES: usize = 64;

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
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
    tpmddn_core::limits::check_len("states", &q.states, STATES_QUERY_BYTES)?;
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
    let Path(id) = path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
    Ok(Json(manager.get(&id, q.include_episodes).await?))
}

/// `POST /v1/runs/{id}:cancel` (Google-style custom method).
async fn run_action(
    State(manager): State<RunManager>,
    path: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let Path(id) = path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
    match id.strip_suffix(":cancel") {
        Some(run_id) => Ok(Json(manager.cancel(run_id).await?).into_response()),
        None => Ok(method_not_allowed(&id)),
    }
}

/// `/v1/runs/{id}` (GET) and `/v1/runs/{id}:cancel` (POST) share one route: a method the path
/// asked for does not serve is 405 with that path's own `Allow`.
fn method_not_allowed(id: &str) -> Response {
    let allow = if id.ends_with(":cancel") {
        "POST"
    } else {
        "GET,HEAD"
    };
    (
        axum::http::StatusCode::METHOD_NOT_ALLOWED,
        [(header::ALLOW, allow)],
    )
        .into_response()
}

async fn run_method_not_allowed(path: Result<Path<String>, PathRejection>) -> Response {
    match path {
        Ok(Path(id)) => method_not_allowed(&id),
        Err(e) => ApiError::bad_request("path", e.body_text()).into_response(),
    }
}

async fn cancel(
    State(manager): State<RunManager>,
    path: Result<Path<String>, PathRejection>,
) -> Result<Json<RunView>, ApiError> {
    let Path(id) = path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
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
    let Path(id) = path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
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
    let Path((id, episode_id, repeat)) =
        path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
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
    let Path((id, episode_id, repeat)) =
        path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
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
