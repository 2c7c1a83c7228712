//! `tpmddn bench`: runs methods on the same episodes and reports the paper's Table 1 (STL,
//! ISR, SR, ISPL) with the cost columns (wall time, reasoner calls and tokens per episode).
//!
//! Its length is its tests (a third of the file), which build reports by hand; the Markdown
//! rendering is [`markdown`]'s.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use serde::Serialize;
use tpmddn_bench::record::{EpisodeRecord, Metrics, StopReason};
use tpmddn_core::CoreError;

use crate::cpu::process_cpu_s;
use crate::executor::{EpisodeRun, RunExecutor, RunSpec};
use crate::method::Method;
use crate::runner::{EpisodeOutcome, Executor};

mod markdown;

pub use markdown::markdown;

/// One row of the report: a method's measures and costs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodReport {
    /// The method's name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// Episodes run.
    pub episodes: u32,
    /// Episodes that ended in an error.
    pub errors: u32,
    /// Success rate, percent.
    pub sr: f64,
    /// Independent success rate, percent.
    pub isr: f64,
    /// ISPL, percent.
    pub ispl: f64,
    /// Successful trajectory length, steps (`None`: no episode succeeded).
    pub stl: Option<f64>,
    /// Mean steps an episode.
    pub mean_steps: f64,
    /// Wall time an episode, seconds (each episode's own time; episodes run concurrently).
    pub seconds_per_episode: f64,
    /// Reasoner calls an episode (BreakLLM, LocateLLM, StatusMLLM together).
    pub reasoner_calls_per_episode: f64,
    /// Reasoner tokens an episode (prompt + completion; 0 for the embedded reasoner, which
    /// counts none).
    pub reasoner_tokens_per_episode: f64,
    /// Slow-tempo rounds an episode.
    pub slow_rounds_per_episode: f64,
    /// Share of the agent's thinking time spent in the slow tempo (0 for reference agents).
    pub slow_time_share: f64,
    /// Wall time of the whole method over all episodes, seconds.
    pub total_s: f64,
    /// CPU time of this process while the method ran (user and system, every thread), seconds:
    /// every service's work when the services run in this process (`tpmddn bench`, in process
    /// or over loopback gRPC), only the orchestrator's when they run elsewhere, and never a
    /// Postgres memory bank's server (an SQLite bank runs inside); `None` where the platform
    /// does not say.
    pub cpu_s: Option<f64>,
    /// [`MethodReport::cpu_s`] divided by the episodes, seconds.
    pub cpu_s_per_episode: Option<f64>,
    /// How its episodes ended.
    pub endings: Endings,
}

/// How a row's scored episodes ended, each counted once (`EpisodeRecord::stop_reason`; the
/// episodes an error ended are [`MethodReport::errors`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Endings {
    /// Every subtask credited.
    pub all_done: u32,
    /// The step budget (Len_max) ran out first.
    pub step_limit: u32,
    /// The agent stopped on its own with a subtask not credited: it believed every subtask
    /// done, or found nothing left to try.
    pub stopped_on_its_own: u32,
}

impl Endings {
    /// Counts the stop reasons of `records` (those an error ended are left out).
    pub fn of(records: &[EpisodeRecord]) -> Self {
        let mut e = Endings::default();
        for r in records {
            match r.stop_reason {
                StopReason::AllDone => e.all_done += 1,
                StopReason::MaxSteps => e.step_limit += 1,
                StopReason::GaveUp => e.stopped_on_its_own += 1,
                StopReason::Error | StopReason::TimedOut => {}
            }
        }
        e
    }
}

/// The reasoner backend of a run that names none.
const DEFAULT_REASONER: &str = tpmddn_core::decision::EMBEDDED_BACKEND;

/// The detector of a run that names none (the simulator's instance segmentation).
const DEFAULT_DETECTOR: &str = tpmddn_core::perception::GROUND_TRUTH_SEGMENTER;

