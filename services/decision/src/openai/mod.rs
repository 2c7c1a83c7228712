//! The OpenAI-compatible backend: chat completions over HTTP (vLLM, Ollama, llama.cpp's
//! server, DeepSeek, GPT-4o...).
//!
//! Every call: the prompt (a versioned file) is rendered, looked up in the response cache
//! (same request, no second call), then sent with a per-call timeout under a concurrency
//! limit. Transport errors, timeouts, HTTP 5xx and 429 are retried with exponential backoff;
//! an answer that is not valid JSON or fails the schema checks is retried with the reason sent
//! back to the model. After `max_retries` retries the call fails with a typed error
//! ([`DecisionError::Timeout`], [`DecisionError::Unreachable`], [`DecisionError::Http`],
//! [`DecisionError::BadAnswer`]); other 4xx answers are not retried. Every attempt is written
//! to the call log; calls and tokens are counted.
//!
//! One file a concern: the configuration, the backend and its call loop (cache, retries,
//! records) here; one HTTP attempt in `transport`; the three ports in `ports`.

mod ports;
mod transport;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use tokio::sync::Semaphore;
use tpmddn_core::decision::{CallLog, ReasonerCall, ReasonerSpec, ReasonerUsage, ResponseCache};

use crate::error::DecisionError;
use crate::prompts::Prompt;
use crate::store::now_ms;

pub use ports::{frame_data_url, frame_png};
use transport::{Failure, final_error};

/// The backend's name in [`ReasonerSpec::backend`] and usage reports.
pub const BACKEND_NAME: &str = "openai";

/// The environment variable holding the API key, by default.
pub const DEFAULT_API_KEY_ENV: &str = "OPENAI_API_KEY";

/// How the backend talks to its endpoint.
#[derive(Clone, PartialEq)]
pub struct OpenAiConfig {
    /// The API base URL, up to and including the version (`http://127.0.0.1:8000/v1`,
    /// `https://api.deepseek.com/v1`); `/chat/completions` is appended.
    pub base_url: String,
    /// The model name sent when the request does not name one.
    pub model: String,
    /// The environment variable that holds the API key (read once, at construction; no key:
    /// no `Authorization` header, as local servers expect).
    pub api_key_env: String,
    /// Time allowed for one HTTP call, connection to last byte.
    pub timeout: Duration,
    /// Retries after the first attempt (so at most `max_retries + 1` attempts).
    pub max_retries: u32,
    /// Wait before the first retry; doubled for each further retry.
    pub backoff: Duration,
    /// Longest wait between attempts.
    pub max_backoff: Duration,
    /// Most HTTP calls in flight at once (across all roles).
    pub max_concurrency: usize,
    /// Sampling temperature when the request gives none.
    pub temperature: f64,
    /// `max_tokens` sent with every call; `None`: the server's default.
    pub max_tokens: Option<u32>,
    /// Ask for JSON output (`response_format: {"type": "json_object"}`).
    pub json_mode: bool,
    /// Send the frame as an image to StatusMLLM (off for text-only models: the detections are
    /// always sent as text).
    pub send_images: bool,
    /// The success distance stated to StatusMLLM, metres (the benchmark's 1.5 m).
    pub success_distance_m: f64,
    /// `n_tolerance` for the loop-avoidance prompt.
    pub n_tolerance: u32,
    /// The object types BreakLLM may name.
    pub object_types: Vec<String>,
}

impl std::fmt::Debug for OpenAiConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenAiConfig")
            .field("base_url", &self.base_url)
            .field("model", &self.model)
            .field("api_key_env", &self.api_key_env)
            .field("timeout", &self.timeout)
            .field("max_retries", &self.max_retries)
            .field("max_concurrency", &self.max_concurrency)
            .finish_non_exhaustive()
    }
}

impl OpenAiConfig {
    /// A configuration for `model` at `base_url` with the defaults: key from
    /// `OPENAI_API_KEY`, 60 s a call, 3 retries from 0.5 s backoff (at most 8 s), 4 calls in
    /// flight, temperature 0, JSON mode, images on, 1.5 m, `n_tolerance` 2, the 109 types.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        OpenAiConfig {
            base_url: base_url.into(),
            model: model.into(),
            api_key_env: DEFAULT_API_KEY_ENV.to_string(),
            timeout: Duration::from_secs(60),
            max_retries: 3,
            backoff: Duration::from_millis(500),
            max_backoff: Duration::from_secs(8),
            max_concurrency: 4,
            temperature: 0.0,
            max_tokens: Some(1024),
            json_mode: true,
            send_images: true,
            success_distance_m: 1.5,
            n_tolerance: tpmddn_core::decision::N_TOLERANCE,
            object_types: crate::knowledge::builtin_knowledge()
                .map(|k| k.into_iter().map(|o| o.object_type).collect())
                .unwrap_or_default(),
        }
    }

    /// The chat completions URL.
    pub fn completions_url(&self) -> String {
        format!("{}/chat/completions", self.base_url.trim_end_matches('/'))
    }
}

