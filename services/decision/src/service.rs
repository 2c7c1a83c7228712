//! [`DecisionService`]: the decision modules as one service over named backends. It picks the
//! backend a request names (or the default), fills a missing episode context from the memory
//! bank, checks the request, and — when configured — answers from a fallback backend when the
//! chosen one fails for a reason on its side (unreachable, timed out, garbage), marking
//! `fallback_used`.

use std::collections::BTreeMap;
use std::sync::Arc;

use async_trait::async_trait;
use tpmddn_core::decision::{
    BreakLlm, BreakRequest, Decomposition, EMBEDDED_BACKEND, EpisodeContextSource, LocateAnswer,
    LocateLlm, LocateRequest, Reasoner, ReasonerSpec, ReasonerUsage, StatusAnswer, StatusMllm,
    StatusRequest,
};
use tpmddn_core::{CoreError, ErrorKind};

/// Longest instruction accepted, bytes.
pub const MAX_INSTRUCTION_BYTES: usize = 16 * 1024;

/// Other names accepted for backends (`heuristic` is the contract's name of the embedded one).
const ALIASES: [(&str, &str); 2] = [("heuristic", EMBEDDED_BACKEND), ("default", "")];

/// The decision modules over named backends.
#[derive(Clone)]
pub struct DecisionService {
    backends: BTreeMap<String, Arc<dyn Reasoner>>,
    default_backend: String,
    fallback: Option<String>,
    contexts: Option<Arc<dyn EpisodeContextSource>>,
}

impl std::fmt::Debug for DecisionService {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DecisionService")
            .field("backends", &self.backends.keys().collect::<Vec<_>>())
            .field("default_backend", &self.default_backend)
            .field("fallback", &self.fallback)
            .field("contexts", &self.contexts.is_some())
            .finish()
    }
}

impl DecisionService {
    /// A service whose only (and default) backend is `backend`, named `name`.
    pub fn new(name: impl Into<String>, backend: Arc<dyn Reasoner>) -> Self {
        let name = name.into();
        let mut backends = BTreeMap::new();
        backends.insert(name.clone(), backend);
        DecisionService {
            backends,
            default_backend: name,
            fallback: None,
            contexts: None,
        }
    }

    /// Adds (or replaces) the backend `name`.
    pub fn with_backend(mut self, name: impl Into<String>, backend: Arc<dyn Reasoner>) -> Self {
        self.backends.insert(name.into(), backend);
        self
    }

    /// Makes `name` the default backend; `InvalidArgument` when there is no such backend.
    pub fn with_default(mut self, name: &str) -> Result<Self, CoreError> {
        let name = self.resolve_name(name)?;
        self.default_backend = name;
        Ok(self)
    }

    /// Answers from backend `name` when the chosen one fails on its side; `InvalidArgument`
    /// when there is no such backend.
    pub fn with_fallback(mut self, name: &str) -> Result<Self, CoreError> {
        let name = self.resolve_name(name)?;
        self.fallback = Some(name);
        Ok(self)
    }

    /// Reads contexts from `source` when a request carries none.
    pub fn with_context_source(mut self, source: Arc<dyn EpisodeContextSource>) -> Self {
        self.contexts = Some(source);
        self
    }

    /// The backend names, sorted.
    pub fn backend_names(&self) -> Vec<String> {
        self.backends.keys().cloned().collect()
    }

    /// The default backend's name.
    pub fn default_backend(&self) -> &str {
        &self.default_backend
    }

    fn resolve_name(&self, name: &str) -> Result<String, CoreError> {
        let name = name.trim();
        let name = ALIASES
            .iter()
            .find(|(alias, _)| alias.eq_ignore_ascii_case(name))
            .map_or(name, |(_, real)| real);
        if name.is_empty() {
            return Ok(self.default_backend.clone());
        }
        self.backends
            .keys()
            .find(|k| k.eq_ignore_ascii_case(name))
            .cloned()
            .ok_or_else(|| {
                CoreError::invalid_argument(format!(
                    "unknown reasoner backend {name:?}; configured: {}",
                    self.backend_names().join(", ")
                ))
            })
    }

    fn backend(&self, spec: &ReasonerSpec) -> Result<(String, Arc<dyn Reasoner>), CoreError> {
        let name = self.resolve_name(&spec.backend)?;
        let backend = self
            .backends
            .get(&name)
            .cloned()
            .ok_or_else(|| CoreError::internal(format!("backend {name} vanished")))?;
        Ok((name, backend))
    }

