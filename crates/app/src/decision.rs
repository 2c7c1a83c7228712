//! The decision modules in process: the embedded reasoner, an OpenAI-compatible endpoint, and
//! the diagnostic `oracle-types` backend.

use std::path::PathBuf;
use std::sync::Arc;

use tpmddn_bench::episode::{Dataset, SubtaskSpec};
use tpmddn_core::decision::{CallLog, EMBEDDED_BACKEND, Reasoner, ResponseCache};
use tpmddn_core::memory::MemoryBank;
use tpmddn_decision::{
    DecisionService, EmbeddedBackend, EmbeddedConfig, InMemoryCallLog, InMemoryResponseCache,
    MemoryBankStore, OpenAiBackend, OpenAiConfig, TypeOracle,
};
use tpmddn_memory::SqlMemoryBank;

use crate::{AppError, LocalConfig};

/// The reasoner backend that is the embedded one with the dataset's ground-truth types ranked
/// first for each subtask: a diagnostic ablation (how far the agents get when the reasoner
/// knows which types satisfy each demand), named as such in every report, never a result.
pub const ORACLE_TYPES_BACKEND: &str = "oracle-types";

/// The backends of a decision service (`tpmddn serve decision`, `tpmddn reason`).
#[derive(Debug, Clone)]
pub struct ReasonerSettings {
    /// The embedded backend's model directory (installed by `tpmddn models install`).
    pub model_dir: PathBuf,
    /// An OpenAI-compatible endpoint, then the default backend; `None`: the embedded backend
    /// alone.
    pub openai: Option<OpenAiConfig>,
    /// With `openai`: also load the embedded backend and answer with it when the endpoint
    /// fails.
    pub fallback: bool,
}

impl ReasonerSettings {
    /// Whether the service loads the embedded backend (and needs its model files).
    pub fn uses_embedded(&self) -> bool {
        self.openai.is_none() || self.fallback
    }
}

/// The decision service `settings` describe. With a memory bank, calls are logged in it,
/// answers cached in it, and requests without a context read their episode's context from it;
/// without one, calls and answers stay in memory. Loading the embedded model blocks: call it
/// off the async runtime.
pub fn decision_service(
    settings: &ReasonerSettings,
    bank: Option<Arc<SqlMemoryBank>>,
) -> Result<DecisionService, AppError> {
    let store = bank.map(|b| Arc::new(MemoryBankStore::new(b)));
    let log: Arc<dyn CallLog> = match &store {
        Some(s) => s.clone(),
        None => Arc::new(InMemoryCallLog::default()),
    };
    let cache: Arc<dyn ResponseCache> = match &store {
        Some(s) => s.clone(),
        None => Arc::new(InMemoryResponseCache::default()),
    };
    let service = match &settings.openai {
        None => {
            let embedded = load_embedded(settings.model_dir.clone(), log)?;
            DecisionService::new(EMBEDDED_BACKEND, Arc::new(embedded))
        }
        Some(config) => {
            let fallback = if settings.fallback {
                Some(load_embedded(settings.model_dir.clone(), log.clone())?)
            } else {
                None
            };
            let openai: Arc<dyn Reasoner> =
                Arc::new(OpenAiBackend::new(config.clone(), cache, log)?);
            let name = tpmddn_decision::openai::BACKEND_NAME;
            match fallback {
                Some(embedded) => DecisionService::new(EMBEDDED_BACKEND, Arc::new(embedded))
                    .with_backend(name, openai)
                    .with_default(name)?
                    .with_fallback(EMBEDDED_BACKEND)?,
                None => DecisionService::new(name, openai),
            }
        }
    };
    Ok(match store {
        Some(s) => service.with_context_source(s),
        None => service,
    })
}

/// The embedded reasoner in process, its calls recorded in `bank`; with `type_oracle` also
/// the [`ORACLE_TYPES_BACKEND`] (sharing the model). Loading the model blocks.
pub fn local_reasoner(
    bank: Arc<dyn MemoryBank>,
    model_dir: PathBuf,
    type_oracle: Option<Arc<TypeOracle>>,
) -> Result<Arc<dyn Reasoner>, AppError> {
    let log: Arc<dyn CallLog> = Arc::new(MemoryBankStore::new(bank));
    let embedded = load_embedded(model_dir, log)?;
    let oracle = type_oracle.map(|o| embedded.with_type_oracle(o));
    let mut service = DecisionService::new(EMBEDDED_BACKEND, Arc::new(embedded));
    if let Some(oracle) = oracle {
        service = service.with_backend(ORACLE_TYPES_BACKEND, Arc::new(oracle));
    }
    Ok(Arc::new(service))
}

/// The reasoner backend names the local wiring offers under `config`.
pub fn local_reasoner_backends(config: &LocalConfig) -> Vec<String> {
    let mut names = vec![EMBEDDED_BACKEND.to_string()];
    if config.type_oracle.is_some() {
        names.push(ORACLE_TYPES_BACKEND.to_string());
    }
    names
}

/// The ground-truth labels of every subtask of `dataset`'s episodes (clause text and its
/// satisfying object types), for [`ORACLE_TYPES_BACKEND`].
pub fn dataset_type_oracle(dataset: &Dataset) -> TypeOracle {
    let subtasks: Vec<&SubtaskSpec> = dataset
        .split_names()
        .into_iter()
        .filter_map(|name| dataset.split(name))
        .flat_map(|s| s.episodes.iter())
        .flat_map(|e| e.subtasks.iter())
        .collect();
    TypeOracle::new(
        subtasks
            .iter()
            .map(|t| (t.text.as_str(), t.object_types.as_slice())),
    )
}

/// The embedded backend over the model in `model_dir`, recording its calls in `log`.
fn load_embedded(model_dir: PathBuf, log: Arc<dyn CallLog>) -> Result<EmbeddedBackend, AppError> {
    let config = EmbeddedConfig {
        model_dir,
        ..EmbeddedConfig::default()
    };
    EmbeddedBackend::load(config, log).map_err(|source| AppError::LoadReasoner { source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tpmddn_bench::episode::Split;

    #[test]
    fn the_dataset_oracle_labels_every_subtask_with_its_ground_truth_types() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/tpmddn-v1/val.jsonl");
        let split = Split::load(
            &path,
            tpmddn_simulator::Catalogue::embedded().object_types(),
        )
        .expect("the val split loads");
        let subtasks: Vec<_> = split
            .episodes
            .iter()
            .flat_map(|e| e.subtasks.clone())
            .collect();
        let oracle = dataset_type_oracle(&Dataset::new([split]));
        assert_eq!(oracle.len(), subtasks.len());
        for t in &subtasks {
            assert_eq!(
                oracle.types_for(&t.text),
                Some(t.object_types.as_slice()),
                "{}",
                t.text
            );
        }
        let config = LocalConfig {
            database_url: "sqlite::memory:".into(),
            model_dir: PathBuf::new(),
            noise_seed: 0,
            type_oracle: Some(Arc::new(oracle)),
        };
        assert_eq!(
            local_reasoner_backends(&config),
            ["embedded", ORACLE_TYPES_BACKEND]
        );
    }
}
