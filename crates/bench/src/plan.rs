//! The oracle's planner: shortest action sequences with the ground truth.
//!
//! A* over agent poses reachable by the simulator's own kinematics
//! (`PreparedHouse::apply`: MoveAhead by the move step, RotateLeft/RotateRight by the rotation
//! step), so a plan replays exactly in the simulator. The heuristic is the geodesic distance
//! on the navigable grid to the subtask's goal region (a [`GoalField`]) in move steps. Each
//! subtask ends with `Done` within ε_dis; the best order over all permutations of the
//! subtasks is searched depth first with branch and bound, and a `Done` credits every pending
//! subtask it satisfies; among equally short plans the one with the best estimated SPL wins.
//! Poses within 5 cm and the same heading are merged, so plans are
//! near-shortest (exact up to that merge and the grid heuristic's slack).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use tpmddn_core::scene::AgentConfig;
use tpmddn_core::{Action, ActionFeedback, AgentPose};
use tpmddn_simulator::engine::PreparedHouse;

use crate::goals::{Footprint, GoalField};
use crate::measures::spl_term;

/// Positions closer than this are one search state, metres.
const MERGE_M: f64 = 0.05;
/// Most A* expansions for one subtask.
const MAX_EXPANSIONS: usize = 400_000;

/// One subtask to plan for: its satisfying objects' footprints and the grid field to them.
#[derive(Debug, Clone)]
pub struct PlanTarget {
    /// Footprints of the satisfying objects.
    pub footprints: Vec<Footprint>,
    /// Geodesic distances to the goal region.
    pub field: GoalField,
}

impl PlanTarget {
    /// The target for `footprints` in `house` with success distance `eps_m`.
    pub fn new(house: &PreparedHouse, footprints: Vec<Footprint>, eps_m: f64) -> Self {
        let field = GoalField::new(&house.grid, &footprints, eps_m);
        PlanTarget { footprints, field }
    }

    /// Whether a pose at (`x`, `z`) is within `eps_m` of a footprint.
    pub fn reached(&self, x: f64, z: f64, eps_m: f64) -> bool {
        self.footprints.iter().any(|f| f.distance(x, z) <= eps_m)
    }
}

/// A plan: the actions (with a `Done` after each credit) and the subtasks each `Done` credits.
#[derive(Debug, Clone, PartialEq)]
pub struct OraclePlan {
    /// The actions in order.
    pub actions: Vec<Action>,
    /// Per `Done`, in order, the subtasks it credits.
    pub credits: Vec<Vec<usize>>,
    /// The pose after each action.
    pub poses: Vec<AgentPose>,
    /// The sum of the subtasks' SPL terms the plan earns, estimated with the grid geodesic
    /// (see `docs/metrics.md`); breaks ties between plans of equal length.
    pub spl_sum: f64,
}

/// Plans for a house, an agent body and a success distance.
pub struct Planner<'a> {
    house: &'a PreparedHouse,
    agent: &'a AgentConfig,
    eps_m: f64,
    yaw_steps: i64,
}

#[derive(Clone, Copy)]
struct Node {
    pose: AgentPose,
    g: u32,
    parent: usize,
    action: Action,
}

impl<'a> Planner<'a> {
    /// A planner in `house` for `agent` with success distance `eps_m`.
    pub fn new(house: &'a PreparedHouse, agent: &'a AgentConfig, eps_m: f64) -> Self {
        let yaw_steps = (360.0 / agent.rotate_step_deg).round().max(1.0) as i64;
        Planner {
            house,
            agent,
            eps_m,
            yaw_steps,
        }
    }

    fn key(&self, p: &AgentPose) -> (i64, i64, i64) {
        (
            (p.x / MERGE_M).round() as i64,
            (p.z / MERGE_M).round() as i64,
            ((p.yaw_deg / self.agent.rotate_step_deg).round() as i64).rem_euclid(self.yaw_steps),
        )
    }

    fn heuristic(&self, target: &PlanTarget, p: &AgentPose) -> Option<u32> {
        if target.reached(p.x, p.z, self.eps_m) {
            return Some(0);
        }
        let d = target.field.at(&self.house.grid, p.x, p.z)?;
        let slack = self.house.grid.cell_m;
        Some(((d - slack).max(0.0) / self.agent.move_step_m).ceil() as u32)
    }

