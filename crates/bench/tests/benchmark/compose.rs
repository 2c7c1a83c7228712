//! The instruction composer: fluent, capitalised, one period at the end, the clauses in order,
//! varied shapes, seeded.

use std::collections::BTreeSet;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tpmddn_bench::Demand;
use tpmddn_bench::compose::{MAX_SUBTASKS, MIN_SUBTASKS, compose_instruction};

fn pick(all: &[Demand], seed: u64, n: usize) -> Vec<&Demand> {
    (0..n)
        .map(|i| &all[(seed as usize * 7 + i * 13) % all.len()])
        .collect()
}

/// Where the clause (or its gerund form) starts in `text`, searching from `from`.
fn clause_at(text: &str, clause: &str, from: usize) -> Option<usize> {
    let lower = text.to_lowercase();
    let clause = clause.to_lowercase();
    let tail = clause.split_once(' ').map_or("", |(_, t)| t);
    if let Some(i) = lower[from..].find(&clause) {
        return Some(from + i);
    }
    // Gerund form: same words after the verb.
    lower[from..].find(tail).map(|i| from + i)
}

#[test]
fn instructions_are_capitalised_sentences_with_every_clause_in_order() {
    let catalogue = crate::common::fixture_demands();
    let all = catalogue.demands();
    for n in MIN_SUBTASKS..=MAX_SUBTASKS {
        for seed in 0..150u64 {
            let demands = pick(all, seed, n);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let text = compose_instruction(&demands, &mut rng).unwrap();
            assert!(text.chars().next().unwrap().is_uppercase(), "{text}");
            assert!(text.ends_with('.') && !text.ends_with(".."), "{text}");
            assert!(
                !text.contains("  ") && !text.contains(" ,") && !text.contains(",,"),
                "{text}"
            );
            let mut at = 0;
            for d in &demands {
                let i = clause_at(&text, &d.text, at)
                    .unwrap_or_else(|| panic!("{:?} missing or out of order in {text}", d.text));
                at = i + 1;
            }
            // After a sentence break the next word is capitalised.
            for (i, _) in text.match_indices(". ") {
                let next = text[i + 2..].chars().next().unwrap();
                assert!(next.is_uppercase(), "{text}");
            }
        }
    }
}

#[test]
fn shapes_connectives_and_ordering_words_vary() {
    let catalogue = crate::common::fixture_demands();
    let all = catalogue.demands();
    let mut openings = BTreeSet::new();
    let mut ordering = BTreeSet::new();
    for seed in 0..300u64 {
        let demands = pick(all, seed, 3);
        let text = compose_instruction(&demands, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        openings.insert(
            text.split_whitespace()
                .take(2)
                .collect::<Vec<_>>()
                .join(" "),
        );
        for w in [
            "finally",
            "lastly",
            "then",
            "after that",
            "next",
            "to finish",
            "first",
        ] {
            if text.to_lowercase().contains(w) {
                ordering.insert(w);
            }
        }
    }
    assert!(
        openings.len() >= 15,
        "only {} openings: {openings:?}",
        openings.len()
    );
    assert!(ordering.len() >= 6, "{ordering:?}");
}

#[test]
fn gerund_shapes_read_well() {
    let catalogue = crate::common::fixture_demands();
    let d = catalogue.get("rest-sit-soft").unwrap();
    let e = catalogue.get("cook-boil-water").unwrap();
    let f = catalogue.get("clean-unclog").unwrap();
    let mut gerund = 0;
    for seed in 0..200u64 {
        let text = compose_instruction(&[d, e, f], &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        if text.contains("finding somewhere to sit down") {
            gerund += 1;
            assert!(
                text.contains("boiling some water") || text.contains("boil some water"),
                "{text}"
            );
            assert!(text.contains("unclogging a blocked toilet"), "{text}");
        }
    }
    assert!(gerund > 10, "gerund shapes were never chosen");
}

#[test]
fn the_same_seed_gives_the_same_instruction() {
    let catalogue = crate::common::fixture_demands();
    let demands = pick(catalogue.demands(), 3, 4);
    let a = compose_instruction(&demands, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let b = compose_instruction(&demands, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn too_few_or_too_many_sub_demands_are_refused() {
    let catalogue = crate::common::fixture_demands();
    let all = catalogue.demands();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    assert!(compose_instruction(&pick(all, 0, 1), &mut rng).is_err());
    assert!(compose_instruction(&pick(all, 0, 6), &mut rng).is_err());
}

#[test]
fn the_committed_catalogue_composes_cleanly() {
    let path = crate::common::committed_demands_path();
    if !path.exists() {
        eprintln!("data/demands/demands.jsonl is absent; skipping");
        return;
    }
    let catalogue = tpmddn_bench::DemandCatalogue::load(
        &path,
        tpmddn_simulator::Catalogue::embedded().object_types(),
    )
    .unwrap();
    let all = catalogue.demands();
    for seed in 0..(all.len() as u64) {
        let demands = pick(all, seed, 3);
        let text = compose_instruction(&demands, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        assert!(text.chars().next().unwrap().is_uppercase(), "{text}");
        assert!(text.ends_with('.') && !text.ends_with(".."), "{text}");
        let mut at = 0;
        for d in &demands {
            at = clause_at(&text, &d.text, at)
                .unwrap_or_else(|| panic!("{:?} missing in {text}", d.text))
                + 1;
        }
    }
}
