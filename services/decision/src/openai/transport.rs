//! One HTTP attempt and its failures: the request under the concurrency limit and timeout,
//! the size-capped body, the answer's content and tokens, and the typed error of a failure.

use std::time::Duration;

use serde_json::Value;

use crate::error::DecisionError;

use super::OpenAiBackend;

/// Largest response body read, bytes.
const MAX_BODY_BYTES: usize = 4 * 1024 * 1024;

/// One failed attempt, kept to build the final error.
pub(super) enum Failure {
    Timeout,
    Unreachable(String),
    Http(u16, String),
    Bad(String),
}

impl OpenAiBackend {
    /// One HTTP attempt: the answer's content and (prompt, completion) tokens.
    pub(super) async fn send(
        &self,
        url: &str,
        body: &Value,
    ) -> Result<(String, (u64, u64)), Failure> {
        let _permit = self
            .limit
            .acquire()
            .await
            .map_err(|_| Failure::Unreachable("the backend is shutting down".into()))?;
        let mut request = self.http.post(url).json(body).timeout(self.config.timeout);
        if let Some(key) = &self.api_key {
            request = request.bearer_auth(key);
        }
        let exchange = async {
            let response = request.send().await.map_err(transport_failure)?;
            let status = response.status().as_u16();
            let bytes = read_limited(response).await?;
            Ok::<_, Failure>((status, bytes))
        };
        // reqwest's timeout covers the exchange; this outer one also bounds a stalled body.
        let (status, bytes) =
            match tokio::time::timeout(self.config.timeout + Duration::from_millis(250), exchange)
                .await
            {
                Ok(r) => r?,
                Err(_) => return Err(Failure::Timeout),
            };
        let text = String::from_utf8_lossy(&bytes).into_owned();
        if !(200..300).contains(&status) {
            return Err(Failure::Http(status, excerpt(&text, 300)));
        }
        let value: Value = serde_json::from_str(&text).map_err(|e| {
            Failure::Bad(format!(
                "the server's response is not JSON ({e}): {}",
                excerpt(&text, 200)
            ))
        })?;
        let content = value["choices"][0]["message"]["content"]
            .as_str()
            .ok_or_else(|| {
                Failure::Bad(format!(
                    "the response has no choices[0].message.content: {}",
                    excerpt(&text, 200)
                ))
            })?
            .to_string();
        let tokens = (
            value["usage"]["prompt_tokens"].as_u64().unwrap_or(0),
            value["usage"]["completion_tokens"].as_u64().unwrap_or(0),
        );
        Ok((content, tokens))
    }
}

fn transport_failure(e: reqwest::Error) -> Failure {
    if e.is_timeout() {
        Failure::Timeout
    } else {
        let mut msg = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            msg.push_str(&format!(": {s}"));
            source = s.source();
        }
        Failure::Unreachable(msg)
    }
}

async fn read_limited(mut response: reqwest::Response) -> Result<Vec<u8>, Failure> {
    let mut out = Vec::new();
    while let Some(chunk) = response.chunk().await.map_err(transport_failure)? {
        if out.len() + chunk.len() > MAX_BODY_BYTES {
            return Err(Failure::Bad(format!(
                "the response is larger than {MAX_BODY_BYTES} bytes"
            )));
        }
        out.extend_from_slice(&chunk);
    }
    Ok(out)
}

pub(super) fn final_error(
    f: &Failure,
    url: &str,
    attempts: u32,
    timeout: Duration,
) -> DecisionError {
    match f {
        Failure::Timeout => DecisionError::Timeout {
            url: url.to_string(),
            attempts,
            timeout,
        },
        Failure::Unreachable(m) => DecisionError::Unreachable {
            url: url.to_string(),
            attempts,
            message: m.clone(),
        },
        Failure::Http(status, body) => DecisionError::Http {
            url: url.to_string(),
            status: *status,
            attempts,
            body: body.clone(),
        },
        Failure::Bad(m) => DecisionError::BadAnswer {
            attempts,
            message: m.clone(),
        },
    }
}

/// At most `max` bytes of `text` (on a char boundary), one line.
fn excerpt(text: &str, max: usize) -> String {
    let one_line: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if one_line.len() <= max {
        return one_line;
    }
    let mut end = max;
    while !one_line.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &one_line[..end])
}
