//! The TP-MDDN home simulator.
//!
//! Scenes come from three sources: the seeded ProcTHOR-style [`generator`], AI2-THOR house JSON
//! files ([`house`]), and the 120 iTHOR rooms of the [`catalogue`]. A [`scene::Scene`] is
//! prepared once (collision world, navigable grid, renderer) and shared by every session on it;
//! [`engine::SimulatorEngine`] serves many sessions and implements the `Simulator` port.
//!
//! Conventions are AI2-THOR's: y up, floor x–z, metres, yaw about +y in degrees (0 faces +z,
//! 90 faces +x), camera horizon in degrees positive looking down.

pub mod catalogue;
pub mod engine;
pub mod generator;
pub mod house;
pub mod images;
pub mod mesh;
pub mod nav;
pub mod procthor_import;
pub mod render;
pub mod scene;

pub use catalogue::Catalogue;
pub use engine::SimulatorEngine;
