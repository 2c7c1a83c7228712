//! Dataset splits: the generation rules hold (disjoint houses, asset splits and demand pools;
//! satisfiable subtasks; the oracle budget; cross-room test-long), regeneration is byte
//! identical, and loading rejects bad files naming the line. Runs on mini splits from the
//! fixture catalogue, and on the committed dataset when it is present.

use std::collections::BTreeSet;

use tpmddn_bench::HouseSource;
use tpmddn_bench::episode::{SCHEMA_VERSION, Split};
use tpmddn_bench::generate::{
    DemandPool, GenerationSettings, SPLIT_NAMES, generate_split, load_splits, split_path,
    standard_splits,
};
use tpmddn_bench::goals::Footprint;
use tpmddn_bench::{BenchError, DemandCatalogue};
use tpmddn_core::scene::AgentConfig;
use tpmddn_simulator::{Catalogue, SimulatorEngine};

fn types() -> &'static [String] {
    Catalogue::embedded().object_types()
}

/// Checks every rule of issue 3 on a set of splits (any sizes).
fn check_rules(splits: &[Split], strict_sizes: bool) {
    let by: std::collections::BTreeMap<&str, &Split> = splits
        .iter()
        .map(|s| (s.header.split.as_str(), s))
        .collect();
    // Disjoint houses and seed ranges.
    let names: Vec<&str> = by.keys().copied().collect();
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            let ha = by[a].house_ids();
            let hb = by[b].house_ids();
            assert!(ha.is_disjoint(&hb), "{a} and {b} share houses");
            let (sa, sb) = (&by[a].header.settings, &by[b].header.settings);
            assert!(
                sa.seed_end <= sb.seed_start || sb.seed_end <= sa.seed_start,
                "{a} and {b} seed ranges overlap"
            );
        }
    }
    // Asset splits: train/val/test disjoint, test-long uses test assets.
    for s in splits {
        let want = match s.header.split.as_str() {
            "train" => "train",
            "val" => "val",
            _ => "test",
        };
        assert_eq!(s.header.settings.asset_split, want);
        assert!(s.episodes.iter().all(|e| e.house.asset_split == want));
        let pool = crate::common::pool_of(&s.header.split);
        for id in s.demand_ids() {
            assert_eq!(DemandPool::of(id), pool, "{id} in {}", s.header.split);
        }
    }
    // Test sub-demands unseen in train.
    if let (Some(train), Some(test)) = (by.get("train"), by.get("test")) {
        assert!(train.demand_ids().is_disjoint(&test.demand_ids()));
    }
    if let (Some(train), Some(t)) = (by.get("train"), by.get("test-long")) {
        assert!(train.demand_ids().is_disjoint(&t.demand_ids()));
    }
    if strict_sizes && let Some(test) = by.get("test") {
        assert_eq!(test.episodes.len(), 200);
        assert!(
            test.house_ids().len() >= 68,
            "{} houses",
            test.house_ids().len()
        );
        assert!(test.episodes.iter().all(|e| e.subtasks.len() == 3));
    }
    // Per episode: yaw, budget, satisfiable and not already satisfied at the start, objects
    // of the right types, cross-room for test-long.
    let engine = SimulatorEngine::default();
    let agent = AgentConfig::default();
    for s in splits {
        let budget = (f64::from(s.header.settings.max_steps) * 0.7).floor() as u32;
        assert_eq!(s.header.settings.oracle_budget, budget);
        for e in &s.episodes {
            assert_eq!(e.max_steps, s.header.settings.max_steps);
            assert!(
                e.oracle_steps <= budget,
                "{} needs {}",
                e.episode_id,
                e.oracle_steps
            );
            assert_eq!(e.start_pose.yaw_deg % 30.0, 0.0);
            let house = engine.house(&e.house, &agent).unwrap();
            assert!(house.pose_error(&e.start_pose, &agent).is_none());
            assert_eq!(
                house
                    .scene
                    .room_at(e.start_pose.x, e.start_pose.z)
                    .map(|r| r.id.as_str()),
                Some(e.start_room.as_str())
            );
            for st in &e.subtasks {
                let present: BTreeSet<u32> = house
                    .scene
                    .objects
                    .iter()
                    .filter(|o| st.object_types.contains(&o.object_type))
                    .map(|o| o.id)
                    .collect();
                let listed: BTreeSet<u32> = st.objects.iter().map(|o| o.id).collect();
                assert_eq!(present, listed, "{}", e.episode_id);
                for o in &st.objects {
                    let so = house.scene.object(o.id).unwrap();
                    assert_eq!(so.name, o.name);
                    let d = Footprint::of(so).distance(e.start_pose.x, e.start_pose.z);
                    assert!(
                        d > 1.5,
                        "{} starts within reach of {}",
                        e.episode_id,
                        o.name
                    );
                    if s.header.settings.cross_room {
                        assert_ne!(o.room_id.as_deref(), Some(e.start_room.as_str()));
                        assert!(o.room_id.is_some());
                    }
                }
            }
        }
    }
}

