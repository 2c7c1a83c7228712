//! Real houses: every AI2-THOR/ProcTHOR house in `../shared/data/houses/` and every iTHOR room
//! of the catalogue loads, and its navigable grid is usable.

use std::path::PathBuf;

use tpmddn_core::scene::AgentConfig;
use tpmddn_simulator::Catalogue;
use tpmddn_simulator::engine::PreparedHouse;
use tpmddn_simulator::house::read_house_file;
use tpmddn_simulator::scene::Scene;

fn shared_houses() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/houses");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "SKIPPED: {} is absent; the shared AI2-THOR houses are not on this machine",
            dir.display()
        );
        None
    }
}

#[test]
fn every_shared_house_loads() {
    let Some(dir) = shared_houses() else { return };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let agent = AgentConfig::default();
    let mut houses = 0;
    for file in &files {
        for (i, house) in read_house_file(file).unwrap().iter().enumerate() {
            let scene = Scene::from_house(
                &format!("{}#{i}", file.display()),
                house,
                Catalogue::embedded(),
            )
            .unwrap_or_else(|e| panic!("{e}"));
            assert!(!scene.rooms.is_empty());
            assert!(scene.items().count() > 0, "{}: no objects", scene.house_id);
            let prepared = PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m);
            assert!(
                prepared.grid.free_area_m2() > 1.0,
                "{}: no navigable floor",
                prepared.scene.house_id
            );
            houses += 1;
        }
    }
    assert_eq!(
        houses, 601,
        "expected the 601 houses of ../shared/data/houses"
    );
}

#[test]
fn a_typed_procthor_house_keeps_its_types_and_children() {
    let Some(dir) = shared_houses() else { return };
    let house = &read_house_file(&dir.join("procthor_train_1.json")).unwrap()[0];
    let scene = Scene::from_house("procthor_train_1", house, Catalogue::embedded()).unwrap();
    assert_eq!(scene.rooms.len(), 10);
    let book = scene
        .items()
        .find(|o| o.name == "Book|surface|2|0")
        .unwrap();
    assert_eq!(book.object_type, "Book");
    let parent = scene.object(book.parent.unwrap()).unwrap();
    assert_eq!(parent.object_type, "CounterTop");
    // Doors cut walkable gaps: 8 doors in the file.
    assert_eq!(
        scene
            .objects
            .iter()
            .filter(|o| o.object_type == "Doorway")
            .count(),
        8
    );
}

#[test]
fn a_malformed_house_file_names_the_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.jsonl");
    std::fs::write(&path, "{\"rooms\": [], \"walls\": []}\n{\"rooms\": [{\"id\": \"room|1\", \"roomType\": 5}], \"walls\": []}\n").unwrap();
    let e = read_house_file(&path).unwrap_err().to_string();
    assert!(
        e.contains("broken.jsonl") && e.contains("line 2") && e.contains("roomType"),
        "{e}"
    );
    let e = read_house_file(&dir.path().join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.json"), "{e}");
}

#[test]
fn every_ithor_room_loads_with_navigable_floor() {
    let agent = AgentConfig::default();
    let rooms = Catalogue::embedded().ithor_rooms();
    assert_eq!(rooms.len(), 120);
    for room in rooms {
        let scene = Scene::from_ithor(room);
        assert!(scene.items().count() > 10, "{}", room.scene);
        let prepared = PreparedHouse::new(scene, agent.radius_m, agent.grid_cell_m);
        assert!(
            prepared.grid.free_area_m2() > 1.0,
            "{}: {} m² navigable",
            room.scene,
            prepared.grid.free_area_m2()
        );
    }
}
