//! Where reasoner calls and cached answers go: in memory (one-off runs, tests), or the memory
//! bank through its [`ReasonerMemory`] port, and an [`EpisodeContextSource`] over the memory
//! bank's ports.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

use async_trait::async_trait;
use tpmddn_core::CoreError;
use tpmddn_core::decision::{
    CallLog, DecisionRole, EpisodeContext, EpisodeContextSource, ReasonerCall, ResponseCache,
    Subtask,
};
use tpmddn_core::memory::{MemoryBank, ReasonerCallRecord, ReasonerMemory};

/// Milliseconds since the Unix epoch, now.
pub(crate) fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// Keeps every call in memory, in order (most `capacity`, oldest dropped first).
#[derive(Debug)]
pub struct InMemoryCallLog {
    calls: Mutex<Vec<ReasonerCall>>,
    capacity: usize,
}

impl Default for InMemoryCallLog {
    fn default() -> Self {
        Self::with_capacity(100_000)
    }
}

impl InMemoryCallLog {
    /// A log keeping at most `capacity` calls.
    pub fn with_capacity(capacity: usize) -> Self {
        InMemoryCallLog {
            calls: Mutex::new(Vec::new()),
            capacity: capacity.max(1),
        }
    }

    /// The calls recorded, oldest first.
    pub fn calls(&self) -> Vec<ReasonerCall> {
        self.calls.lock().map(|c| c.clone()).unwrap_or_default()
    }

