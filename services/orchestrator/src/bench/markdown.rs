//! The bench report as Markdown: Table 1 with the cost columns, the settings the run used
//! (naming those that are not the paper's), how each row's episodes ended, and AWMSystem
//! against each other row episode by episode.

use std::fmt::Write as _;

use super::{BenchReport, BenchSettings, DEFAULT_DETECTOR, DEFAULT_REASONER};

/// The report as a Markdown table (the paper's Table 1 columns, then the costs).
pub fn markdown(report: &BenchReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# TP-MDDN benchmark: split `{}`, {} episodes a method\n",
        report.split, report.episodes
    );
    let _ = writeln!(
        s,
        "| Method | STL | ISR (%) | SR (%) | ISPL (%) | s / episode | CPU s / episode | reasoner calls / episode | tokens / episode | errors |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for m in &report.methods {
        let stl = m.stl.map_or("–".to_string(), |v| format!("{v:.2}"));
        let cpu = m
            .cpu_s_per_episode
            .map_or("–".to_string(), |v| format!("{v:.3}"));
        let _ = writeln!(
            s,
            "| `{}` | {stl} | {:.2} | {:.2} | {:.2} | {:.3} | {cpu} | {:.1} | {:.0} | {} |",
            m.name,
            m.isr,
            m.sr,
            m.ispl,
            m.seconds_per_episode,
            m.reasoner_calls_per_episode,
            m.reasoner_tokens_per_episode,
            m.errors
        );
    }
    let _ = writeln!(s);
    for m in &report.methods {
        let _ = writeln!(s, "- `{}`: {}", m.name, m.description);
    }
    let detector = if report.detector == DEFAULT_DETECTOR {
        "MASMap uses the ground-truth detector (the simulator's instance segmentation) in every \
         row except `awm-noisy`; the fast policy reads the same segmentation."
            .to_string()
    } else {
        format!(
            "MASMap uses the `{}` detector in every row (not the ground-truth default); the fast \
             policy and StatusMLLM read the frame's own segmentation.",
            report.detector
        )
    };
    let _ = writeln!(
        s,
        "\n{detector} `oracle` reads the scene's ground truth and is a reference, not an agent. {} \
         episodes ran at once, so `s / episode` (each episode's own wall time) counts time spent \
         waiting for the others; `CPU s / episode` is the process's CPU time for the row (every \
         service's work, the services running in this process; not a Postgres memory bank's) \
         divided by its episodes.",
        report.concurrency
    );
    settings_markdown(&mut s, &report.settings);
    comparisons_markdown(&mut s, report);
    endings_markdown(&mut s, report);
    if report.reasoner != DEFAULT_REASONER {
        let _ = writeln!(
            s,
            "\n**Reasoner `{}`, not the embedded default.** `oracle-types` is the embedded \
             reasoner with the dataset's ground-truth object types ranked first for each \
             subtask: a diagnostic of how far the agents get when the reasoner knows which types \
             satisfy each demand. It reads the ground truth, so these rows are not results.",
            report.reasoner
        );
    }
    s
}

/// The constants the rows ran with; those that are not the paper's are named apart.
fn settings_markdown(s: &mut String, settings: &BenchSettings) {
    let listed = settings.listed();
    let all: Vec<&str> = listed.iter().map(|(text, _)| text.as_str()).collect();
    let _ = write!(s, "\nSettings: {}", all.join(", "));
    let _ = write!(
        s,
        "; {} run{} of each episode, seed {}.",
        settings.repeats,
        if settings.repeats == 1 { "" } else { "s" },
        settings.seed
    );
    // The changed settings, each with the paper's value (same order in both lists).
    let (changed, paper): (Vec<&str>, Vec<String>) = listed
        .iter()
        .zip(BenchSettings::paper().listed())
        .filter(|((_, is_paper), _)| !is_paper)
        .map(|((text, _), (paper_text, _))| (text.as_str(), paper_text))
        .unzip();
    if changed.is_empty() {
        let _ = writeln!(s, " These are the paper's values.");
    } else {
        let _ = writeln!(
            s,
            " **Not the paper's settings: {}.** The paper's: {}.",
            changed.join(", "),
            paper.join(", ")
        );
    }
}

/// How each row's episodes ended, as a Markdown table (nothing without rows).
fn endings_markdown(s: &mut String, report: &BenchReport) {
    if report.methods.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## How the episodes ended\n\n\
         | Method | every subtask credited | step limit | stopped on its own |\n\
         |---|---:|---:|---:|"
    );
    for m in &report.methods {
        let e = m.endings;
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} |",
            m.name, e.all_done, e.step_limit, e.stopped_on_its_own
        );
    }
    let _ = writeln!(
        s,
        "\nAn agent that stopped on its own with a subtask not credited believed every subtask \
         done, or had nothing left to try; at the step limit, a search ran out of steps. Episodes an \
         error ended are in Table 1's `errors` column."
    );
}

/// The paired comparisons as a Markdown table (nothing when there are none).
fn comparisons_markdown(s: &mut String, report: &BenchReport) {
    let Some(first) = report.comparisons.first() else {
        return;
    };
    let reference = &first.reference;
    let _ = writeln!(
        s,
        "\n## `{reference}` against each row, episode by episode\n\n\
         | Against | SR difference (points) | 95% interval | only `{reference}` succeeded | only it succeeded | episodes |\n\
         |---|---:|---:|---:|---:|---:|"
    );
    for c in &report.comparisons {
        let interval = c.sr_difference_ci95.map_or("–".to_string(), |[lo, hi]| {
            format!("{lo:+.1} to {hi:+.1}")
        });
        let best = if report.best_baseline.as_deref() == Some(c.other.as_str()) {
            " (best baseline)"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "| `{}`{best} | {:+.1} | {interval} | {} | {} | {} |",
            c.other, c.sr_difference, c.only_reference, c.only_other, c.episodes
        );
    }
    let _ = writeln!(
        s,
        "\nEach episode's success (1 or 0) of `{reference}` minus that of the other row on the \
         same episode; the interval is the mean difference ± 1.96 standard errors (a normal \
         approximation). The best baseline is the non-oracle baseline with the highest SR."
    );
}