/// Counters of everything the backend did since it was built.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UsageTotals {
    /// HTTP calls made.
    pub calls: u64,
    /// Calls that failed or whose answer was rejected.
    pub failed_calls: u64,
    /// Answers served from the cache (no call).
    pub cache_hits: u64,
    /// Prompt tokens reported by the server.
    pub prompt_tokens: u64,
    /// Completion tokens reported by the server.
    pub completion_tokens: u64,
    /// Wall time in calls, seconds.
    pub latency_s: f64,
}

#[derive(Debug, Default)]
struct Counters {
    calls: AtomicU64,
    failed: AtomicU64,
    cache_hits: AtomicU64,
    prompt_tokens: AtomicU64,
    completion_tokens: AtomicU64,
    latency_us: AtomicU64,
}

/// The OpenAI-compatible chat-completions backend; implements the three decision ports.
pub struct OpenAiBackend {
    config: OpenAiConfig,
    api_key: Option<String>,
    http: reqwest::Client,
    limit: Arc<Semaphore>,
    cache: Arc<dyn ResponseCache>,
    log: Arc<dyn CallLog>,
    counters: Counters,
}

impl std::fmt::Debug for OpenAiBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenAiBackend")
            .field("config", &self.config)
            .field("api_key", &self.api_key.as_ref().map(|_| "<set>"))
            .finish_non_exhaustive()
    }
}

/// Who is calling, for records.
struct CallMeta<'a> {
    episode_id: &'a str,
    step: u32,
    prompt: Prompt,
}