#[test]
fn mini_splits_follow_the_rules_and_regenerate_byte_for_byte() {
    let a = crate::common::mini_splits();
    check_rules(&a, false);
    let b = crate::common::mini_splits();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.to_jsonl().unwrap(), y.to_jsonl().unwrap());
    }
    // Round trip through the loader.
    for s in &a {
        let text = s.to_jsonl().unwrap();
        let back = Split::parse(&text, "x.jsonl", types()).unwrap();
        assert_eq!(&back, s);
        assert_eq!(back.to_jsonl().unwrap(), text);
    }
    let long = a.iter().find(|s| s.header.split == "test-long").unwrap();
    assert!(long.header.settings.cross_room);
    assert_eq!(long.header.settings.max_steps, 150);
}

#[test]
fn the_standard_plans_are_as_documented() {
    let plans = standard_splits();
    let names: Vec<&str> = plans.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, SPLIT_NAMES);
    let test = &plans[2];
    assert_eq!((test.episodes, test.subtasks, test.max_steps), (200, 3, 50));
    assert_eq!(plans[3].max_steps, 150);
    // Demand pools partition the ids deterministically.
    assert_eq!(
        DemandPool::of("rest-sit-soft"),
        DemandPool::of("rest-sit-soft")
    );
}

fn mini_test_text() -> String {
    let demands = crate::common::fixture_demands();
    let plan = crate::common::mini_plans().into_iter().nth(2).unwrap();
    let (split, _) = generate_split(
        &plan,
        &demands,
        Catalogue::embedded(),
        &GenerationSettings::default(),
        &mut |_| {},
    )
    .unwrap();
    split.to_jsonl().unwrap()
}

fn expect_line_error(text: &str, line: usize, needle: &str) {
    let err = Split::parse(text, "test.jsonl", types()).expect_err("should fail");
    assert_eq!(err.line_number(), Some(line), "{err}");
    let msg = err.to_string();
    assert!(msg.starts_with(&format!("test.jsonl:{line}:")), "{msg}");
    assert!(msg.contains(needle), "{msg} should mention {needle}");
}

