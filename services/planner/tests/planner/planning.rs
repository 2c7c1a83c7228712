//! Planning on hand-made grids: paths, waypoints and actions that track them; typed answers
//! for bad input; the Adaptive Error Corrector.

use tpmddn_core::planning::{
    CorrectOutcome, CorrectRequest, Correction, FailureEvent, GridCell, GridGeometry, NoPathReason,
    PlanOutcome, PlanRequest, PlanTarget, Planner, PlannerSettings, PlanningGrid,
};
use tpmddn_core::{Action, ActionFeedback, AgentPose, ErrorKind};
use tpmddn_planner::motion::{kinematics, move_is_safe};
use tpmddn_planner::{AffordancePlanner, PlanReport, Sampling};

const CELL: f64 = 0.05;

/// A `w` × `d` metre room at 5 cm with walls one cell thick on its border; navigable where
/// the centre is at least 0.25 m from a wall cell.
fn room(w: f64, d: f64) -> PlanningGrid {
    let cols = (w / CELL).round() as usize;
    let rows = (d / CELL).round() as usize;
    let geometry = GridGeometry {
        origin_xz: [0.0, 0.0],
        cell_m: CELL,
        cols,
        rows,
    };
    let mut grid = PlanningGrid::filled(geometry, GridCell::Unknown).unwrap();
    for r in 0..rows {
        for c in 0..cols {
            if c == 0 || r == 0 || c == cols - 1 || r == rows - 1 {
                grid.set(c, r, GridCell::Obstacle);
            }
        }
    }
    refresh(&mut grid);
    grid
}

/// Re-derives the navigable cells: not an obstacle and >= 0.25 m from every obstacle cell.
fn refresh(grid: &mut PlanningGrid) {
    let g = grid.geometry;
    let sq =
        tpmddn_planner::edt::squared_edt(g.cols, g.rows, |i| grid.cells[i] == GridCell::Obstacle);
    for (cell, d) in grid.cells.iter_mut().zip(sq) {
        if *cell != GridCell::Obstacle {
            *cell = if d.sqrt() * CELL >= 0.25 {
                GridCell::Navigable
            } else {
                GridCell::Unknown
            };
        }
    }
}

fn wall(grid: &mut PlanningGrid, x0: f64, z0: f64, x1: f64, z1: f64) {
    let g = grid.geometry;
    for r in 0..g.rows {
        for c in 0..g.cols {
            let [x, z] = g.center_of(c, r);
            if x >= x0 && x <= x1 && z >= z0 && z <= z1 {
                grid.set(c, r, GridCell::Obstacle);
            }
        }
    }
}

fn plan(grid: &PlanningGrid, start: AgentPose, target: [f64; 2]) -> PlanReport {
    AffordancePlanner
        .plan_on(
            grid,
            &start,
            &PlanTarget::point(target, "Sofa"),
            &PlannerSettings::default(),
            Sampling::Normal,
        )
        .unwrap()
}

fn reason(report: &PlanReport) -> NoPathReason {
    match &report.outcome {
        PlanOutcome::NoPath(n) => n.reason,
        PlanOutcome::Plan(p) => panic!(
            "expected no path, got a plan of {} actions",
            p.actions.len()
        ),
    }
}

/// Replays `actions` from `start` with the planner's kinematics, checking every move is safe.
fn replay(grid: &PlanningGrid, start: AgentPose, actions: &[Action]) -> AgentPose {
    let mut pose = start;
    for a in actions {
        let next = kinematics(&pose, *a, 0.25, 30.0);
        if *a == Action::MoveAhead {
            assert!(
                move_is_safe(grid, [pose.x, pose.z], [next.x, next.z]),
                "unsafe move from {pose:?}"
            );
        }
        pose = next;
    }
    pose
}

