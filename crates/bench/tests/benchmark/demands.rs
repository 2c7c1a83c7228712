//! Loading the demand catalogue: the fixture loads; every kind of bad line is an error naming
//! the line.

use tpmddn_bench::{BenchError, DemandCatalogue};
use tpmddn_simulator::Catalogue;

fn parse(text: &str) -> Result<DemandCatalogue, BenchError> {
    DemandCatalogue::parse(text, "demands.jsonl", Catalogue::embedded().object_types())
}

const GOOD: &str = r#"{"id":"rest-sit-soft","category":"resting","requirement":"find somewhere to sit down","preference":"preferably something soft and cushioned","text":"find somewhere to sit down, preferably something soft and cushioned","objects":["ArmChair","Sofa"]}"#;

fn line(id: &str, text: &str, objects: &str) -> String {
    format!(
        r#"{{"id":"{id}","category":"resting","requirement":"r","preference":"p","text":"{text}","objects":{objects}}}"#
    )
}

fn assert_line_error(text: &str, line: usize, needle: &str) {
    let err = parse(text).expect_err("should fail");
    assert_eq!(err.line_number(), Some(line), "{err}");
    let msg = err.to_string();
    assert!(msg.contains(&format!("demands.jsonl:{line}:")), "{msg}");
    assert!(msg.contains(needle), "{msg} should mention {needle}");
}

#[test]
fn the_fixture_loads_with_its_types_and_categories() {
    let c = crate::common::fixture_demands();
    assert_eq!(c.len(), 60);
    assert_eq!(
        c.get("rest-sit-soft").unwrap().objects,
        ["ArmChair", "Sofa"]
    );
    assert!(c.categories().contains("cooking"));
    assert!(c.object_types().len() > 50);
    assert_eq!(c.fingerprint().len(), 16);
}

#[test]
fn blank_lines_are_skipped_and_line_numbers_count_them() {
    let text = format!("{GOOD}\n\n{}\n", line("x-1", "do it", r#"["Sofa","Bed"]"#));
    assert_eq!(parse(&text).unwrap().len(), 2);
    let text = format!("{GOOD}\n\n{}\n", line("x-1", "do it", r#"["Sofa","Bead"]"#));
    assert_line_error(&text, 3, "unknown object type \"Bead\"");
}

#[test]
fn unknown_object_type_names_the_line_and_suggests_the_spelling() {
    let text = format!("{GOOD}\n{}\n", line("x-1", "do it", r#"["sofa"]"#));
    assert_line_error(&text, 2, "did you mean \"Sofa\"");
}

#[test]
fn duplicate_ids_name_both_lines() {
    let text = format!(
        "{GOOD}\n{}\n{}\n",
        line("x-1", "do it", r#"["Sofa"]"#),
        line("rest-sit-soft", "do it again", r#"["Bed"]"#)
    );
    assert_line_error(
        &text,
        3,
        "duplicate demand id \"rest-sit-soft\" (first on line 1)",
    );
}

#[test]
fn malformed_lines_name_the_line() {
    assert_line_error(&format!("{GOOD}\n{{not json\n"), 2, "not a demand");
    let missing = r#"{"id":"a","category":"c","requirement":"r","preference":"p","text":"t"}"#;
    assert_line_error(&format!("{GOOD}\n{missing}\n"), 2, "objects");
    assert_line_error(
        &format!("{}\n", line("a", "do it", "[]")),
        1,
        "objects is empty",
    );
    assert_line_error(
        &format!("{}\n", line("a", "do it.", r#"["Sofa"]"#)),
        1,
        "must not end with punctuation",
    );
    assert_line_error(
        &format!("{}\n", line("a", "Do it", r#"["Sofa"]"#)),
        1,
        "lowercase",
    );
    assert_line_error(
        &format!("{}\n", line("A b", "do it", r#"["Sofa"]"#)),
        1,
        "lowercase letters, digits",
    );
    assert_line_error(
        &format!("{}\n", line("a", "do it", r#"["Sofa","Sofa"]"#)),
        1,
        "listed twice",
    );
}

#[test]
fn an_empty_catalogue_is_an_error() {
    let err = parse("\n\n").unwrap_err();
    assert!(err.to_string().contains("no demands"), "{err}");
}

#[test]
fn the_committed_catalogue_is_valid_when_present() {
    let path = crate::common::committed_demands_path();
    if !path.exists() {
        eprintln!("data/demands/demands.jsonl is absent; skipping");
        return;
    }
    let c = DemandCatalogue::load(&path, Catalogue::embedded().object_types())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(c.len() >= 400, "{} demands", c.len());
}