    /// `call` on `chosen` (a backend and its name) with `request`; when that fails for a
    /// reason the fallback covers, `call` on the fallback with `request` under the
    /// fallback's own spec (`reasoner` reaches the request's), the answer marked
    /// `fallback_used` (`usage` reaches the answer's).
    async fn answer<Q, A, Fut>(
        &self,
        chosen: (String, Arc<dyn Reasoner>),
        mut request: Q,
        reasoner: impl Fn(&mut Q) -> &mut ReasonerSpec + Send + Sync,
        call: impl Fn(Arc<dyn Reasoner>, Q) -> Fut + Send + Sync,
        usage: impl Fn(&mut A) -> &mut ReasonerUsage + Send + Sync,
    ) -> Result<A, CoreError>
    where
        Q: Clone + Send,
        A: Send,
        Fut: std::future::Future<Output = Result<A, CoreError>> + Send,
    {
        let (name, backend) = chosen;
        let first = call(backend, request.clone()).await;
        let Some(fallback) = first
            .as_ref()
            .err()
            .and_then(|e| self.fallback_for(&name, e))
        else {
            return first;
        };
        let spec = reasoner(&mut request);
        *spec = fallback_spec(spec);
        let mut answer = call(fallback, request).await?;
        usage(&mut answer).fallback_used = true;
        Ok(answer)
    }

    /// The fallback to use after `error` from backend `used`, if any.
    fn fallback_for(&self, used: &str, error: &CoreError) -> Option<Arc<dyn Reasoner>> {
        let name = self.fallback.as_deref()?;
        if name == used || error.kind.is_client_error() {
            return None;
        }
        tracing::warn!(backend = used, fallback = name, error = %error.message, "reasoner failed; using the fallback");
        self.backends.get(name).cloned()
    }

    async fn context(
        &self,
        episode_id: &str,
        given: Option<tpmddn_core::decision::EpisodeContext>,
    ) -> Result<tpmddn_core::decision::EpisodeContext, CoreError> {
        if let Some(c) = given {
            return Ok(c);
        }
        match &self.contexts {
            Some(source) if !episode_id.is_empty() => source.episode_context(episode_id).await,
            Some(_) => Err(CoreError::invalid_argument(
                "the request carries neither a context nor an episode id",
            )),
            None => Err(CoreError::new(
                ErrorKind::FailedPrecondition,
                "the request carries no episode context and this decision service has no memory bank to read it from",
            )),
        }
    }
}

/// The spec for the fallback: the fallback's own model and settings.
fn fallback_spec(spec: &ReasonerSpec) -> ReasonerSpec {
    ReasonerSpec {
        backend: String::new(),
        model: String::new(),
        temperature: None,
        seed: spec.seed,
    }
}

#[async_trait]
impl BreakLlm for DecisionService {
    async fn decompose(&self, request: BreakRequest) -> Result<Decomposition, CoreError> {
        if request.instruction.trim().is_empty() {
            return Err(CoreError::invalid_argument("instruction is empty"));
        }
        if request.instruction.len() > MAX_INSTRUCTION_BYTES {
            return Err(CoreError::invalid_argument(format!(
                "instruction is {} bytes; at most {MAX_INSTRUCTION_BYTES} are accepted",
                request.instruction.len()
            )));
        }
        let chosen = self.backend(&request.reasoner)?;
        self.answer(
            chosen,
            request,
            |r| &mut r.reasoner,
            |b, r| async move { b.decompose(r).await },
            |a| &mut a.usage,
        )
        .await
    }
}

#[async_trait]
impl LocateLlm for DecisionService {
    async fn locate(&self, mut request: LocateRequest) -> Result<LocateAnswer, CoreError> {
        let chosen = self.backend(&request.reasoner)?;
        request.context = Some(
            self.context(&request.episode_id, request.context.take())
                .await?,
        );
        self.answer(
            chosen,
            request,
            |r| &mut r.reasoner,
            |b, r| async move { b.locate(r).await },
            |a| &mut a.usage,
        )
        .await
    }
}

#[async_trait]
impl StatusMllm for DecisionService {
    async fn update_status(&self, mut request: StatusRequest) -> Result<StatusAnswer, CoreError> {
        let chosen = self.backend(&request.reasoner)?;
        request.context = Some(
            self.context(&request.episode_id, request.context.take())
                .await?,
        );
        self.answer(
            chosen,
            request,
            |r| &mut r.reasoner,
            |b, r| async move { b.update_status(r).await },
            |a| &mut a.usage,
        )
        .await
    }
}
