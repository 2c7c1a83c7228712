//! Affordance map + A* on a 20 m × 20 m house at 5 cm cells (400 × 400 cells), across the
//! house; goal <= 10 ms on one core. Also the pieces alone (distance transform, affordance map,
//! A*, and A* over the `pathfinding` crate for comparison) and the full plan with waypoints and
//! actions.
//!
//! `cargo bench -p tpmddn-planner --bench planner`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use tpmddn_core::AgentPose;
use tpmddn_core::planning::{GridCell, PlanTarget, PlannerSettings};
use tpmddn_planner::edt::squared_edt;
use tpmddn_planner::search::{plan_path, plan_path_reference};
use tpmddn_planner::{AffordanceMap, AffordancePlanner, Sampling};

#[path = "common/house.rs"]
mod house;
use house::house;

fn bench(c: &mut Criterion) {
    let grid = house();
    let settings = PlannerSettings::default();
    // From the first room's free corner to the table of the far corner room (18.5, 18.5).
    let start = AgentPose::new(0.6, 3.5, 0.0);
    let target = PlanTarget::point([18.5, 18.5], "DiningTable");
    let planner = AffordancePlanner;
    let report = planner
        .plan_on(&grid, &start, &target, &settings, Sampling::Normal)
        .expect("plan");
    let Some(plan) = report.plan() else {
        panic!("no path across the house: {:?}", report.outcome);
    };
    eprintln!(
        "house 20 m x 20 m at 5 cm: path {:.1} m, {} waypoints, {} actions, {} cells expanded",
        plan.path_length_m,
        plan.waypoints.len(),
        plan.actions.len(),
        report.expansions
    );
    let start_cell = grid.geometry.cell_of(start.x, start.z).expect("start");
    c.bench_function("edt_400x400", |b| {
        b.iter(|| {
            black_box(squared_edt(400, 400, |i| {
                grid.cells[i] == GridCell::Obstacle
            }))
        })
    });
    c.bench_function("affordance_map_400x400", |b| {
        b.iter(|| black_box(AffordanceMap::compute(&grid, &target, settings.tau_obs_m)))
    });
    let map = AffordanceMap::compute(&grid, &target, settings.tau_obs_m);
    c.bench_function("astar_across_400x400", |b| {
        b.iter(|| black_box(plan_path(&grid, &map, start_cell, &settings).expect("path")))
    });
    c.bench_function("astar_reference_pathfinding_crate_400x400", |b| {
        b.iter(|| black_box(plan_path_reference(&grid, &map, start_cell, &settings).expect("path")))
    });
    c.bench_function("affordance_plus_astar_400x400", |b| {
        b.iter(|| {
            let map = AffordanceMap::compute(&grid, &target, settings.tau_obs_m);
            black_box(plan_path(&grid, &map, start_cell, &settings).expect("path"))
        })
    });
    c.bench_function("full_plan_with_actions_400x400", |b| {
        b.iter(|| {
            black_box(
                planner
                    .plan_on(&grid, &start, &target, &settings, Sampling::Normal)
                    .expect("plan"),
            )
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
