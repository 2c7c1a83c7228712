//! The leaderboard over HTTP (axum): the REST API and a server-rendered web page. Bodies are
//! the [`crate::model`] types in JSON (field names as in `leaderboard.proto`); errors are
//! `{"code": KIND, "message": TEXT}` with the HTTP status of the core error table
//! ([`tpmddn_core::ErrorKind::mapping`]), as in the episodes API.
//!
//! | Method | Path | |
//! |---|---|---|
//! | POST | `/v1/submissions` | submit ([`SubmitSubmission`]); returns it pending |
//! | GET | `/v1/submissions/{id}?include_episodes=true` | a submission, its scores and records |
//! | GET | `/v1/leaderboard/{split}?rank_by=sr&page_size=N&page_token=T` | ranked entries |
//! | GET | `/openapi.json` | the OpenAPI 3 description of all this |
//! | GET | `/?rank_by=sr` | the web page: every split's ranked table |

use std::fmt::Write as _;

use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{Html, IntoResponse};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use tpmddn_api::{ApiError, JsonBody, no_such_route};
use tpmddn_core::leaderboard::{MAX_LEADERBOARD_PAGE_SIZE, RankBy};

use crate::model::{LeaderboardView, SubmissionView, SubmitSubmission};
use crate::service::LeaderboardService;

/// The OpenAPI 3 document of this API (`services/leaderboard/openapi.json`).
pub const OPENAPI_JSON: &str = include_str!("../openapi.json");

/// The router of the leaderboard's REST API and web page over `service`.
pub fn rest_router(service: LeaderboardService) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/v1/submissions", post(submit))
        .route("/v1/submissions/{id}", get(get_submission))
        .route("/v1/leaderboard/{split}", get(leaderboard))
        .route("/openapi.json", get(openapi))
        .fallback(no_such_route)
        .with_state(service)
}

async fn openapi() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], OPENAPI_JSON)
}

async fn submit(
    State(service): State<LeaderboardService>,
    JsonBody(body): JsonBody<SubmitSubmission>,
) -> Result<Json<SubmissionView>, ApiError> {
    Ok(Json(service.submit(body.to_request()?).await?))
}

/// Query of `GET /v1/submissions/{id}`.
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct GetQuery {
    include_episodes: bool,
}

async fn get_submission(
    State(service): State<LeaderboardService>,
    path: Result<Path<String>, PathRejection>,
    query: Result<Query<GetQuery>, QueryRejection>,
) -> Result<Json<SubmissionView>, ApiError> {
    let Path(id) = path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
    Ok(Json(service.get(&id, q.include_episodes).await?))
}

/// Query of `GET /v1/leaderboard/{split}` (and of the page's `rank_by`).
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct ListQuery {
    rank_by: String,
    page_size: u32,
    page_token: String,
}

async fn leaderboard(
    State(service): State<LeaderboardService>,
    path: Result<Path<String>, PathRejection>,
    query: Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<LeaderboardView>, ApiError> {
    let Path(split) = path.map_err(|e| ApiError::bad_request("path", e.body_text()))?;
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
    let rank_by: RankBy = q.rank_by.parse()?;
    Ok(Json(
        service
            .leaderboard(&split, rank_by, q.page_size, &q.page_token)
            .await?,
    ))
}

async fn page(
    State(service): State<LeaderboardService>,
    query: Result<Query<ListQuery>, QueryRejection>,
) -> Result<Html<String>, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::bad_request("query", e.body_text()))?;
    let rank_by: RankBy = q.rank_by.parse()?;
    let mut boards = Vec::new();
    for split in service.splits() {
        boards.push(
            service
                .leaderboard(&split, rank_by, MAX_LEADERBOARD_PAGE_SIZE, "")
                .await?,
        );
    }
    Ok(Html(render_page(&boards, rank_by)))
}

/// `text` with HTML's special characters escaped.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn check(b: bool) -> &'static str {
    if b { "✓" } else { "✗" }
}

/// A rate in [0, 1] as a percentage with two decimals.
fn percent(v: f64) -> String {
    format!("{:.2}", v * 100.0)
}