fn edit_line(text: &str, line: usize, f: impl Fn(&mut serde_json::Value)) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == line {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                f(&mut v);
                serde_json::to_string(&v).unwrap()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn loading_rejects_bad_files_naming_the_line() {
    let text = mini_test_text();
    assert!(Split::parse(&text, "test.jsonl", types()).is_ok());
    let bad = edit_line(&text, 1, |v| {
        v["schema_version"] = (SCHEMA_VERSION + 1).into()
    });
    expect_line_error(&bad, 1, "unknown schema version 2");
    let bad = edit_line(&text, 1, |v| v["schema"] = "other".into());
    expect_line_error(&bad, 1, "schema");
    let bad = edit_line(&text, 3, |v| {
        v["subtasks"][1]["object_types"][0] = "Unicorn".into()
    });
    expect_line_error(&bad, 3, "unknown object type \"Unicorn\"");
    let bad = edit_line(&text, 4, |v| {
        v["subtasks"][0]["objects"] = serde_json::json!([])
    });
    expect_line_error(&bad, 4, "unsatisfiable");
    let first_id = serde_json::from_str::<serde_json::Value>(text.lines().nth(1).unwrap()).unwrap()
        ["episode_id"]
        .clone();
    let bad = edit_line(&text, 5, |v| v["episode_id"] = first_id.clone());
    expect_line_error(
        &bad,
        5,
        "duplicate episode id \"test-0000\" (first on line 2)",
    );
    let bad = edit_line(&text, 2, |v| v["start_pose"]["yaw_deg"] = 45.0.into());
    expect_line_error(&bad, 2, "multiple of 30");
    let bad = edit_line(&text, 2, |v| v["house"]["seed"] = 7.into());
    expect_line_error(&bad, 2, "does not match");
    // A house given by its scene (a custom episode's) is not for split files.
    let bad = edit_line(&text, 2, |v| {
        v["house"]["scene"] = serde_json::json!({"Ithor": {"scene": "FloorPlan1"}})
    });
    expect_line_error(&bad, 2, "split files hold generated houses only");
    let bad = edit_line(&text, 3, |v| {
        v["subtasks"] = serde_json::json!([v["subtasks"][0].clone()])
    });
    expect_line_error(&bad, 3, "1 subtasks");
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "{\"episode_id\": 3";
    expect_line_error(&lines.join("\n"), 3, "not an episode");
    let truncated: String = text.lines().take(3).collect::<Vec<_>>().join("\n");
    let err = Split::parse(&truncated, "test.jsonl", types()).unwrap_err();
    assert!(matches!(err, BenchError::File { .. }), "{err}");
    assert!(err.to_string().contains("announces 5 episodes"), "{err}");
    assert!(Split::parse("", "test.jsonl", types()).is_err());
}

#[test]
fn the_committed_dataset_follows_the_rules() {
    let dir = crate::common::committed_dir();
    if !split_path(&dir, "test").exists() {
        eprintln!("data/tpmddn-v1 is absent; skipping");
        return;
    }
    let splits: Vec<Split> = load_splits(&dir, &SPLIT_NAMES, types())
        .unwrap_or_else(|e| panic!("{e}"))
        .into_values()
        .collect();
    check_rules(&splits, true);
}

/// Regenerates the committed `test` and `test-long` splits and compares bytes (all four:
/// `tpmddn dataset generate --check`, or this test with `--ignored`).
fn regenerates(names: &[&str]) {
    let dir = crate::common::committed_dir();
    let demands_path = crate::common::committed_demands_path();
    if !split_path(&dir, "test").exists() || !demands_path.exists() {
        eprintln!("data/tpmddn-v1 or the demand catalogue is absent; skipping");
        return;
    }
    let demands = DemandCatalogue::load(&demands_path, types()).unwrap();
    for plan in standard_splits()
        .iter()
        .filter(|p| names.contains(&p.name.as_str()))
    {
        let (split, _) = generate_split(
            plan,
            &demands,
            Catalogue::embedded(),
            &GenerationSettings::default(),
            &mut |_| {},
        )
        .unwrap();
        let committed = std::fs::read_to_string(split_path(&dir, &plan.name)).unwrap();
        assert!(
            split.to_jsonl().unwrap() == committed,
            "regenerated {} differs from the committed file",
            plan.name
        );
    }
}

#[test]
fn the_committed_test_splits_regenerate_byte_for_byte() {
    regenerates(&["test", "test-long"]);
}

#[test]
#[ignore = "regenerates train and val too (slow in debug builds)"]
fn every_committed_split_regenerates_byte_for_byte() {
    regenerates(&SPLIT_NAMES);
}

/// A house given by its scene (a custom episode's) keeps it through JSON; a generated house
/// writes no `scene` field, so split files keep their format.
#[test]
fn episode_houses_of_scenes_round_trip_and_generated_ones_write_no_scene() {
    use tpmddn_bench::episode::EpisodeHouse;
    use tpmddn_core::scene::SceneSource;
    let generated = EpisodeHouse::new(7, 3, tpmddn_simulator::catalogue::AssetSplit::Test);
    let text = serde_json::to_string(&generated).unwrap();
    assert!(!text.contains("scene"), "{text}");
    assert_eq!(
        serde_json::from_str::<EpisodeHouse>(&text).unwrap(),
        generated
    );
    assert!(matches!(
        generated.scene_source(),
        SceneSource::Generated { seed: 7, .. }
    ));
    let scene = SceneSource::HouseJson {
        name: "mine.json".into(),
        json: "{}".into(),
    };
    let custom = EpisodeHouse::of_scene(scene.clone(), "mine.json", 2);
    assert_eq!(custom.scene_source(), scene);
    let text = serde_json::to_string(&custom).unwrap();
    assert_eq!(serde_json::from_str::<EpisodeHouse>(&text).unwrap(), custom);
}