/// The paper's constants a benchmark ran with (Table 1 is read at the paper's values; a run
/// that sets others says so in its report).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BenchSettings {
    /// ε_dis: a subtask is found within this planar distance of a satisfying object, metres
    /// (the paper's 1.5); also where AWMSystem's fast tempo takes over.
    pub success_distance_m: f64,
    /// Len_max, steps; `None`: each episode's own (50; 150 for `test-long`).
    pub max_steps: Option<u32>,
    /// n_tolerance: consecutive failures on a target before LocateLLM is told to avoid it
    /// (the paper's 2).
    pub n_tolerance: u32,
    /// τ_obs: cells nearer an obstacle have affordance 0, metres (the paper's 0.25).
    pub tau_obs_m: f64,
    /// n_waypoint: waypoint spacing in normal operation, move steps (4).
    pub n_waypoint: u32,
    /// n_block: waypoint spacing on a corrected path's first segment, move steps (1).
    pub n_block: u32,
    /// Times each episode ran.
    pub repeats: u32,
    /// The run's base seed.
    pub seed: u64,
}

impl BenchSettings {
    /// The settings `spec` runs with.
    pub fn of(spec: &RunSpec) -> Self {
        BenchSettings {
            success_distance_m: spec
                .success_distance_m
                .unwrap_or(tpmddn_bench::measures::DEFAULT_SUCCESS_DISTANCE_M),
            max_steps: spec.max_steps,
            n_tolerance: spec.n_tolerance,
            tau_obs_m: spec.planner.tau_obs_m,
            n_waypoint: spec.planner.n_waypoint,
            n_block: spec.planner.n_block,
            repeats: spec.repeats.max(1),
            seed: spec.seed,
        }
    }

    /// The paper's values (and the planner's defaults where the paper gives none), one run
    /// of each episode, seed 0.
    pub fn paper() -> Self {
        BenchSettings::of(&RunSpec::split("", Method::Awm))
    }

    /// Each constant as `name value`, and whether it is the paper's value.
    fn listed(&self) -> Vec<(String, bool)> {
        let paper = BenchSettings::paper();
        let len_max = match self.max_steps {
            Some(n) => format!("Len_max {n}"),
            None => "Len_max each episode's own (50; 150 for `test-long`)".to_string(),
        };
        vec![
            (
                format!("ε_dis {} m", self.success_distance_m),
                self.success_distance_m == paper.success_distance_m,
            ),
            (len_max, self.max_steps.is_none()),
            (
                format!("n_tolerance {}", self.n_tolerance),
                self.n_tolerance == paper.n_tolerance,
            ),
            (
                format!("τ_obs {} m", self.tau_obs_m),
                self.tau_obs_m == paper.tau_obs_m,
            ),
            (
                format!("n_waypoint {}", self.n_waypoint),
                self.n_waypoint == paper.n_waypoint,
            ),
            (
                format!("n_block {}", self.n_block),
                self.n_block == paper.n_block,
            ),
        ]
    }
}

/// A finished benchmark.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// The split.
    pub split: String,
    /// Episodes a method.
    pub episodes: u32,
    /// Episodes run at once.
    pub concurrency: usize,
    /// The reasoner backend every row used (`embedded` unless a run names another; rows of
    /// another backend are named `METHOD+BACKEND`).
    pub reasoner: String,
    /// The detector MASMap used in every row (`ground-truth` unless a run names another;
    /// `awm-noisy` uses the noisy one whatever this says).
    pub detector: String,
    /// The paper's constants the rows ran with.
    pub settings: BenchSettings,
    /// The rows, in the order run.
    pub methods: Vec<MethodReport>,
    /// `awm` against every other row but `oracle`, episode by episode (empty when `awm` did
    /// not run).
    pub comparisons: Vec<PairedComparison>,
    /// The non-oracle baseline with the highest SR (`ddn-like`, `instructnav-like`,
    /// `moddn-like` or `random`; `None` when none ran): the margin the paper reports is
    /// AWMSystem's over it.
    pub best_baseline: Option<String>,
}