/// The web page: one ranked table per split (the paper's Table 1 columns STL, ISR, SR, ISPL,
/// with the declared columns and the submission time).
pub fn render_page(boards: &[LeaderboardView], rank_by: RankBy) -> String {
    let mut html = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>TP-MDDN leaderboard</title>\n<style>\n\
         body { font-family: sans-serif; margin: 2em; color: #222; }\n\
         table { border-collapse: collapse; margin-bottom: 2em; }\n\
         th, td { border: 1px solid #bbb; padding: 0.3em 0.6em; }\n\
         th { background: #eee; }\n\
         td.num { text-align: right; font-variant-numeric: tabular-nums; }\n\
         td.flag { text-align: center; }\n\
         </style>\n</head>\n<body>\n<h1>TP-MDDN leaderboard</h1>\n",
    );
    let _ = writeln!(
        html,
        "<p>Every submission is scored by replaying its actions in the simulator \
         (<a href=\"/openapi.json\">API</a>). Ranked by {} (descending; ties by ISPL, then the \
         earlier submission); rank by \
         <a href=\"/?rank_by=sr\">SR</a>, <a href=\"/?rank_by=isr\">ISR</a>, \
         <a href=\"/?rank_by=ispl\">ISPL</a>. SR, ISR and ISPL are percentages; STL is in \
         steps (mean steps of the fully successful episodes).</p>",
        rank_by.as_str().to_uppercase()
    );
    for board in boards {
        let _ = writeln!(html, "<h2>Split {}</h2>", escape(&board.split));
        if board.entries.is_empty() {
            html.push_str("<p>No scored submissions yet.</p>\n");
            continue;
        }
        html.push_str(
            "<table>\n<thead><tr><th>Rank</th><th>Participant</th><th>Method</th>\
             <th>Zero-shot</th><th>Large-model inference</th><th>Explicit history</th>\
             <th>STL</th><th>ISR</th><th>SR</th><th>ISPL</th><th>Submitted</th></tr></thead>\n\
             <tbody>\n",
        );
        for e in &board.entries {
            let s = &e.submission;
            let (stl, isr, sr, ispl) = match &s.metrics {
                Some(m) => (
                    m.stl.map_or_else(|| "-".to_string(), |v| format!("{v:.2}")),
                    percent(m.isr),
                    percent(m.sr),
                    percent(m.ispl),
                ),
                None => ("-".into(), "-".into(), "-".into(), "-".into()),
            };
            let _ = writeln!(
                html,
                "<tr><td class=\"num\">{}</td><td>{}</td><td title=\"{}\">{}</td>\
                 <td class=\"flag\">{}</td><td class=\"flag\">{}</td><td class=\"flag\">{}</td>\
                 <td class=\"num\">{stl}</td><td class=\"num\">{isr}</td>\
                 <td class=\"num\">{sr}</td><td class=\"num\">{ispl}</td><td>{}</td></tr>",
                e.rank,
                escape(&s.participant),
                escape(&s.description),
                escape(&s.method),
                check(s.zero_shot),
                check(s.large_model_inference),
                check(s.explicit_history),
                escape(&s.submitted_at),
            );
        }
        html.push_str("</tbody>\n</table>\n");
        if !board.next_page_token.is_empty() {
            let _ = writeln!(
                html,
                "<p>Showing the first {} entries; the API lists the rest.</p>",
                board.entries.len()
            );
        }
    }
    html.push_str("</body>\n</html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_escapes_what_participants_write() {
        assert_eq!(
            escape("<b>\"a\" & 'b'</b>"),
            "&lt;b&gt;&quot;a&quot; &amp; &#39;b&#39;&lt;/b&gt;"
        );
        let html = render_page(
            &[LeaderboardView {
                split: "val".into(),
                rank_by: RankBy::Sr,
                entries: Vec::new(),
                next_page_token: String::new(),
            }],
            RankBy::Sr,
        );
        assert!(html.contains("<h2>Split val</h2>"));
        assert!(html.contains("No scored submissions yet."));
    }
}
