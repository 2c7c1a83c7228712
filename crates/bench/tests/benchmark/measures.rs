//! The measures on hand-computed trajectories.
//!
//! The floor is a plane without walls; the "geodesic" distance to a subtask's goal region is
//! the straight-line distance to its footprint minus ε_dis (what a grid would give in an
//! empty room), so every number below can be checked with a pencil.

use tpmddn_bench::goals::{Footprint, GoalDistance, GoalObject, SubtaskGoal};
use tpmddn_bench::measures::{
    EpisodeContext, EpisodeOver, IndependentSuccess, Ispl, Measure, MeasureValue, Measurements,
    PathLength, StepCount, StepEvent, SubtaskSplMeasure, SubtaskSuccess, Success, spl_term,
};
use tpmddn_bench::record::{EpisodeRecord, Metrics, StopReason};
use tpmddn_core::{Action, ActionFeedback, AgentPose};

const EPS: f64 = 1.5;

struct Straight(Vec<SubtaskGoal>);

impl GoalDistance for Straight {
    fn to_goal(&self, subtask: usize, from: [f64; 2]) -> Option<f64> {
        let (_, d) = self.0[subtask].nearest(from[0], from[1])?;
        Some((d - EPS).max(0.0))
    }
}

fn goal(name: &str, id: u32, fp: Footprint) -> SubtaskGoal {
    SubtaskGoal {
        text: name.into(),
        objects: vec![GoalObject {
            id,
            name: format!("{name}|1"),
            footprint: fp,
        }],
    }
}

/// A at x in [3, 3.2] (1.0 m from (2, 0)); B at x in [3.2, 3.4], z in [0.5, 0.7] (1.3 m from
/// (2, 0)); C far away at (10, 10).
fn goals() -> Vec<SubtaskGoal> {
    vec![
        goal("A", 1, Footprint::from_corners(3.0, -0.1, 3.2, 0.1)),
        goal("B", 2, Footprint::from_corners(3.2, 0.5, 3.4, 0.7)),
        goal("C", 3, Footprint::from_corners(10.0, 10.0, 10.2, 10.2)),
    ]
}

struct Run {
    goals: Vec<SubtaskGoal>,
    distance: Straight,
    measures: Measurements,
    pose: AgentPose,
    step: u32,
    max_steps: u32,
}

impl Run {
    fn new(goals: Vec<SubtaskGoal>, max_steps: u32) -> Run {
        let mut r = Run {
            distance: Straight(goals.clone()),
            goals,
            measures: Measurements::standard(),
            pose: AgentPose::new(0.0, 0.0, 90.0),
            step: 0,
            max_steps,
        };
        let ctx = EpisodeContext {
            goals: &r.goals,
            start_pose: r.pose,
            max_steps: r.max_steps,
            success_distance_m: EPS,
            goal_distance: &r.distance,
        };
        r.measures.reset(&ctx);
        r
    }

    /// Executes `action` ending at (`x`, `z`).
    fn go(&mut self, action: Action, x: f64, z: f64, declared: Option<usize>) {
        let ctx = EpisodeContext {
            goals: &self.goals,
            start_pose: AgentPose::new(0.0, 0.0, 90.0),
            max_steps: self.max_steps,
            success_distance_m: EPS,
            goal_distance: &self.distance,
        };
        self.step += 1;
        let before = self.pose;
        self.pose = AgentPose { x, z, ..before };
        self.measures.update(
            &ctx,
            &StepEvent {
                step: self.step,
                action,
                feedback: ActionFeedback::Success,
                pose_before: before,
                pose: self.pose,
                declared_subtask: declared,
            },
        );
    }

    fn mv(&mut self, x: f64, z: f64) {
        self.go(Action::MoveAhead, x, z, None);
    }
    fn done(&mut self) {
        let (x, z) = (self.pose.x, self.pose.z);
        self.go(Action::Done, x, z, None);
    }
    fn turn(&mut self) {
        let (x, z) = (self.pose.x, self.pose.z);
        self.go(Action::RotateLeft, x, z, None);
    }

    fn credited(&self) -> Vec<bool> {
        self.measures
            .values()
            .credits(SubtaskSuccess::UUID)
            .iter()
            .map(Option::is_some)
            .collect()
    }
    fn spl(&self) -> Vec<f64> {
        self.measures
            .values()
            .spl(SubtaskSplMeasure::UUID)
            .iter()
            .map(|t| t.spl)
            .collect()
    }
    fn over(&self) -> bool {
        self.measures.values().flag(EpisodeOver::UUID)
    }
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-9, "{a} != {b}");
}

