//! [`JsonBody`]: a JSON request body whose failures are answered as the APIs answer every
//! error, with an [`ErrorView`] body: 413 `ResourceExhausted` for a body over the server's
//! limit (whether or not it was sent with a length), 400 `InvalidArgument` naming what is
//! wrong otherwise.

use axum::Json;
use axum::extract::{FromRequest, Request};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::de::DeserializeOwned;
use tpmddn_core::ErrorKind;

use crate::{ApiError, ErrorView};

/// A request body of JSON `T`.
#[derive(Debug, Clone, PartialEq)]
pub struct JsonBody<T>(pub T);

/// The answer to a body over the limit.
pub fn payload_too_large(detail: &str) -> Response {
    (
        StatusCode::PAYLOAD_TOO_LARGE,
        Json(ErrorView::new(
            ErrorKind::ResourceExhausted,
            format!("request body: larger than this server takes ({detail})"),
        )),
    )
        .into_response()
}

impl<S, T> FromRequest<S> for JsonBody<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = Response;

    async fn from_request(request: Request, state: &S) -> Result<Self, Response> {
        match Json::<T>::from_request(request, state).await {
            Ok(Json(value)) => Ok(JsonBody(value)),
            Err(rejection) if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                Err(payload_too_large(&rejection.body_text()))
            }
            Err(rejection) => {
                Err(ApiError::bad_request("request body", rejection.body_text()).into_response())
            }
        }
    }
}

/// Gives a 413 answered by a layer (tower-http's body limit answers in plain text) the
/// APIs' JSON error body.
pub async fn json_payload_too_large(response: Response) -> Response {
    let is_json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v == HeaderValue::from_static("application/json"));
    if response.status() == StatusCode::PAYLOAD_TOO_LARGE && !is_json {
        return payload_too_large("its declared length is over the limit");
    }
    response
}
