//! The fair queue of episode runs the run workers take from: round robin across submitters,
//! and within a submitter its oldest run with an episode left first, one episode run (one
//! episode, one repeat) at a time. So a later run of another submitter progresses episode by
//! episode interleaved with a huge one, whatever the number of workers, while one submitter's
//! runs go in submission order.
//!
//! A submitter that had nothing left to run joins the turn order just before the submitter
//! served last (so it is served after those that waited longer, and before the one that was
//! just served).
//!
//! A run's episode runs are handed out in run order (episode-major: every repeat of an
//! episode, then the next episode) by ordinal `episode index × repeats + repeat`; ordinals
//! stored before (a resumed run) are skipped. The queue holds no episode ids, only counters,
//! so a run costs the same here whatever its size. Pure bookkeeping: no IO, no async.

use std::collections::{HashMap, HashSet, VecDeque};

use super::submitter::Submitter;

/// One episode run handed to a worker.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pick {
    /// The run.
    pub run_id: String,
    /// Its position in the run's order.
    pub ordinal: u32,
    /// The episode's index in the run's work list.
    pub index: usize,
    /// The repeat, from 0.
    pub repeat: u32,
    /// Whether this is the first episode run of the run handed out by this queue: the worker
    /// moves the run to running, then calls [`Scheduler::started`] (until then no other
    /// episode of the run, nor a later run of its submitter, is handed out).
    pub first: bool,
}

/// What a run has left after one of its episode runs ended ([`Scheduler::finished`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finish {
    /// Episodes are left to hand out, or in flight.
    Going,
    /// The last episode run ended: the run is complete (give it its final state, then
    /// [`Scheduler::remove`] it).
    Complete,
    /// The run was stopped and nothing of it is in flight any more: remove it.
    Retire,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Nothing handed out yet.
    Waiting,
    /// The first episode run is handed out; the run is being moved to running.
    Starting,
    /// Running.
    Started,
    /// Cancelled or failed: nothing more is handed out.
    Stopped,
}

#[derive(Debug)]
struct Slot {
    submitter: Submitter,
    repeats: u32,
    total: u32,
    /// The next ordinal to consider.
    next: u32,
    /// Ordinals stored before; skipped (and forgotten) as `next` passes them.
    stored: HashSet<u32>,
    in_flight: u32,
    phase: Phase,
}

impl Slot {
    /// Whether an episode run is left to hand out (moving `next` past stored ones).
    fn has_pending(&mut self) -> bool {
        if self.phase == Phase::Stopped {
            return false;
        }
        while self.next < self.total && self.stored.remove(&self.next) {
            self.next += 1;
        }
        self.next < self.total
    }
}

/// The queue (see the module documentation).
#[derive(Debug, Default)]
pub struct Scheduler {
    /// Submitters with a run that has an episode run left to hand out, in turn order.
    ring: VecDeque<Submitter>,
    /// Each submitter's runs in this queue, oldest first.
    queues: HashMap<Submitter, VecDeque<String>>,
    runs: HashMap<String, Slot>,
    /// The submitter of the last episode run handed out.
    last_served: Option<Submitter>,
}

impl Scheduler {
    /// An empty queue.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds run `run_id` of `submitter` after its other runs: `episodes` episodes of
    /// `repeats` repeats each (at least 1), of which the ordinals in `stored` already ended.
    /// Returns whether it has an episode run left (if not, it is complete: give it its final
    /// state and remove it).
    pub fn add(
        &mut self,
        run_id: &str,
        submitter: Submitter,
        episodes: usize,
        repeats: u32,
        stored: HashSet<u32>,
    ) -> bool {
        let repeats = repeats.max(1);
        let total = u32::try_from(episodes)
            .ok()
            .and_then(|n| n.checked_mul(repeats))
            .unwrap_or(u32::MAX);
        let mut slot = Slot {
            submitter: submitter.clone(),
            repeats,
            total,
            next: 0,
            stored,
            in_flight: 0,
            phase: Phase::Waiting,
        };
        let pending = slot.has_pending();
        self.runs.insert(run_id.to_string(), slot);
        self.queues
            .entry(submitter.clone())
            .or_default()
            .push_back(run_id.to_string());
        if pending && !self.ring.contains(&submitter) {
            let just_served =
                self.ring.back().is_some() && self.ring.back() == self.last_served.as_ref();
            if just_served {
                self.ring.insert(self.ring.len() - 1, submitter);
            } else {
                self.ring.push_back(submitter);
            }
        }
        pending
    }