    /// The fewest actions (MoveAhead, RotateLeft, RotateRight) from `start` to a pose within
    /// ε_dis of `target`, with at most `budget` actions; the actions and the poses after each.
    pub fn path_to(
        &self,
        start: AgentPose,
        target: &PlanTarget,
        budget: u32,
    ) -> Option<(Vec<Action>, Vec<AgentPose>)> {
        let h0 = self.heuristic(target, &start)?;
        if h0 > budget {
            return None;
        }
        let mut nodes = vec![Node {
            pose: start,
            g: 0,
            parent: usize::MAX,
            action: Action::Done,
        }];
        let mut best_g: HashMap<(i64, i64, i64), u32> = HashMap::new();
        best_g.insert(self.key(&start), 0);
        // (f, h, insertion order) smallest first.
        let mut open = BinaryHeap::new();
        open.push(Reverse((h0, h0, 0usize)));
        let mut expansions = 0;
        while let Some(Reverse((_, _, i))) = open.pop() {
            let node = nodes[i];
            if best_g
                .get(&self.key(&node.pose))
                .is_some_and(|&g| g < node.g)
            {
                continue;
            }
            if target.reached(node.pose.x, node.pose.z, self.eps_m) {
                let mut actions = Vec::new();
                let mut poses = Vec::new();
                let mut j = i;
                while nodes[j].parent != usize::MAX {
                    actions.push(nodes[j].action);
                    poses.push(nodes[j].pose);
                    j = nodes[j].parent;
                }
                actions.reverse();
                poses.reverse();
                return Some((actions, poses));
            }
            expansions += 1;
            if expansions > MAX_EXPANSIONS {
                return None;
            }
            for action in [Action::MoveAhead, Action::RotateLeft, Action::RotateRight] {
                let (feedback, pose) = self.house.apply(&node.pose, action, self.agent);
                if feedback != ActionFeedback::Success {
                    continue;
                }
                let g = node.g + 1;
                let Some(h) = self.heuristic(target, &pose) else {
                    continue;
                };
                if g + h > budget {
                    continue;
                }
                let key = self.key(&pose);
                if best_g.get(&key).is_some_and(|&bg| bg <= g) {
                    continue;
                }
                best_g.insert(key, g);
                nodes.push(Node {
                    pose,
                    g,
                    parent: i,
                    action,
                });
                open.push(Reverse((g + h, h, nodes.len() - 1)));
            }
        }
        None
    }

    /// The shortest plan from `start` that credits every target, over every order of the
    /// targets, with at most `budget` actions (`Done`s included); `None` if there is none.
    pub fn best_plan(
        &self,
        start: AgentPose,
        targets: &[PlanTarget],
        budget: u32,
    ) -> Option<OraclePlan> {
        let pending: Vec<usize> = (0..targets.len()).collect();
        let mut best: Option<OraclePlan> = None;
        let mut acc = OraclePlan {
            actions: Vec::new(),
            credits: Vec::new(),
            poses: Vec::new(),
            spl_sum: 0.0,
        };
        self.search(start, targets, &pending, budget, &mut acc, &mut best);
        best
    }

    fn search(
        &self,
        pose: AgentPose,
        targets: &[PlanTarget],
        pending: &[usize],
        budget: u32,
        acc: &mut OraclePlan,
        best: &mut Option<OraclePlan>,
    ) {
        if pending.is_empty() {
            let better = best.as_ref().is_none_or(|b| {
                acc.actions.len() < b.actions.len()
                    || (acc.actions.len() == b.actions.len() && acc.spl_sum > b.spl_sum + 1e-9)
            });
            if better {
                *best = Some(acc.clone());
            }
            return;
        }
        for &t in pending {
            // Room left for this leg's moves: the budget (or the best plan's length, to find
            // equally short plans with a better SPL), minus what is spent and one Done.
            let cap = best
                .as_ref()
                .map_or(budget, |b| (b.actions.len() as u32).min(budget));
            let spent = acc.actions.len() as u32 + 1;
            if spent > cap {
                return;
            }
            let Some((actions, poses)) = self.path_to(pose, &targets[t], cap - spent) else {
                continue;
            };
            let end = poses.last().copied().unwrap_or(pose);
            let credited: Vec<usize> = pending
                .iter()
                .copied()
                .filter(|&k| targets[k].reached(end.x, end.z, self.eps_m))
                .collect();
            let rest: Vec<usize> = pending
                .iter()
                .copied()
                .filter(|k| !credited.contains(k))
                .collect();
            let walked = actions.iter().filter(|a| **a == Action::MoveAhead).count() as f64
                * self.agent.move_step_m;
            let leg_spl: f64 = credited
                .iter()
                .map(|&k| {
                    let shortest = if targets[k].reached(pose.x, pose.z, self.eps_m) {
                        Some(0.0)
                    } else {
                        targets[k].field.at(&self.house.grid, pose.x, pose.z)
                    };
                    spl_term(true, shortest, walked)
                })
                .sum();
            let (n_actions, n_credits, spl_before) =
                (acc.actions.len(), acc.credits.len(), acc.spl_sum);
            acc.actions.extend(actions);
            acc.poses.extend(poses);
            acc.actions.push(Action::Done);
            acc.poses.push(end);
            acc.credits.push(credited);
            acc.spl_sum += leg_spl;
            self.search(end, targets, &rest, budget, acc, best);
            acc.actions.truncate(n_actions);
            acc.poses.truncate(n_actions);
            acc.credits.truncate(n_credits);
            acc.spl_sum = spl_before;
        }
    }
}
