//! On-CPU time of affordance map + A* on the benchmark's 20 m × 20 m house at 5 cm, read from
//! `/proc/thread-self/schedstat` (nanoseconds the thread ran), so that other processes sharing
//! the machine do not inflate it the way they inflate criterion's wall-clock figures.
//!
//! `cargo run --release -p tpmddn-planner --example plan_cpu_time [ITERATIONS]` (Linux only).

use std::hint::black_box;

use tpmddn_core::AgentPose;
use tpmddn_core::planning::{PlanTarget, PlannerSettings};
use tpmddn_planner::search::plan_path;
use tpmddn_planner::{AffordanceMap, AffordancePlanner, Sampling};

#[path = "../benches/common/house.rs"]
mod house;

fn on_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

fn measure(name: &str, iterations: u32, mut f: impl FnMut()) {
    f();
    let (Some(t0), w0) = (on_cpu_ns(), std::time::Instant::now()) else {
        eprintln!("/proc/thread-self/schedstat is not readable here");
        return;
    };
    for _ in 0..iterations {
        f();
    }
    let t1 = on_cpu_ns().unwrap_or(t0);
    let cpu = (t1 - t0) as f64 / 1e6 / f64::from(iterations);
    let wall = w0.elapsed().as_secs_f64() * 1e3 / f64::from(iterations);
    println!("{name:<32} {cpu:>7.2} ms on CPU, {wall:>7.2} ms wall (mean of {iterations})");
}

fn main() {
    let iterations = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100);
    let grid = house::house();
    let settings = PlannerSettings::default();
    let start = AgentPose::new(0.6, 3.5, 0.0);
    let target = PlanTarget::point([18.5, 18.5], "DiningTable");
    let start_cell = grid
        .geometry
        .cell_of(start.x, start.z)
        .expect("start on the grid");
    measure("affordance_map", iterations, || {
        black_box(AffordanceMap::compute(&grid, &target, settings.tau_obs_m));
    });
    let map = AffordanceMap::compute(&grid, &target, settings.tau_obs_m);
    measure("astar", iterations, || {
        black_box(plan_path(&grid, &map, start_cell, &settings).ok());
    });
    measure("affordance_plus_astar", iterations, || {
        let map = AffordanceMap::compute(&grid, &target, settings.tau_obs_m);
        black_box(plan_path(&grid, &map, start_cell, &settings).ok());
    });
    measure("full_plan_with_actions", iterations, || {
        black_box(
            AffordancePlanner
                .plan_on(&grid, &start, &target, &settings, Sampling::Normal)
                .ok(),
        );
    });
}