/// One row against another on the same episodes: the paired difference in success.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedComparison {
    /// The reference row's name (`awm`).
    pub reference: String,
    /// The other row's name.
    pub other: String,
    /// Episodes in both rows (same episode id and repeat).
    pub episodes: u32,
    /// Of those, episodes only the reference succeeded in.
    pub only_reference: u32,
    /// Of those, episodes only the other row succeeded in.
    pub only_other: u32,
    /// SR of the reference minus SR of the other over those episodes, percentage points.
    pub sr_difference: f64,
    /// 95% interval of `sr_difference`, percentage points: the mean of the per-episode
    /// differences (1, 0 or -1) ± 1.96 of its standard errors (a normal approximation;
    /// `None` with fewer than two episodes).
    pub sr_difference_ci95: Option<[f64; 2]>,
}

/// `reference` (named `reference_name`) against `other` on the episodes both ran.
pub fn paired_comparison(
    reference_name: &str,
    reference: &[EpisodeRecord],
    other_name: &str,
    other: &[EpisodeRecord],
) -> PairedComparison {
    let others: BTreeMap<(&str, u32), bool> = other
        .iter()
        .map(|r| ((r.episode_id.as_str(), r.repeat), r.success))
        .collect();
    let differences: Vec<f64> = reference
        .iter()
        .filter_map(|r| {
            others
                .get(&(r.episode_id.as_str(), r.repeat))
                .map(|&o| f64::from(u8::from(r.success)) - f64::from(u8::from(o)))
        })
        .collect();
    let n = differences.len();
    let mean = differences.iter().sum::<f64>() / n.max(1) as f64;
    let ci95 = (n >= 2).then(|| {
        let variance = differences.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let half = 1.96 * (variance / n as f64).sqrt();
        [(mean - half) * 100.0, (mean + half) * 100.0]
    });
    let count = |v: f64| differences.iter().filter(|&&d| d == v).count() as u32;
    PairedComparison {
        reference: reference_name.to_string(),
        other: other_name.to_string(),
        episodes: n as u32,
        only_reference: count(1.0),
        only_other: count(-1.0),
        sr_difference: mean * 100.0,
        sr_difference_ci95: ci95,
    }
}

/// `awm`'s comparisons with every other row but `oracle`, and the best non-oracle baseline.
fn compare_rows(
    rows: &[MethodReport],
    records: &[(Method, Vec<EpisodeRecord>)],
) -> (Vec<PairedComparison>, Option<String>) {
    // The first of equals wins.
    let best_baseline = rows
        .iter()
        .zip(records)
        .filter(|(_, (m, _))| m.is_baseline())
        .map(|(row, _)| row)
        .reduce(|best, row| if row.sr > best.sr { row } else { best })
        .map(|row| row.name.clone());
    let Some(reference) = records.iter().position(|(m, _)| *m == Method::Awm) else {
        return (Vec::new(), best_baseline);
    };
    let comparisons = rows
        .iter()
        .zip(records)
        .enumerate()
        .filter(|(i, (_, (m, _)))| *i != reference && *m != Method::Oracle)
        .map(|(_, (row, (_, other)))| {
            paired_comparison(
                &rows[reference].name,
                &records[reference].1,
                &row.name,
                other,
            )
        })
        .collect();
    (comparisons, best_baseline)
}