#[test]
fn one_done_credits_two_subtasks_and_they_share_the_segment() {
    let mut r = Run::new(goals(), 50);
    for i in 1..=4 {
        r.mv(0.5 * f64::from(i), 0.0);
    }
    assert_eq!(r.credited(), [false, false, false]);
    r.done(); // at (2, 0): A at 1.0 m, B at 1.3 m, C far
    assert_eq!(r.credited(), [true, true, false]);
    let v = r.measures.values();
    assert_eq!(v.count(StepCount::UUID), 5);
    close(v.scalar(PathLength::UUID), 2.0);
    let credits = v.credits(SubtaskSuccess::UUID);
    let a = credits[0].as_ref().unwrap();
    let b = credits[1].as_ref().unwrap();
    assert_eq!((a.step, a.event, a.object_name.as_str()), (5, 0, "A|1"));
    assert_eq!((b.step, b.event), (5, 0));
    close(a.distance_m, 1.0);
    close(b.distance_m, (1.2f64 * 1.2 + 0.5 * 0.5).sqrt());
    // Both from the start (0, 0): A's region is 3.0 − 1.5 = 1.5 m away, B's
    // sqrt(3.2² + 0.5²) − 1.5 m; both walked 2.0 m.
    let spl = r.spl();
    close(spl[0], 1.5 / 2.0);
    close(spl[1], ((3.2f64 * 3.2 + 0.25).sqrt() - 1.5) / 2.0);
    close(spl[2], 0.0);
    close(v.scalar(IndependentSuccess::UUID), 2.0 / 3.0);
    assert!(!v.flag(Success::UUID));
    assert!(!r.over());
}

#[test]
fn a_done_far_from_every_target_credits_nothing_but_counts() {
    let mut r = Run::new(goals(), 50);
    r.done();
    r.mv(0.25, 0.0);
    r.done();
    assert_eq!(r.credited(), [false, false, false]);
    let v = r.measures.values();
    assert_eq!(v.count(StepCount::UUID), 3);
    close(v.scalar(PathLength::UUID), 0.25);
    close(v.scalar(IndependentSuccess::UUID), 0.0);
    close(v.scalar(Ispl::UUID), 0.0);
    assert!(!r.over());
}

#[test]
fn the_episode_ends_when_the_steps_run_out() {
    let mut r = Run::new(goals(), 3);
    r.turn();
    r.turn();
    assert!(!r.over());
    r.turn();
    assert!(r.over());
    let v = r.measures.values();
    assert_eq!(v.count(StepCount::UUID), 3);
    assert!(!v.flag(Success::UUID));
    // Out of steps on the crediting Done itself still credits.
    let mut r = Run::new(goals(), 5);
    for i in 1..=4 {
        r.mv(0.5 * f64::from(i), 0.0);
    }
    r.done();
    assert!(r.over());
    assert_eq!(r.credited(), [true, true, false]);
}

#[test]
fn ispl_by_hand_over_two_credit_events_and_success_ends_the_episode() {
    // Only A and C; C moved to (5, 3)–(5.2, 3.2).
    let mut g = goals();
    g.remove(1);
    g[1] = goal("C", 3, Footprint::from_corners(5.0, 3.0, 5.2, 3.2));
    let mut r = Run::new(g, 50);
    // A detour: up 1 m, then to (2, 0).
    r.mv(0.0, 1.0);
    r.mv(2.0, 0.0);
    r.done(); // A credited at event 0; walked 1 + sqrt(5)
    let walked_a = 1.0 + 5f64.sqrt();
    close(r.spl()[0], 1.5 / walked_a);
    assert_eq!(r.credited(), [true, false]);
    // Segment 2 starts at (2, 0): C's footprint is sqrt(3² + 3²) away, minus ε.
    let shortest_c = (18f64).sqrt() - 1.5;
    r.mv(3.0, 1.0);
    r.mv(4.0, 2.0);
    r.done(); // at (4, 2): C at sqrt(1 + 1) = 1.414 ≤ 1.5
    let walked_c = 2.0 * 2f64.sqrt();
    assert_eq!(r.credited(), [true, true]);
    close(r.spl()[1], shortest_c / walked_c);
    let v = r.measures.values();
    close(
        v.scalar(Ispl::UUID),
        (1.5 / walked_a + shortest_c / walked_c) / 2.0,
    );
    assert!(v.flag(Success::UUID));
    assert!(r.over());
    assert_eq!(v.count(StepCount::UUID), 6);
    let credits = v.credits(SubtaskSuccess::UUID);
    assert_eq!(credits[1].as_ref().unwrap().event, 1);
}

