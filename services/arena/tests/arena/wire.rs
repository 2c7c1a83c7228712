//! No ground truth on the Arena's wire: every message reachable from `tpmddn.v1.Arena` is
//! walked, and a field whose name speaks of the scene's truth fails the test. The records and
//! aggregates sent once an episode (or the evaluation) ended are the only exceptions.

use std::collections::{BTreeSet, HashMap};

use prost::Message;
use prost_types::{DescriptorProto, FileDescriptorSet};

/// Words a field carrying ground truth would be named with.
const TRUTH: [&str; 14] = [
    "house", "object", "target", "geodesic", "distance", "success", "scene", "world", "goal",
    "demand", "room", "shortest", "found", "oracle",
];

/// Fields whose name has such a word but carry none.
const ALLOWED: [&str; 1] = [
    // The rule a Done is judged by, not where anything is.
    "tpmddn.v1.SensorSpec.success_distance_m",
];

/// Fields sent only once the episode or the evaluation ended: the scored results.
const AFTER_THE_END: [&str; 2] = [
    "tpmddn.v1.EpisodeEnd.record",
    "tpmddn.v1.Evaluation.metrics",
];

fn messages() -> HashMap<String, DescriptorProto> {
    let set = FileDescriptorSet::decode(tpmddn_proto::FILE_DESCRIPTOR_SET).unwrap();
    let mut out = HashMap::new();
    for file in set.file {
        let package = file.package().to_string();
        for m in file.message_type {
            collect(&format!(".{package}"), m, &mut out);
        }
    }
    out
}

fn collect(prefix: &str, m: DescriptorProto, out: &mut HashMap<String, DescriptorProto>) {
    let name = format!("{prefix}.{}", m.name());
    for nested in m.nested_type.clone() {
        collect(&name, nested, out);
    }
    out.insert(name, m);
}

/// The fields reachable from `service`'s requests and responses that speak of ground truth.
fn truth_fields(service: &str) -> Vec<String> {
    let set = FileDescriptorSet::decode(tpmddn_proto::FILE_DESCRIPTOR_SET).unwrap();
    let messages = messages();
    let methods = set
        .file
        .iter()
        .flat_map(|f| f.service.iter())
        .find(|s| s.name() == service)
        .unwrap_or_else(|| panic!("no service {service}"))
        .method
        .clone();
    let mut todo: Vec<String> = methods
        .iter()
        .flat_map(|m| [m.input_type().to_string(), m.output_type().to_string()])
        .collect();
    let mut seen = BTreeSet::new();
    let mut found = Vec::new();
    while let Some(name) = todo.pop() {
        if !seen.insert(name.clone()) {
            continue;
        }
        let Some(m) = messages.get(&name) else {
            continue;
        };
        for f in &m.field {
            let full = format!("{}.{}", name.trim_start_matches('.'), f.name());
            if AFTER_THE_END.contains(&full.as_str()) {
                continue;
            }
            let lower = f.name().to_lowercase();
            if TRUTH.iter().any(|w| lower.contains(w)) && !ALLOWED.contains(&full.as_str()) {
                found.push(full);
            }
            if !f.type_name().is_empty() {
                todo.push(f.type_name().to_string());
            }
        }
    }
    found.sort();
    found
}

#[test]
fn no_message_reachable_from_the_arena_carries_ground_truth() {
    assert_eq!(truth_fields("Arena"), Vec::<String>::new());
}

#[test]
fn the_walk_finds_the_ground_truth_the_simulator_service_serves() {
    // The same walk over the simulator's service (which serves the evaluator) finds its truth,
    // so the walk above can fail.
    let found = truth_fields("Simulator");
    assert!(
        found.iter().any(|f| f.contains("SceneInfo.objects")),
        "{found:?}"
    );
    assert!(
        found
            .iter()
            .any(|f| f.starts_with("tpmddn.v1.GeodesicDistanceResponse.")),
        "{found:?}"
    );
}