/// Runs `spec` (its method replaced by each of `methods`) with `concurrency` episodes at once;
/// `on_episode(method, done, total)` sees progress and `keep` every episode run.
pub async fn run_bench(
    executor: Arc<Executor>,
    spec: &RunSpec,
    methods: &[Method],
    concurrency: usize,
    on_episode: &(dyn Fn(Method, usize, usize) + Send + Sync),
    keep: &mut (dyn FnMut(Method, &EpisodeRun) + Send),
) -> Result<BenchReport, CoreError> {
    let mut specs = Vec::new();
    let mut ids: Option<Vec<String>> = None;
    for &m in methods {
        let mut s = spec.clone();
        s.method = m;
        // Checked before anything runs.
        let resolved = executor.resolve(&s).await?;
        ids.get_or_insert(resolved);
        specs.push(s);
    }
    let ids = Arc::new(ids.unwrap_or_default());
    let split = match &spec.selection {
        crate::executor::EpisodeSelection::Dataset { split, .. } => split.clone(),
        crate::executor::EpisodeSelection::Custom(_) => "custom".into(),
    };
    let reasoner = if spec.reasoner_backend.is_empty() {
        DEFAULT_REASONER.to_string()
    } else {
        spec.reasoner_backend.clone()
    };
    let detector = if spec.segmenter.is_empty() {
        DEFAULT_DETECTOR.to_string()
    } else {
        spec.segmenter.clone()
    };
    let mut rows = Vec::new();
    let mut records = Vec::new();
    for s in specs {
        let started = Instant::now();
        let cpu_before = process_cpu_s();
        let outcomes =
            run_method(executor.clone(), &s, ids.clone(), concurrency, on_episode).await?;
        let total_s = started.elapsed().as_secs_f64();
        let cpu_s = cpu_before.zip(process_cpu_s()).map(|(a, b)| b - a);
        for o in &outcomes {
            keep(s.method, &o.run);
        }
        let method_records: Vec<EpisodeRecord> =
            outcomes.iter().map(|o| o.run.record.clone()).collect();
        let mut row = method_report(s.method, &outcomes, &method_records, total_s, cpu_s);
        if reasoner != DEFAULT_REASONER {
            row.name = format!("{}+{reasoner}", row.name);
        }
        rows.push(row);
        records.push((s.method, method_records));
    }
    let (comparisons, best_baseline) = compare_rows(&rows, &records);
    Ok(BenchReport {
        split,
        episodes: ids.len() as u32,
        concurrency,
        reasoner,
        detector,
        settings: BenchSettings::of(spec),
        methods: rows,
        comparisons,
        best_baseline,
    })
}

async fn run_method(
    executor: Arc<Executor>,
    spec: &RunSpec,
    ids: Arc<Vec<String>>,
    concurrency: usize,
    on_episode: &(dyn Fn(Method, usize, usize) + Send + Sync),
) -> Result<Vec<EpisodeOutcome>, CoreError> {
    let next = Arc::new(AtomicUsize::new(0));
    let repeats = spec.repeats.max(1) as usize;
    let total = ids.len() * repeats;
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let mut workers = tokio::task::JoinSet::new();
    for _ in 0..concurrency.max(1) {
        let (executor, spec, ids, next, tx) = (
            executor.clone(),
            spec.clone(),
            ids.clone(),
            next.clone(),
            tx.clone(),
        );
        workers.spawn(async move {
            loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= total {
                    break;
                }
                let (episode, repeat) = (i % ids.len(), (i / ids.len()) as u32);
                let out = executor.run_one(&spec, &ids[episode], repeat, None).await;
                if tx.send((i, out)).is_err() {
                    break;
                }
            }
        });
    }
    drop(tx);
    let mut results: BTreeMap<usize, EpisodeOutcome> = BTreeMap::new();
    let mut failures = 0usize;
    let mut first_error = None;
    while let Some((i, out)) = rx.recv().await {
        let o = match out {
            Ok(o) => o,
            Err(e) => {
                // Recorded as failed with its cause; the run goes on.
                let id = &ids[i % ids.len()];
                tracing::error!(episode = %id, "episode could not run: {e}");
                failures += 1;
                let run = executor.failed_run(spec, id, (i / ids.len()) as u32, &e);
                first_error.get_or_insert(e);
                EpisodeOutcome {
                    run,
                    stats: crate::agent::TempoStats::default(),
                }
            }
        };
        results.insert(i, o);
        on_episode(spec.method, results.len(), total);
    }
    while workers.join_next().await.is_some() {}
    if failures == results.len()
        && let Some(e) = first_error
    {
        // Nothing ran at all: a setup problem, not an agent's.
        return Err(e);
    }
    Ok(results.into_values().collect())
}