    /// The number of calls recorded.
    pub fn len(&self) -> usize {
        self.calls.lock().map(|c| c.len()).unwrap_or(0)
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[async_trait]
impl CallLog for InMemoryCallLog {
    async fn record(&self, call: ReasonerCall) -> Result<(), CoreError> {
        let mut calls = self
            .calls
            .lock()
            .map_err(|_| CoreError::internal("call log lock poisoned"))?;
        if calls.len() >= self.capacity {
            calls.remove(0);
        }
        calls.push(call);
        Ok(())
    }
}

/// A cache in memory (most `capacity` answers; when full, it is cleared).
#[derive(Debug)]
pub struct InMemoryResponseCache {
    answers: Mutex<HashMap<String, String>>,
    capacity: usize,
}

impl Default for InMemoryResponseCache {
    fn default() -> Self {
        Self::with_capacity(10_000)
    }
}

impl InMemoryResponseCache {
    /// A cache holding at most `capacity` answers.
    pub fn with_capacity(capacity: usize) -> Self {
        InMemoryResponseCache {
            answers: Mutex::new(HashMap::new()),
            capacity: capacity.max(1),
        }
    }

    /// The number of answers held.
    pub fn len(&self) -> usize {
        self.answers.lock().map(|a| a.len()).unwrap_or(0)
    }

    /// Whether the cache is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[async_trait]
impl ResponseCache for InMemoryResponseCache {
    async fn get(&self, key: &str) -> Result<Option<String>, CoreError> {
        let answers = self
            .answers
            .lock()
            .map_err(|_| CoreError::internal("response cache lock poisoned"))?;
        Ok(answers.get(key).cloned())
    }

    async fn put(&self, key: &str, answer: &str) -> Result<(), CoreError> {
        let mut answers = self
            .answers
            .lock()
            .map_err(|_| CoreError::internal("response cache lock poisoned"))?;
        if answers.len() >= self.capacity && !answers.contains_key(key) {
            answers.clear();
        }
        answers.insert(key.to_string(), answer.to_string());
        Ok(())
    }
}

/// A cache that keeps nothing (every call goes to the model).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoCache;

#[async_trait]
impl ResponseCache for NoCache {
    async fn get(&self, _key: &str) -> Result<Option<String>, CoreError> {
        Ok(None)
    }
    async fn put(&self, _key: &str, _answer: &str) -> Result<(), CoreError> {
        Ok(())
    }
}

/// The paper's module name of a role (`BreakLLM`, `LocateLLM`, `StatusMLLM`).
pub fn module_name(role: DecisionRole) -> &'static str {
    match role {
        DecisionRole::Break => "BreakLLM",
        DecisionRole::Locate => "LocateLLM",
        DecisionRole::Status => "StatusMLLM",
    }
}

/// The memory bank as call log, response cache and context source: records go to
/// [`ReasonerMemory::record_reasoner_call`] (calls without an episode id are not recorded: the
/// bank keys calls by episode), answers to its cache, contexts are read from its episode,
/// object, target and trajectory memories.
#[derive(Debug, Clone)]
pub struct MemoryBankStore<M: ?Sized> {
    bank: std::sync::Arc<M>,
}

impl<M: ?Sized> MemoryBankStore<M> {
    /// The store over `bank`.
    pub fn new(bank: std::sync::Arc<M>) -> Self {
        MemoryBankStore { bank }
    }
}

#[async_trait]
impl<M: ReasonerMemory + ?Sized> CallLog for MemoryBankStore<M> {
    async fn record(&self, call: ReasonerCall) -> Result<(), CoreError> {
        if call.episode_id.is_empty() {
            return Ok(());
        }
        let header = format!(
            "# {} attempt {}{}\n",
            call.prompt_version,
            call.attempt,
            if call.cached { " (cached)" } else { "" }
        );
        let response = match (&call.answer, &call.error) {
            (Some(a), None) => a.clone(),
            (Some(a), Some(e)) => format!("{a}\n# rejected: {e}"),
            (None, Some(e)) => format!(
                "# error ({}): {e}",
                call.error_kind.as_deref().unwrap_or("Internal")
            ),
            (None, None) => String::new(),
        };
        let record = ReasonerCallRecord {
            module: module_name(call.role).to_string(),
            backend: call.backend,
            model: call.model,
            prompt: format!("{header}{}", call.request),
            response,
            prompt_tokens: call.prompt_tokens,
            completion_tokens: call.completion_tokens,
            latency_s: call.latency_s,
            step: call.step,
        };
        self.bank
            .record_reasoner_call(&call.episode_id, record)
            .await
            .map(|_| ())
    }
}

#[async_trait]
impl<M: ReasonerMemory + ?Sized> ResponseCache for MemoryBankStore<M> {
    async fn get(&self, key: &str) -> Result<Option<String>, CoreError> {
        self.bank.cached_answer(key).await
    }
    async fn put(&self, key: &str, answer: &str) -> Result<(), CoreError> {
        self.bank.cache_answer(key, answer).await
    }
}

#[async_trait]
impl<M: MemoryBank + ?Sized> EpisodeContextSource for MemoryBankStore<M> {
    async fn episode_context(&self, episode_id: &str) -> Result<EpisodeContext, CoreError> {
        let episode = self.bank.episode(episode_id).await?;
        let subtasks = self.bank.subtasks(episode_id).await?;
        let targets = self.bank.targets(episode_id).await?;
        let objects = self.bank.objects(episode_id, &[]).await?;
        let trajectory = self.bank.trajectory(episode_id).await?;
        let last = trajectory.last();
        Ok(EpisodeContext {
            instruction: episode.instruction,
            status: subtasks.iter().map(|s| s.done).collect(),
            subtasks: subtasks
                .into_iter()
                .map(|s| Subtask {
                    index: s.index,
                    text: s.text,
                    requirement: s.requirement,
                    preference: s.preference,
                    candidate_types: s.candidate_types,
                })
                .collect(),
            target_memory: targets,
            object_memory: objects,
            pose: last.map(|s| s.pose),
            step: last.map_or(0, |s| s.step),
            max_steps: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn call(i: u32) -> ReasonerCall {
        ReasonerCall {
            episode_id: String::new(),
            step: 0,
            role: DecisionRole::Break,
            backend: "b".into(),
            model: "m".into(),
            prompt_version: "break.v1".into(),
            request: format!("r{i}"),
            answer: None,
            error: None,
            error_kind: None,
            attempt: 1,
            cached: false,
            prompt_tokens: 0,
            completion_tokens: 0,
            latency_s: 0.0,
            unix_ms: 0,
        }
    }

    #[tokio::test]
    async fn in_memory_log_and_cache() {
        let log = InMemoryCallLog::with_capacity(2);
        for i in 0..3 {
            log.record(call(i)).await.unwrap();
        }
        let calls = log.calls();
        assert_eq!(calls.len(), 2);
        assert_eq!(calls[0].request, "r1");
        let cache = InMemoryResponseCache::with_capacity(2);
        assert_eq!(cache.get("a").await.unwrap(), None);
        cache.put("a", "1").await.unwrap();
        assert_eq!(cache.get("a").await.unwrap().as_deref(), Some("1"));
        assert_eq!(NoCache.get("a").await.unwrap(), None);
    }
}