#[test]
fn a_plan_around_a_wall_tracks_its_waypoints() {
    let mut grid = room(8.0, 6.0);
    // A wall across the middle with a gap at the top.
    wall(&mut grid, 3.9, 0.0, 4.1, 4.5);
    refresh(&mut grid);
    let start = AgentPose::new(1.0, 1.0, 90.0);
    let target = [7.0, 1.0];
    let report = plan(&grid, start, target);
    let plan = report.plan().expect("a path through the gap");
    // The path goes round the wall's end.
    assert!(plan.path.iter().any(|p| p[1] > 4.5));
    assert!(plan.path_length_m > 9.0, "{}", plan.path_length_m);
    // Waypoints every 4 move steps (1 m) of path, the last the goal.
    assert_eq!(plan.waypoints.last(), Some(&plan.goal));
    assert_eq!(plan.waypoints.len(), plan.waypoint_action_ends.len());
    let expected = (plan.path_length_m / 1.0).ceil() as usize;
    assert!(
        plan.waypoints.len().abs_diff(expected) <= 1,
        "{} vs {expected}",
        plan.waypoints.len()
    );
    // The goal is the reachable cell nearest the target point (which is free here).
    assert!(((plan.goal[0] - 7.0).abs() + (plan.goal[1] - 1.0).abs()) < 0.1);
    // The actions are only moves and turns, each waypoint is reached, every move is safe.
    assert!(plan.actions.iter().all(|a| matches!(
        a,
        Action::MoveAhead | Action::RotateLeft | Action::RotateRight
    )));
    let mut pose = start;
    let mut done = 0usize;
    for (w, end) in plan.waypoints.iter().zip(&plan.waypoint_action_ends) {
        pose = replay(&grid, pose, &plan.actions[done..*end as usize]);
        done = *end as usize;
        assert!(
            pose.distance_xz(w[0], w[1]) <= 0.2 + 1e-9,
            "waypoint {w:?} missed: {pose:?}"
        );
    }
    assert!(pose.distance_xz(plan.goal[0], plan.goal[1]) <= 0.15 + 1e-9);
    assert_eq!(report.trajectory.last(), Some(&pose));
}

#[test]
fn corrected_plans_sample_the_initial_segment_finer() {
    let grid = room(8.0, 3.0);
    let start = AgentPose::new(1.0, 1.5, 90.0);
    let report = AffordancePlanner
        .plan_on(
            &grid,
            &start,
            &PlanTarget::point([7.0, 1.5], "Sofa"),
            &PlannerSettings::default(),
            Sampling::Corrected,
        )
        .unwrap();
    let plan = report.plan().unwrap();
    let mut prev = [start.x, start.z];
    let gaps: Vec<f64> = plan
        .waypoints
        .iter()
        .map(|w| {
            let d = ((w[0] - prev[0]).powi(2) + (w[1] - prev[1]).powi(2)).sqrt();
            prev = *w;
            d
        })
        .collect();
    // n_block = 1 step (0.25 m) for the first 3 waypoints, n_waypoint = 4 steps (1 m) after.
    for g in &gaps[..3] {
        assert!((g - 0.25).abs() < 0.06, "{gaps:?}");
    }
    for g in &gaps[3..gaps.len() - 1] {
        assert!((g - 1.0).abs() < 0.06, "{gaps:?}");
    }
}