    /// The next episode run to start, if any: the next submitter in turn's oldest run with one
    /// left. A submitter whose oldest such run is still starting is passed over this time.
    pub fn take_next(&mut self) -> Option<Pick> {
        for _ in 0..self.ring.len() {
            let submitter = self.ring.pop_front()?;
            let mut blocked = false;
            let mut found = None;
            if let Some(queue) = self.queues.get(&submitter) {
                for run_id in queue {
                    let Some(slot) = self.runs.get_mut(run_id) else {
                        continue;
                    };
                    if !slot.has_pending() {
                        continue;
                    }
                    if slot.phase == Phase::Starting {
                        blocked = true;
                        break;
                    }
                    let ordinal = slot.next;
                    slot.next += 1;
                    slot.in_flight += 1;
                    let first = slot.phase == Phase::Waiting;
                    if first {
                        slot.phase = Phase::Starting;
                    }
                    found = Some(Pick {
                        run_id: run_id.clone(),
                        ordinal,
                        index: (ordinal / slot.repeats) as usize,
                        repeat: ordinal % slot.repeats,
                        first,
                    });
                    break;
                }
            }
            if found.is_some() || blocked {
                self.ring.push_back(submitter.clone());
            }
            if found.is_some() {
                self.last_served = Some(submitter);
                return found;
            }
        }
        None
    }

    /// The run's first episode run was started (it is running): its other episodes can be
    /// handed out.
    pub fn started(&mut self, run_id: &str) {
        if let Some(slot) = self.runs.get_mut(run_id)
            && slot.phase == Phase::Starting
        {
            slot.phase = Phase::Started;
        }
    }

    /// An episode run of `run_id` that [`Scheduler::take_next`] handed out ended (stored, dropped
    /// or abandoned).
    pub fn finished(&mut self, run_id: &str) -> Finish {
        let Some(slot) = self.runs.get_mut(run_id) else {
            return Finish::Going;
        };
        slot.in_flight = slot.in_flight.saturating_sub(1);
        if slot.in_flight > 0 {
            return Finish::Going;
        }
        if slot.phase == Phase::Stopped {
            return Finish::Retire;
        }
        if slot.has_pending() {
            return Finish::Going;
        }
        Finish::Complete
    }

    /// Stops handing out episode runs of `run_id` (cancelled, or failed). Returns whether none
    /// is in flight (then remove it now; else the last one to end gets [`Finish::Retire`]).
    pub fn stop(&mut self, run_id: &str) -> bool {
        match self.runs.get_mut(run_id) {
            Some(slot) => {
                slot.phase = Phase::Stopped;
                slot.in_flight == 0
            }
            None => false,
        }
    }

    /// Forgets `run_id`.
    pub fn remove(&mut self, run_id: &str) {
        let Some(slot) = self.runs.remove(run_id) else {
            return;
        };
        if let Some(queue) = self.queues.get_mut(&slot.submitter) {
            queue.retain(|id| id != run_id);
            if queue.is_empty() {
                self.queues.remove(&slot.submitter);
                self.ring.retain(|s| s != &slot.submitter);
            }
        }
    }

    /// How many runs of `submitter` are in the queue (unfinished).
    pub fn runs_of(&self, submitter: &Submitter) -> usize {
        self.queues.get(submitter).map_or(0, VecDeque::len)
    }