#[test]
fn a_declared_subtask_limits_the_credit_to_it() {
    let mut r = Run::new(goals(), 50);
    r.mv(2.0, 0.0);
    r.go(Action::Done, 2.0, 0.0, Some(1));
    assert_eq!(r.credited(), [false, true, false]);
    r.go(Action::Done, 2.0, 0.0, Some(0));
    assert_eq!(r.credited(), [true, true, false]);
    // A is measured from B's credit pose, where it is already in reach: shortest 0, walked 0.
    close(r.spl()[0], 1.0);
}

#[test]
fn spl_term_edge_cases() {
    close(spl_term(false, Some(1.0), 1.0), 0.0);
    close(spl_term(true, Some(0.0), 0.0), 1.0);
    close(spl_term(true, Some(0.0), 0.5), 0.0);
    close(spl_term(true, Some(2.0), 1.0), 1.0);
    close(spl_term(true, Some(1.0), 4.0), 0.25);
    close(spl_term(true, None, 4.0), 1.0);
}

#[test]
fn dependencies_must_be_registered_first_and_ids_once() {
    let ok: Vec<Box<dyn Measure>> = vec![
        Box::new(SubtaskSuccess::default()),
        Box::new(Success::default()),
    ];
    assert!(Measurements::new(ok).is_ok());
    let bad: Vec<Box<dyn Measure>> = vec![Box::new(Success::default())];
    let err = Measurements::new(bad).unwrap_err().to_string();
    assert!(err.contains("depends on subtask_success"), "{err}");
    let twice: Vec<Box<dyn Measure>> = vec![
        Box::new(StepCount::default()),
        Box::new(StepCount::default()),
    ];
    assert!(Measurements::new(twice).is_err());
    assert_eq!(
        Measurements::standard().ids(),
        [
            "steps",
            "path_length",
            "subtask_success",
            "success",
            "isr",
            "subtask_spl",
            "ispl",
            "episode_over"
        ]
    );
    let _ = MeasureValue::Flag(true);
}

fn record(success: bool, steps: u32, found: &[bool], ispl: f64, error: bool) -> EpisodeRecord {
    EpisodeRecord {
        episode_id: "e".into(),
        repeat: 0,
        agent: "a".into(),
        house_id: "h".into(),
        instruction: "i".into(),
        stop_reason: if success {
            StopReason::AllDone
        } else {
            StopReason::MaxSteps
        },
        success,
        steps,
        max_steps: 50,
        panoramas: 0,
        path_length_m: 0.0,
        subtasks: found
            .iter()
            .enumerate()
            .map(|(i, f)| tpmddn_bench::record::SubtaskResult {
                index: i as u32,
                text: String::new(),
                demand_id: String::new(),
                found: *f,
                found_step: None,
                found_object: String::new(),
                shortest_path_m: None,
                path_length_m: 0.0,
                spl: 0.0,
            })
            .collect(),
        isr: 0.0,
        ispl,
        wall_time_s: 1.0,
        start_pose: AgentPose::new(0.0, 0.0, 0.0),
        actions: Vec::new(),
        declared_subtasks: Vec::new(),
        error: error.then(|| "boom".to_string()),
        error_kind: error.then_some(tpmddn_core::ErrorKind::Internal),
    }
}

#[test]
fn aggregate_metrics_by_hand() {
    let records = [
        record(true, 20, &[true, true, true], 0.9, false),
        record(false, 50, &[true, false, false], 0.3, false),
        record(true, 30, &[true, true, true], 0.6, false),
        record(false, 50, &[false, false, false], 0.0, false),
        record(false, 0, &[], 0.0, true),
    ];
    let m = Metrics::from_records(&records);
    assert_eq!(
        (m.episodes, m.errors, m.subtasks, m.subtasks_found),
        (4, 1, 12, 7)
    );
    close(m.sr, 0.5);
    close(m.isr, 7.0 / 12.0);
    close(m.ispl, (0.9 + 0.3 + 0.6) / 4.0);
    close(m.stl.unwrap(), 25.0);
    close(m.mean_steps, 37.5);
    let none = Metrics::from_records(&records[1..2]);
    assert_eq!(none.stl, None);
}