#[test]
fn bad_input_gets_typed_answers() {
    let grid = room(6.0, 4.0);
    let start = AgentPose::new(1.0, 1.0, 0.0);
    // Target outside the map.
    assert_eq!(
        reason(&plan(&grid, start, [40.0, 1.0])),
        NoPathReason::TargetOutsideMap
    );
    // Start far from any navigable cell (outside the map).
    assert_eq!(
        reason(&plan(&grid, AgentPose::new(-5.0, -5.0, 0.0), [3.0, 2.0])),
        NoPathReason::StartNotNavigable
    );
    // An empty grid and a grid with nothing navigable.
    let empty = PlanningGrid::filled(
        GridGeometry {
            origin_xz: [0.0, 0.0],
            cell_m: 0.05,
            cols: 0,
            rows: 0,
        },
        GridCell::Unknown,
    )
    .unwrap();
    assert_eq!(
        reason(&plan(&empty, start, [1.0, 1.0])),
        NoPathReason::NoMap
    );
    let blind = PlanningGrid::filled(grid.geometry, GridCell::Unknown).unwrap();
    assert_eq!(
        reason(&plan(&blind, start, [1.0, 1.0])),
        NoPathReason::NoMap
    );
    // A target inside a closed box: unreachable.
    let mut boxed = room(8.0, 6.0);
    wall(&mut boxed, 5.0, 2.0, 5.1, 5.0);
    wall(&mut boxed, 7.4, 2.0, 7.5, 5.0);
    wall(&mut boxed, 5.0, 2.0, 7.5, 2.1);
    wall(&mut boxed, 5.0, 4.9, 7.5, 5.0);
    refresh(&mut boxed);
    assert_eq!(
        reason(&plan(&boxed, start, [6.25, 3.5])),
        NoPathReason::Unreachable
    );
    // A target amid obstacles with no affordable cell within the goal radius.
    let mut solid = room(10.0, 6.0);
    wall(&mut solid, 5.0, 0.0, 10.0, 6.0);
    refresh(&mut solid);
    assert_eq!(
        reason(&plan(&solid, start, [8.5, 3.0])),
        NoPathReason::NoAffordance
    );
    // A search budget too small: unreachable, said so.
    let settings = PlannerSettings {
        max_expansions: 50,
        ..PlannerSettings::default()
    };
    let r = AffordancePlanner
        .plan_on(
            &grid,
            &start,
            &PlanTarget::point([5.0, 3.0], "x"),
            &settings,
            Sampling::Normal,
        )
        .unwrap();
    match r.outcome {
        PlanOutcome::NoPath(n) => {
            assert_eq!(n.reason, NoPathReason::Unreachable);
            assert!(n.detail.contains("budget"), "{}", n.detail);
        }
        PlanOutcome::Plan(_) => panic!("planned with 50 expansions"),
    }
    // Malformed requests are errors, not answers.
    let bad = PlannerSettings {
        tau_obs_m: f64::NAN,
        ..PlannerSettings::default()
    };
    let e = AffordancePlanner
        .plan_on(
            &grid,
            &start,
            &PlanTarget::point([3.0, 2.0], "x"),
            &bad,
            Sampling::Normal,
        )
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    let e = AffordancePlanner
        .plan_on(
            &grid,
            &AgentPose::new(f64::NAN, 1.0, 0.0),
            &PlanTarget::point([3.0, 2.0], "x"),
            &PlannerSettings::default(),
            Sampling::Normal,
        )
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    let mut broken = grid.clone();
    broken.cells.pop();
    let e = AffordancePlanner
        .plan_on(
            &broken,
            &start,
            &PlanTarget::point([3.0, 2.0], "x"),
            &PlannerSettings::default(),
            Sampling::Normal,
        )
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
}

fn block() -> tokio_free::Block {
    tokio_free::Block
}

/// A minimal executor for the async ports (their implementations here never await).
mod tokio_free {
    use std::future::Future;
    use std::pin::pin;
    use std::task::{Context, Poll, Waker};

    pub struct Block;
    impl Block {
        pub fn on<F: Future>(&self, f: F) -> F::Output {
            let mut f = pin!(f);
            let mut cx = Context::from_waker(Waker::noop());
            loop {
                if let Poll::Ready(v) = f.as_mut().poll(&mut cx) {
                    return v;
                }
            }
        }
    }
}

#[test]
fn the_planner_port_answers_no_map_without_a_grid() {
    let request = PlanRequest {
        episode_id: "e1".into(),
        start: AgentPose::new(1.0, 1.0, 0.0),
        target: PlanTarget::point([2.0, 2.0], "Sofa"),
        settings: PlannerSettings::default(),
        grid: None,
        include_affordance: false,
    };
    match block().on(AffordancePlanner.plan(request.clone())).unwrap() {
        PlanOutcome::NoPath(n) => assert_eq!(n.reason, NoPathReason::NoMap),
        PlanOutcome::Plan(_) => panic!("planned without a map"),
    }
    let with_grid = PlanRequest {
        grid: Some(room(4.0, 4.0)),
        include_affordance: true,
        ..request
    };
    match block().on(AffordancePlanner.plan(with_grid)).unwrap() {
        PlanOutcome::Plan(p) => {
            let a = p.affordance.expect("asked for the affordance map");
            assert_eq!(a.values.len(), a.geometry.len());
            assert!(
                a.values
                    .iter()
                    .all(|v| *v == 0.0 || (0.1..=1.0).contains(v))
            );
        }
        PlanOutcome::NoPath(n) => panic!("{n:?}"),
    }
}