    /// Whether `run_id` is in the queue.
    pub fn contains(&self, run_id: &str) -> bool {
        self.runs.contains_key(run_id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn who(name: &str) -> Submitter {
        Submitter::from_stored(name)
    }

    /// Takes the next pick and, when it is a run's first, marks the run started.
    fn take(s: &mut Scheduler) -> Option<Pick> {
        let p = s.take_next()?;
        if p.first {
            s.started(&p.run_id);
        }
        Some(p)
    }

    #[test]
    fn episodes_go_round_robin_across_submitters_and_oldest_run_first_within_one() {
        let mut s = Scheduler::new();
        assert!(s.add("a1", who("a"), 200, 1, HashSet::new()));
        assert!(s.add("a2", who("a"), 2, 1, HashSet::new()));
        assert!(s.add("b1", who("b"), 3, 1, HashSet::new()));
        let mut order = Vec::new();
        for _ in 0..8 {
            let p = take(&mut s).unwrap();
            order.push((p.run_id.clone(), p.ordinal));
            let want = if (p.run_id.as_str(), p.ordinal) == ("b1", 2) {
                Finish::Complete
            } else {
                Finish::Going
            };
            assert_eq!(s.finished(&p.run_id), want, "{p:?}");
        }
        let runs: Vec<&str> = order.iter().map(|(r, _)| r.as_str()).collect();
        // b's run interleaves with a's, and a's second run waits for its first.
        assert_eq!(runs, ["a1", "b1", "a1", "b1", "a1", "b1", "a1", "a1"]);
        assert_eq!(order[0].1, 0);
        assert_eq!(order[2].1, 1);
        assert_eq!(s.runs_of(&who("a")), 2);
        assert_eq!(s.runs_of(&who("b")), 1);
    }

    #[test]
    fn a_submitter_that_joins_goes_before_the_one_just_served_and_after_those_waiting() {
        let mut s = Scheduler::new();
        s.add("a", who("a"), 100, 1, HashSet::new());
        s.add("c", who("c"), 100, 1, HashSet::new());
        assert_eq!(take(&mut s).unwrap().run_id, "a");
        // c waited longer than b, and a was just served.
        s.add("b", who("b"), 3, 1, HashSet::new());
        let next: Vec<String> = (0..6).map(|_| take(&mut s).unwrap().run_id).collect();
        assert_eq!(next, ["c", "b", "a", "c", "b", "a"]);
    }

    #[test]
    fn a_run_completes_when_its_last_episode_ends_and_skips_what_was_stored() {
        let mut s = Scheduler::new();
        // 2 episodes × 2 repeats, ordinals 0 and 2 stored before.
        assert!(s.add("r", who("a"), 2, 2, HashSet::from([0, 2])));
        let p1 = take(&mut s).unwrap();
        assert_eq!((p1.ordinal, p1.index, p1.repeat, p1.first), (1, 0, 1, true));
        let p2 = take(&mut s).unwrap();
        assert_eq!(
            (p2.ordinal, p2.index, p2.repeat, p2.first),
            (3, 1, 1, false)
        );
        assert_eq!(s.take_next(), None);
        assert_eq!(s.finished("r"), Finish::Going, "one still in flight");
        assert_eq!(s.finished("r"), Finish::Complete);
        s.remove("r");
        assert!(!s.contains("r"));
        assert_eq!(s.runs_of(&who("a")), 0);
        // A run whose every episode was stored is complete at once.
        assert!(!s.add("done", who("a"), 1, 1, HashSet::from([0])));
    }

    #[test]
    fn nothing_more_of_a_run_is_handed_out_while_it_starts_or_after_it_stops() {
        let mut s = Scheduler::new();
        s.add("r", who("a"), 5, 1, HashSet::new());
        s.add("later", who("a"), 5, 1, HashSet::new());
        let first = s.take_next().unwrap();
        assert!(first.first);
        assert_eq!(
            s.take_next(),
            None,
            "the run is starting; its submitter waits"
        );
        s.started("r");
        let second = s.take_next().unwrap();
        assert_eq!((second.run_id.as_str(), second.ordinal), ("r", 1));
        assert!(!s.stop("r"), "two episode runs in flight");
        // The stopped run hands out nothing; the submitter's next run goes on.
        let third = s.take_next().unwrap();
        assert_eq!(third.run_id, "later");
        assert_eq!(s.finished("r"), Finish::Going);
        assert_eq!(s.finished("r"), Finish::Retire);
        s.remove("r");
        assert_eq!(s.runs_of(&who("a")), 1);
    }
}
