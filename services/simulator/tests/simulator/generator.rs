//! The generator's promises, checked over many seeds: determinism, reachability of every room,
//! no overlapping floor objects, and a lossless round trip through house JSON.

use tpmddn_core::scene::AgentConfig;
use tpmddn_simulator::Catalogue;
use tpmddn_simulator::catalogue::AssetSplit;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::generator::{GeneratorConfig, generate_house, house_to_json};
use tpmddn_simulator::house::parse_house;
use tpmddn_simulator::scene::Scene;

fn prepared(seed: u64, rooms: Option<u32>, split: Option<AssetSplit>) -> (String, PreparedHouse) {
    let config = GeneratorConfig {
        rooms,
        asset_split: split,
    };
    let house = generate_house(seed, &config, Catalogue::embedded()).unwrap();
    let json = house_to_json(&house);
    let scene = Scene::from_house(&format!("seed {seed}"), &house, Catalogue::embedded()).unwrap();
    let agent = AgentConfig::default();
    (
        json,
        PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m),
    )
}

#[test]
fn same_seed_gives_byte_identical_json_and_different_seeds_differ() {
    let config = GeneratorConfig {
        rooms: Some(6),
        asset_split: Some(AssetSplit::Train),
    };
    let a = house_to_json(&generate_house(42, &config, Catalogue::embedded()).unwrap());
    let b = house_to_json(&generate_house(42, &config, Catalogue::embedded()).unwrap());
    assert_eq!(a, b);
    let c = house_to_json(&generate_house(43, &config, Catalogue::embedded()).unwrap());
    assert_ne!(a, c);
}

#[test]
fn every_room_is_reachable_from_every_other() {
    for seed in 0..80u64 {
        let rooms = Some(1 + (seed % 10) as u32);
        let (_, p) = prepared(seed, rooms, None);
        let (labels, _) = p.grid.components();
        let mut sizes = std::collections::BTreeMap::new();
        for &l in labels.iter().filter(|l| **l != u32::MAX) {
            *sizes.entry(l).or_insert(0usize) += 1;
        }
        let main = sizes
            .iter()
            .max_by_key(|(_, n)| **n)
            .map(|(l, _)| *l)
            .unwrap();
        for room in &p.scene.rooms {
            let (mut in_main, mut total) = (0, 0);
            for r in 0..p.grid.rows {
                for c in 0..p.grid.cols {
                    let [x, z] = p.grid.center_of(c, r);
                    if p.grid.is_free(c, r) && room.contains(x, z) {
                        total += 1;
                        in_main += usize::from(labels[r * p.grid.cols + c] == main);
                    }
                }
            }
            assert!(
                total > 0,
                "seed {seed}: room {} has no navigable cell",
                room.id
            );
            assert!(
                in_main * 10 >= total * 9,
                "seed {seed}: room {} has only {in_main} of {total} navigable cells connected to the rest",
                room.id
            );
        }
    }
}

#[test]
fn floor_objects_never_overlap_each_other_or_leave_their_room() {
    for seed in 100..140u64 {
        let (_, p) = prepared(seed, Some(1 + (seed % 10) as u32), Some(AssetSplit::Val));
        let floor: Vec<_> = p
            .scene
            .items()
            .filter(|o| o.parent.is_none() && o.center[1] - o.aabb_size[1] / 2.0 < 0.05)
            .collect();
        for (i, a) in floor.iter().enumerate() {
            let room = p
                .scene
                .room_at(a.center[0], a.center[2])
                .unwrap_or_else(|| panic!("seed {seed}: {} is outside every room", a.name));
            let (ax0, ax1) = (
                a.center[0] - a.aabb_size[0] / 2.0,
                a.center[0] + a.aabb_size[0] / 2.0,
            );
            let (az0, az1) = (
                a.center[2] - a.aabb_size[2] / 2.0,
                a.center[2] + a.aabb_size[2] / 2.0,
            );
            for corner in [
                [ax0 + 1e-3, az0 + 1e-3],
                [ax1 - 1e-3, az1 - 1e-3],
                [ax0 + 1e-3, az1 - 1e-3],
                [ax1 - 1e-3, az0 + 1e-3],
            ] {
                assert!(
                    room.contains(corner[0], corner[1]),
                    "seed {seed}: {} sticks out of {}",
                    a.name,
                    room.id
                );
            }
            for b in &floor[i + 1..] {
                let overlap_x = (ax1.min(b.center[0] + b.aabb_size[0] / 2.0)
                    - ax0.max(b.center[0] - b.aabb_size[0] / 2.0))
                .max(0.0);
                let overlap_z = (az1.min(b.center[2] + b.aabb_size[2] / 2.0)
                    - az0.max(b.center[2] - b.aabb_size[2] / 2.0))
                .max(0.0);
                assert!(
                    overlap_x * overlap_z < 1e-9,
                    "seed {seed}: {} overlaps {}",
                    a.name,
                    b.name
                );
            }
        }
    }
}