#[test]
fn block_correct_marks_the_obstacle_and_replans_around_it() {
    // The planner's grid misses a wall across the room; the agent walks into it.
    let known = room(8.0, 6.0);
    let start = AgentPose::new(3.6, 1.5, 90.0);
    let target = PlanTarget::point([7.0, 1.5], "Sofa");
    let mut grid = known.clone();
    let settings = PlannerSettings::default();
    let report = AffordancePlanner
        .correct_in_place(
            &mut grid,
            &start,
            Action::MoveAhead,
            ActionFeedback::Obstructed,
            &target,
            &settings,
            &[],
        )
        .unwrap();
    assert_eq!(report.response.correction, Correction::BlockCorrect);
    assert!(report.marked.obstacle_cells > 0);
    // The cells ahead are obstacles now; the agent's own cell stays navigable.
    assert_eq!(grid.at(3.6 + 0.35, 1.5), GridCell::Obstacle);
    assert_eq!(grid.at(3.6, 1.5), GridCell::Navigable);
    let Some(CorrectOutcome::Plan(plan)) = report.response.outcome else {
        panic!("no corrected plan: {:?}", report.response.outcome);
    };
    // The new plan does not repeat the failed move: its first move is not straight ahead.
    let first_move = plan
        .actions
        .iter()
        .position(|a| *a == Action::MoveAhead)
        .unwrap();
    assert!(
        first_move > 0,
        "the corrected plan moves straight into the obstacle again"
    );
    // The initial segment is sampled every n_block = 1 step.
    let d = ((plan.waypoints[0][0] - start.x).powi(2) + (plan.waypoints[0][1] - start.z).powi(2))
        .sqrt();
    assert!(d < 0.35, "first waypoint {d} m away");
}

#[test]
fn the_corrector_switches_off_and_detects_loops() {
    let mut grid = room(6.0, 4.0);
    let pose = AgentPose::new(2.0, 2.0, 90.0);
    let target = PlanTarget::point([5.0, 2.0], "Sofa");
    let off = PlannerSettings {
        block_correct: false,
        beyond_correct: false,
        ..PlannerSettings::default()
    };
    for feedback in [ActionFeedback::Obstructed, ActionFeedback::OutOfBounds] {
        let r = AffordancePlanner
            .correct_in_place(
                &mut grid,
                &pose,
                Action::MoveAhead,
                feedback,
                &target,
                &off,
                &[],
            )
            .unwrap();
        assert_eq!(r.response.correction, Correction::Disabled);
        assert!(r.response.outcome.is_none());
    }
    // Success is not something to correct.
    let e = AffordancePlanner
        .correct_in_place(
            &mut grid,
            &pose,
            Action::MoveAhead,
            ActionFeedback::Success,
            &target,
            &PlannerSettings::default(),
            &[],
        )
        .unwrap_err();
    assert_eq!(e.kind, ErrorKind::InvalidArgument);
    // Two earlier Obstructed MoveAheads within 0.3 m: the third is a loop.
    let near = |dx: f64, step| FailureEvent {
        pose: AgentPose::new(2.0 + dx, 2.0, 90.0),
        action: Action::MoveAhead,
        feedback: ActionFeedback::Obstructed,
        step,
    };
    let history = vec![near(0.1, 3), near(-0.2, 7)];
    let r = AffordancePlanner
        .correct_in_place(
            &mut grid,
            &pose,
            Action::MoveAhead,
            ActionFeedback::Obstructed,
            &target,
            &PlannerSettings::default(),
            &history,
        )
        .unwrap();
    let Some(CorrectOutcome::Loop(l)) = r.response.outcome else {
        panic!("no loop: {:?}", r.response.outcome);
    };
    assert_eq!(l.repeats, 3);
    // One earlier failure (or failures elsewhere) is not a loop yet.
    let far = vec![near(0.1, 3), near(2.0, 5)];
    let r = AffordancePlanner
        .correct_in_place(
            &mut grid,
            &pose,
            Action::MoveAhead,
            ActionFeedback::Obstructed,
            &target,
            &PlannerSettings::default(),
            &far,
        )
        .unwrap();
    assert!(matches!(r.response.outcome, Some(CorrectOutcome::Plan(_))));
}