/// The row of `method` from its episodes' `outcomes` and their `records` (the same episodes),
/// which took `total_s` seconds of wall time and `cpu_s` of the process's CPU time.
fn method_report(
    method: Method,
    outcomes: &[EpisodeOutcome],
    records: &[EpisodeRecord],
    total_s: f64,
    cpu_s: Option<f64>,
) -> MethodReport {
    let m = Metrics::from_records(records);
    let n = outcomes.len().max(1) as f64;
    let calls: u64 = outcomes.iter().map(|o| u64::from(o.run.usage.calls)).sum();
    let tokens: u64 = outcomes
        .iter()
        .map(|o| o.run.usage.prompt_tokens + o.run.usage.completion_tokens)
        .sum();
    let slow_rounds: u32 = outcomes.iter().map(|o| o.stats.slow_rounds).sum();
    let slow_s: f64 = outcomes.iter().map(|o| o.stats.slow_s).sum();
    let fast_s: f64 = outcomes.iter().map(|o| o.stats.fast_s).sum();
    MethodReport {
        name: method.name().to_string(),
        description: method.description().to_string(),
        episodes: m.episodes + m.errors,
        errors: m.errors,
        sr: m.sr * 100.0,
        isr: m.isr * 100.0,
        ispl: m.ispl * 100.0,
        stl: m.stl,
        mean_steps: m.mean_steps,
        seconds_per_episode: records.iter().map(|r| r.wall_time_s).sum::<f64>() / n,
        reasoner_calls_per_episode: calls as f64 / n,
        reasoner_tokens_per_episode: tokens as f64 / n,
        slow_rounds_per_episode: f64::from(slow_rounds) / n,
        slow_time_share: if slow_s + fast_s > 0.0 {
            slow_s / (slow_s + fast_s)
        } else {
            0.0
        },
        total_s,
        cpu_s,
        cpu_s_per_episode: cpu_s.map(|c| c / n),
        endings: Endings::of(records),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(detector: &str, reasoner: &str) -> BenchReport {
        BenchReport {
            split: "test".into(),
            episodes: 2,
            concurrency: 4,
            reasoner: reasoner.into(),
            detector: detector.into(),
            settings: BenchSettings::paper(),
            methods: Vec::new(),
            comparisons: Vec::new(),
            best_baseline: None,
        }
    }

    /// Records of `agent` on episodes `ep-0`... (repeat 0), succeeding where `successes` is 1.
    fn records(agent: &str, successes: &[u8]) -> Vec<EpisodeRecord> {
        successes
            .iter()
            .enumerate()
            .map(|(i, &ok)| {
                let mut r = EpisodeRecord::unscored(&format!("ep-{i}"), None, agent, 0, 50);
                r.success = ok == 1;
                r
            })
            .collect()
    }

    fn row(method: Method, sr: f64) -> MethodReport {
        MethodReport {
            name: method.name().to_string(),
            description: method.description().to_string(),
            episodes: 10,
            errors: 0,
            sr,
            isr: sr,
            ispl: sr,
            stl: None,
            mean_steps: 0.0,
            seconds_per_episode: 0.0,
            reasoner_calls_per_episode: 0.0,
            reasoner_tokens_per_episode: 0.0,
            slow_rounds_per_episode: 0.0,
            slow_time_share: 0.0,
            total_s: 0.0,
            cpu_s: None,
            cpu_s_per_episode: None,
            endings: Endings::default(),
        }
    }

    #[test]
    fn cpu_time_is_reported_per_episode_or_as_unknown() {
        let recs = records("awm", &[1, 0, 0, 1]);
        let outcomes: Vec<EpisodeOutcome> = recs
            .iter()
            .map(|r| EpisodeOutcome {
                run: EpisodeRun {
                    record: r.clone(),
                    subtasks: Vec::new(),
                    steps: Vec::new(),
                    status_events: Vec::new(),
                    targets: Vec::new(),
                    usage: Default::default(),
                    slow_tempo_s: 0.0,
                    fast_tempo_s: 0.0,
                },
                stats: Default::default(),
            })
            .collect();
        let r = method_report(Method::Awm, &outcomes, &recs, 3.0, Some(10.0));
        assert_eq!(r.cpu_s, Some(10.0));
        assert_eq!(r.cpu_s_per_episode, Some(2.5));
        let r = method_report(Method::Awm, &outcomes, &recs, 3.0, None);
        assert_eq!(r.cpu_s_per_episode, None);
        let mut rep = report(DEFAULT_DETECTOR, DEFAULT_REASONER);
        let mut known = row(Method::Awm, 50.0);
        known.cpu_s = Some(10.0);
        known.cpu_s_per_episode = Some(2.5);
        rep.methods.push(known);
        rep.methods.push(row(Method::Random, 0.0));
        let md = markdown(&rep);
        assert!(md.contains("| CPU s / episode |"), "{md}");
        assert!(
            md.contains("| `awm` | – | 50.00 | 50.00 | 50.00 | 0.000 | 2.500 | 0.0 | 0 | 0 |"),
            "{md}"
        );
        assert!(
            md.contains("| `random` | – | 0.00 | 0.00 | 0.00 | 0.000 | – | 0.0 | 0 | 0 |"),
            "{md}"
        );
    }

    #[test]
    fn endings_count_each_stop_reason_and_the_report_lists_them() {
        let mut recs = records("instructnav-like", &[1, 0, 0, 0, 0, 0]);
        let reasons = [
            StopReason::AllDone,
            StopReason::GaveUp,
            StopReason::GaveUp,
            StopReason::MaxSteps,
            StopReason::GaveUp,
            StopReason::Error,
        ];
        for (r, reason) in recs.iter_mut().zip(reasons) {
            r.stop_reason = reason;
        }
        let endings = Endings::of(&recs);
        assert_eq!(
            endings,
            Endings {
                all_done: 1,
                step_limit: 1,
                stopped_on_its_own: 3,
            }
        );
        assert_eq!(Endings::of(&[]), Endings::default());
        let mut with_row = report(DEFAULT_DETECTOR, DEFAULT_REASONER);
        let mut r = row(Method::InstructNavLike, 16.7);
        r.endings = endings;
        with_row.methods.push(r);
        let md = markdown(&with_row);
        assert!(md.contains("| `instructnav-like` | 1 | 1 | 3 |\n"), "{md}");
        assert!(md.contains("stopped on its own"), "{md}");
        // Without rows, no table.
        let empty = markdown(&report(DEFAULT_DETECTOR, DEFAULT_REASONER));
        assert!(!empty.contains("How the episodes ended"), "{empty}");
    }

    #[test]
    fn a_paired_comparison_counts_discordant_episodes_and_bounds_the_difference() {
        // Differences 0,1,0,1,0,-1,0,0,1,0: mean 0.2, sample variance 3.6 / 9 = 0.4, standard
        // error sqrt(0.4 / 10) = 0.2, so 20 ± 39.2 points.
        let awm = records("awm", &[1, 1, 1, 1, 0, 0, 1, 0, 1, 1]);
        let mut other = records("random", &[1, 0, 1, 0, 0, 1, 1, 0, 0, 1]);
        // Not paired: another repeat of an episode, and an episode awm did not run.
        let mut extra = EpisodeRecord::unscored("ep-0", None, "random", 1, 50);
        extra.success = true;
        other.push(extra);
        other.push(EpisodeRecord::unscored("ep-99", None, "random", 0, 50));
        let c = paired_comparison("awm", &awm, "random", &other);
        assert_eq!(c.episodes, 10);
        assert_eq!((c.only_reference, c.only_other), (3, 1));
        assert!((c.sr_difference - 20.0).abs() < 1e-9, "{c:?}");
        let [lo, hi] = c.sr_difference_ci95.unwrap();
        assert!(
            (lo + 19.2).abs() < 1e-9 && (hi - 59.2).abs() < 1e-9,
            "{c:?}"
        );
        // Identical rows: no difference and no spread.
        let same = paired_comparison("awm", &awm, "awm", &awm);
        assert_eq!(same.sr_difference, 0.0);
        assert_eq!(same.sr_difference_ci95, Some([0.0, 0.0]));
        // One episode: no interval.
        assert_eq!(
            paired_comparison("awm", &awm[..1], "random", &other[..1]).sr_difference_ci95,
            None
        );
    }

    #[test]
    fn awm_is_compared_with_every_row_but_the_oracle_and_the_best_baseline_is_named() {
        let methods = [
            (Method::Random, 10.0, vec![0, 0, 0, 1]),
            (Method::Awm, 50.0, vec![1, 1, 0, 0]),
            (Method::Oracle, 100.0, vec![1, 1, 1, 1]),
            (Method::InstructNavLike, 25.0, vec![1, 0, 0, 0]),
            (Method::AwmNoStatus, 75.0, vec![1, 1, 1, 0]),
        ];
        let rows: Vec<MethodReport> = methods.iter().map(|(m, sr, _)| row(*m, *sr)).collect();
        let recs: Vec<(Method, Vec<EpisodeRecord>)> = methods
            .iter()
            .map(|(m, _, ok)| (*m, records(m.name(), ok)))
            .collect();
        let (comparisons, best) = compare_rows(&rows, &recs);
        let against: Vec<&str> = comparisons.iter().map(|c| c.other.as_str()).collect();
        assert_eq!(against, ["random", "instructnav-like", "awm-no-status"]);
        assert!(comparisons.iter().all(|c| c.reference == "awm"));
        assert_eq!(
            best.as_deref(),
            Some("instructnav-like"),
            "ablations are not baselines"
        );
        assert_eq!(comparisons[1].sr_difference, 25.0);
        let mut report = report(DEFAULT_DETECTOR, DEFAULT_REASONER);
        report.comparisons = comparisons;
        report.best_baseline = best;
        let md = markdown(&report);
        assert!(
            md.contains("| `instructnav-like` (best baseline) | +25.0 |"),
            "{md}"
        );
        assert!(md.contains("| `random` | +25.0 |"), "{md}");
        // Without awm there is nothing to compare, but the best baseline is still named.
        let (none, best) = compare_rows(&rows[..1], &recs[..1]);
        assert!(none.is_empty());
        assert_eq!(best.as_deref(), Some("random"));
        assert!(
            !markdown(&self::report(DEFAULT_DETECTOR, DEFAULT_REASONER))
                .contains("episode by episode")
        );
    }

    #[test]
    fn the_report_names_the_detector_and_the_reasoner_it_ran_with() {
        let plain = markdown(&report(DEFAULT_DETECTOR, DEFAULT_REASONER));
        assert!(plain.contains("ground-truth detector"), "{plain}");
        assert!(!plain.contains("`noisy` detector"), "{plain}");
        assert!(!plain.contains("not the embedded default"), "{plain}");
        let noisy = markdown(&report("noisy", DEFAULT_REASONER));
        assert!(
            noisy.contains("MASMap uses the `noisy` detector in every row"),
            "{noisy}"
        );
        assert!(
            !noisy.contains("ground-truth detector (the simulator"),
            "{noisy}"
        );
        let oracle = markdown(&report(DEFAULT_DETECTOR, "oracle-types"));
        assert!(oracle.contains("**Reasoner `oracle-types`"), "{oracle}");
    }

    #[test]
    fn the_report_lists_its_settings_and_names_those_not_the_paper_s() {
        let plain = markdown(&report(DEFAULT_DETECTOR, DEFAULT_REASONER));
        assert!(
            plain.contains(
                "Settings: ε_dis 1.5 m, Len_max each episode's own (50; 150 for `test-long`), \
                 n_tolerance 2, τ_obs 0.25 m, n_waypoint 4, n_block 1; 1 run of each episode, \
                 seed 0. These are the paper's values."
            ),
            "{plain}"
        );
        let mut spec = RunSpec::split("test", Method::Awm);
        spec.planner.n_waypoint = 2;
        spec.max_steps = Some(100);
        spec.repeats = 3;
        let mut changed = report(DEFAULT_DETECTOR, DEFAULT_REASONER);
        changed.settings = BenchSettings::of(&spec);
        assert_eq!(changed.settings.n_waypoint, 2);
        assert_eq!(changed.settings.tau_obs_m, 0.25);
        let md = markdown(&changed);
        assert!(md.contains("3 runs of each episode"), "{md}");
        assert!(
            md.contains("**Not the paper's settings: Len_max 100, n_waypoint 2.**"),
            "{md}"
        );
        assert!(
            md.contains(
                "The paper's: Len_max each episode's own (50; 150 for `test-long`), n_waypoint 4."
            ),
            "{md}"
        );
        assert!(!md.contains("These are the paper's values"), "{md}");
        let json = serde_json::to_value(&changed).unwrap();
        assert_eq!(json["settings"]["n_waypoint"], 2);
        assert_eq!(json["settings"]["max_steps"], 100);
        assert_eq!(json["settings"]["success_distance_m"], 1.5);
    }
}
