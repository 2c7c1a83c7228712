//! The hand-written object knowledge covers exactly the simulator's 109 AI2-THOR types.

use std::collections::BTreeSet;

use tpmddn_decision::knowledge::builtin_knowledge;

#[test]
fn knowledge_types_are_the_catalogue_types() {
    let catalogue = tpmddn_simulator::Catalogue::embedded();
    let expected: BTreeSet<String> = catalogue.object_types().iter().cloned().collect();
    let known: BTreeSet<String> = builtin_knowledge()
        .unwrap()
        .into_iter()
        .map(|k| k.object_type)
        .collect();
    assert_eq!(expected.len(), 109);
    let missing: Vec<_> = expected.difference(&known).collect();
    let extra: Vec<_> = known.difference(&expected).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "missing {missing:?}, extra {extra:?}"
    );
}