#[test]
fn beyond_correct_recovers_into_known_space() {
    // The agent stands outside the known map area (unknown cells) next to it.
    let mut grid = room(6.0, 4.0);
    let g = grid.geometry;
    for r in 0..g.rows {
        for c in 0..g.cols {
            let [x, _] = g.center_of(c, r);
            if x < 1.5 && grid.get(c, r) == GridCell::Navigable {
                grid.set(c, r, GridCell::Unknown);
            }
        }
    }
    let pose = AgentPose::new(1.0, 2.0, 270.0);
    let target = PlanTarget::point([5.0, 2.0], "Sofa");
    let r = AffordancePlanner
        .correct_in_place(
            &mut grid,
            &pose,
            Action::MoveAhead,
            ActionFeedback::OutOfBounds,
            &target,
            &PlannerSettings::default(),
            &[],
        )
        .unwrap();
    assert_eq!(r.response.correction, Correction::BeyondCorrect);
    let Some(CorrectOutcome::Plan(plan)) = r.response.outcome else {
        panic!("no recovery plan: {:?}", r.response.outcome);
    };
    // It turns round (away from where it failed) and ends at the goal.
    assert_ne!(plan.actions.first(), Some(&Action::MoveAhead));
    let mut p = pose;
    for a in &plan.actions {
        p = kinematics(&p, *a, 0.25, 30.0);
    }
    assert!(p.distance_xz(plan.goal[0], plan.goal[1]) <= 0.15 + 1e-9);
    // The port does the same on a request carrying the grid.
    let request = CorrectRequest {
        episode_id: "e".into(),
        pose,
        failed_action: Action::MoveAhead,
        feedback: ActionFeedback::OutOfBounds,
        target,
        settings: PlannerSettings::default(),
        history: Vec::new(),
        grid: Some(grid),
    };
    let response = block().on(AffordancePlanner.correct(request)).unwrap();
    assert!(matches!(response.outcome, Some(CorrectOutcome::Plan(_))));
}

#[test]
fn the_flat_search_finds_paths_as_cheap_as_the_pathfinding_crates() {
    use tpmddn_planner::AffordanceMap;
    use tpmddn_planner::search::{plan_path, plan_path_reference};
    let mut state = 0x2545_F491_4F6C_DD1D_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let settings = PlannerSettings::default();
    let mut compared = 0;
    for _ in 0..12 {
        let mut grid = room(6.0, 5.0);
        for _ in 0..6 {
            let (x, z) = ((next() % 50) as f64 / 10.0, (next() % 40) as f64 / 10.0);
            let (w, d) = (
                0.3 + (next() % 10) as f64 / 10.0,
                0.3 + (next() % 10) as f64 / 10.0,
            );
            wall(&mut grid, x, z, x + w, z + d);
        }
        refresh(&mut grid);
        let Some(start) = tpmddn_planner::search::nearest_navigable(&grid, 0.5, 0.5, 3.0) else {
            continue;
        };
        let target = PlanTarget::point([5.5, 4.5], "x");
        let map = AffordanceMap::compute(&grid, &target, 0.25);
        match (
            plan_path(&grid, &map, start, &settings),
            plan_path_reference(&grid, &map, start, &settings),
        ) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a.cost, b.cost);
                assert_eq!(a.cells.first(), Some(&start));
                compared += 1;
            }
            (Err(a), Err(b)) => assert_eq!(a.reason, b.reason),
            (a, b) => panic!("the searches disagree: {a:?} vs {b:?}"),
        }
    }
    assert!(compared >= 6, "only {compared} grids had a path");
}