#[test]
fn assets_come_from_the_chosen_split() {
    for split in AssetSplit::ALL {
        let house = generate_house(
            7,
            &GeneratorConfig {
                rooms: Some(5),
                asset_split: Some(split),
            },
            Catalogue::embedded(),
        )
        .unwrap();
        let mut stack: Vec<_> = house.objects.iter().collect();
        while let Some(o) = stack.pop() {
            let asset = Catalogue::embedded().asset(&o.asset_id).unwrap();
            assert!(asset.in_split(split), "{} is not in {split}", o.asset_id);
            stack.extend(o.children.iter());
        }
    }
}

#[test]
fn generated_house_round_trips_through_json() {
    for seed in [3u64, 8, 21] {
        let config = GeneratorConfig {
            rooms: Some(7),
            asset_split: None,
        };
        let house = generate_house(seed, &config, Catalogue::embedded()).unwrap();
        let json = house_to_json(&house);
        let back = parse_house("round trip", &json).unwrap();
        assert_eq!(back, house);
        assert_eq!(house_to_json(&back), json);
        let a = Scene::from_house("a", &house, Catalogue::embedded()).unwrap();
        let b = Scene::from_house("a", &back, Catalogue::embedded()).unwrap();
        assert_eq!(a, b);
        // AI2-THOR's schema markers are present.
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["metadata"]["schema"], "1.0.0");
        assert!(v["rooms"][0]["floorPolygon"].is_array());
        assert!(
            v["doors"]
                .as_array()
                .unwrap()
                .iter()
                .all(|d| d["holePolygon"].as_array().unwrap().len() == 2)
        );
    }
}

#[test]
fn rooms_have_their_types_and_anchor_furniture() {
    let mut beds = 0;
    let mut bedrooms = 0;
    for seed in 0..20u64 {
        let (_, p) = prepared(seed, Some(6), None);
        let types: Vec<&str> = p.scene.rooms.iter().map(|r| r.room_type.as_str()).collect();
        assert!(
            types.contains(&"Kitchen") && types.contains(&"LivingRoom"),
            "seed {seed}: {types:?}"
        );
        for room in p.scene.rooms.iter().filter(|r| r.room_type == "Bedroom") {
            bedrooms += 1;
            beds +=
                usize::from(p.scene.items().any(|o| {
                    o.object_type == "Bed" && o.room_id.as_deref() == Some(room.id.as_str())
                }));
        }
    }
    assert!(
        beds * 10 >= bedrooms * 9,
        "{beds} beds in {bedrooms} bedrooms"
    );
}

#[test]
fn bad_room_count_is_an_error() {
    let err = generate_house(
        1,
        &GeneratorConfig {
            rooms: Some(11),
            asset_split: None,
        },
        Catalogue::embedded(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("rooms must be 1 to 10"), "{err}");
    assert!(
        generate_house(
            1,
            &GeneratorConfig {
                rooms: Some(0),
                asset_split: None
            },
            Catalogue::embedded()
        )
        .is_err()
    );
}