impl OpenAiBackend {
    /// A backend with `config`, caching answers in `cache` and recording calls in `log`. Reads
    /// the API key from `config.api_key_env` now. `Config` error for a URL that is not http(s)
    /// or a zero concurrency.
    pub fn new(
        config: OpenAiConfig,
        cache: Arc<dyn ResponseCache>,
        log: Arc<dyn CallLog>,
    ) -> Result<Self, DecisionError> {
        let url = config.completions_url();
        if !(url.starts_with("http://") || url.starts_with("https://")) {
            return Err(DecisionError::Config(format!(
                "base URL {:?} must start with http:// or https://",
                config.base_url
            )));
        }
        if config.max_concurrency == 0 {
            return Err(DecisionError::Config(
                "max_concurrency must be at least 1".into(),
            ));
        }
        if config.model.trim().is_empty() {
            return Err(DecisionError::Config("the model name is empty".into()));
        }
        // reqwest is built with rustls but no crypto provider: install ring's (a no-op when the
        // process already installed one).
        // (ring's provider is deprecated only for lacking post-quantum key exchange; it builds
        // without the C toolchain aws-lc-rs needs.)
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
        let http = reqwest::Client::builder()
            .connect_timeout(config.timeout.min(Duration::from_secs(10)))
            .build()
            .map_err(|e| DecisionError::Config(format!("building the HTTP client: {e}")))?;
        let api_key = std::env::var(&config.api_key_env)
            .ok()
            .filter(|k| !k.trim().is_empty());
        Ok(OpenAiBackend {
            limit: Arc::new(Semaphore::new(config.max_concurrency)),
            config,
            api_key,
            http,
            cache,
            log,
            counters: Counters::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &OpenAiConfig {
        &self.config
    }

    /// What the backend has done since it was built.
    pub fn totals(&self) -> UsageTotals {
        let c = &self.counters;
        UsageTotals {
            calls: c.calls.load(Ordering::Relaxed),
            failed_calls: c.failed.load(Ordering::Relaxed),
            cache_hits: c.cache_hits.load(Ordering::Relaxed),
            prompt_tokens: c.prompt_tokens.load(Ordering::Relaxed),
            completion_tokens: c.completion_tokens.load(Ordering::Relaxed),
            latency_s: c.latency_us.load(Ordering::Relaxed) as f64 / 1e6,
        }
    }

    /// The request body for `messages` under `spec`.
    fn body(&self, spec: &ReasonerSpec, messages: Vec<Value>) -> (String, Value) {
        let model = if spec.model.trim().is_empty() {
            self.config.model.clone()
        } else {
            spec.model.clone()
        };
        let mut body = json!({
            "model": model,
            "messages": messages,
            "temperature": spec.temperature.unwrap_or(self.config.temperature),
        });
        if let Some(seed) = spec.seed {
            body["seed"] = json!(seed);
        }
        if let Some(max) = self.config.max_tokens {
            body["max_tokens"] = json!(max);
        }
        if self.config.json_mode {
            body["response_format"] = json!({"type": "json_object"});
        }
        (model, body)
    }

    /// Runs one chat completion to a validated answer (see the module docs).
    async fn complete<T>(
        &self,
        meta: CallMeta<'_>,
        spec: &ReasonerSpec,
        messages: Vec<Value>,
        validate: impl Fn(&str) -> Result<T, String>,
    ) -> Result<(T, ReasonerUsage), DecisionError> {
        let url = self.config.completions_url();
        let (model, mut body) = self.body(spec, messages);
        let body_text = body.to_string();
        let key = cache_key(&url, meta.prompt.version, &body_text);
        let logged_request = redact_images(&body).to_string();
        let mut usage = ReasonerUsage {
            backend: BACKEND_NAME.to_string(),
            model: model.clone(),
            ..ReasonerUsage::default()
        };
        let record = |attempt: u32,
                      answer: Option<String>,
                      error: Option<(&DecisionError, String)>,
                      cached: bool,
                      tokens: (u64, u64),
                      latency: f64| ReasonerCall {
            episode_id: meta.episode_id.to_string(),
            step: meta.step,
            role: meta.prompt.role,
            backend: BACKEND_NAME.to_string(),
            model: model.clone(),
            prompt_version: meta.prompt.version.to_string(),
            request: logged_request.clone(),
            answer,
            error_kind: error.as_ref().map(|(e, _)| e.kind().to_string()),
            error: error.map(|(_, m)| m),
            attempt,
            cached,
            prompt_tokens: tokens.0,
            completion_tokens: tokens.1,
            latency_s: latency,
            unix_ms: now_ms(),
        };

        match self.cache.get(&key).await {
            Ok(Some(content)) => match validate(&content) {
                Ok(value) => {
                    self.counters.cache_hits.fetch_add(1, Ordering::Relaxed);
                    self.log_call(record(0, Some(content), None, true, (0, 0), 0.0))
                        .await;
                    return Ok((value, usage));
                }
                Err(e) => {
                    tracing::warn!(error = %e, "cached answer no longer validates; calling the model")
                }
            },
            Ok(None) => {}
            Err(e) => {
                tracing::warn!(error = %e.message, "response cache unavailable; calling the model")
            }
        }

        let attempts = self.config.max_retries + 1;
        let mut last = Failure::Bad("no attempt made".into());
        for attempt in 1..=attempts {
            if attempt > 1 {
                tokio::time::sleep(self.backoff(attempt - 1)).await;
            }
            let started = Instant::now();
            let outcome = self.send(&url, &body).await;
            let latency = started.elapsed();
            self.counters.calls.fetch_add(1, Ordering::Relaxed);
            self.counters
                .latency_us
                .fetch_add(latency.as_micros() as u64, Ordering::Relaxed);
            usage.calls += 1;
            usage.latency_s += latency.as_secs_f64();
            let (failure, answer, tokens) = match outcome {
                Ok((content, tokens)) => {
                    usage.prompt_tokens += tokens.0;
                    usage.completion_tokens += tokens.1;
                    self.counters
                        .prompt_tokens
                        .fetch_add(tokens.0, Ordering::Relaxed);
                    self.counters
                        .completion_tokens
                        .fetch_add(tokens.1, Ordering::Relaxed);
                    match validate(&content) {
                        Ok(value) => {
                            if let Err(e) = self.cache.put(&key, &content).await {
                                tracing::warn!(error = %e.message, "cannot cache the answer");
                            }
                            self.log_call(record(
                                attempt,
                                Some(content),
                                None,
                                false,
                                tokens,
                                latency.as_secs_f64(),
                            ))
                            .await;
                            return Ok((value, usage));
                        }
                        Err(problem) => {
                            // Tell the model what was wrong on the next attempt.
                            if let Some(msgs) = body["messages"].as_array_mut() {
                                msgs.push(json!({"role": "assistant", "content": content.clone()}));
                                msgs.push(json!({"role": "user", "content": format!(
                                    "Your answer was rejected: {problem}. Answer again with only the JSON object."
                                )}));
                            }
                            (Failure::Bad(problem), Some(content), tokens)
                        }
                    }
                }
                Err(f) => (f, None, (0, 0)),
            };
            usage.failed_calls += 1;
            self.counters.failed.fetch_add(1, Ordering::Relaxed);
            let error = final_error(&failure, &url, attempt, self.config.timeout);
            let message = error.to_string();
            tracing::debug!(attempt, error = %message, "reasoner attempt failed");
            self.log_call(record(
                attempt,
                answer,
                Some((&error, message)),
                false,
                tokens,
                latency.as_secs_f64(),
            ))
            .await;
            let retryable = match &failure {
                Failure::Http(status, _) => *status >= 500 || *status == 429 || *status == 408,
                _ => true,
            };
            last = failure;
            if !retryable {
                return Err(error);
            }
        }
        Err(final_error(&last, &url, attempts, self.config.timeout))
    }

    /// The wait before retry `retry` (1 for the first).
    fn backoff(&self, retry: u32) -> Duration {
        let factor = 2u32.saturating_pow(retry.saturating_sub(1).min(16));
        self.config
            .backoff
            .saturating_mul(factor)
            .min(self.config.max_backoff)
    }

    async fn log_call(&self, call: ReasonerCall) {
        if let Err(e) = self.log.record(call).await {
            tracing::warn!(error = %e.message, "cannot record the reasoner call");
        }
    }
}

/// The cache key of a request: SHA-256 of the endpoint, the prompt version and the body
/// (model, messages, sampling settings), hex.
pub fn cache_key(url: &str, prompt_version: &str, body: &str) -> String {
    let mut h = Sha256::new();
    for part in [BACKEND_NAME, url, prompt_version, body] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part.as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// `body` with every `data:` image URL replaced by a short placeholder (for the call log).
fn redact_images(body: &Value) -> Value {
    match body {
        Value::String(s) if s.starts_with("data:image/") => {
            let digest = Sha256::digest(s.as_bytes());
            let hex: String = digest.iter().take(8).map(|b| format!("{b:02x}")).collect();
            Value::String(format!("<{} base64 bytes, sha256 {hex}…>", s.len()))
        }
        Value::Array(a) => Value::Array(a.iter().map(redact_images).collect()),
        Value::Object(o) => Value::Object(
            o.iter()
                .map(|(k, v)| (k.clone(), redact_images(v)))
                .collect(),
        ),
        other => other.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_up_to_the_cap() {
        let mut c = OpenAiConfig::new("http://127.0.0.1:1/v1", "m");
        c.backoff = Duration::from_millis(100);
        c.max_backoff = Duration::from_millis(350);
        let b = OpenAiBackend::new(
            c,
            Arc::new(crate::store::NoCache),
            Arc::new(crate::store::InMemoryCallLog::default()),
        )
        .unwrap();
        assert_eq!(b.backoff(1), Duration::from_millis(100));
        assert_eq!(b.backoff(2), Duration::from_millis(200));
        assert_eq!(b.backoff(3), Duration::from_millis(350));
        assert_eq!(b.backoff(40), Duration::from_millis(350));
    }

    #[test]
    fn bad_configurations_are_rejected() {
        let log: Arc<dyn CallLog> = Arc::new(crate::store::InMemoryCallLog::default());
        let cache: Arc<dyn ResponseCache> = Arc::new(crate::store::NoCache);
        let err = OpenAiBackend::new(
            OpenAiConfig::new("ftp://x", "m"),
            cache.clone(),
            log.clone(),
        )
        .unwrap_err();
        assert!(matches!(err, DecisionError::Config(_)));
        let mut c = OpenAiConfig::new("http://x/v1", "m");
        c.max_concurrency = 0;
        assert!(OpenAiBackend::new(c, cache, log).is_err());
    }

    #[test]
    fn images_are_redacted_in_logs_and_keys_are_stable() {
        let v = json!({"messages": [{"content": [{"image_url": {"url": "data:image/png;base64,AAAA"}}]}]});
        let r = redact_images(&v).to_string();
        assert!(!r.contains("AAAA"), "{r}");
        assert_eq!(cache_key("u", "p", "b"), cache_key("u", "p", "b"));
        assert_ne!(cache_key("u", "p", "b"), cache_key("u", "p", "c"));
        assert_eq!(cache_key("u", "p", "b").len(), 64);
    }
}
