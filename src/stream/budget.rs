//! A per-frame tick budget for a [`Crowd`]: the characters that matter most tick at full rate,
//! the rest share what is kept for them at a lower rate (`docs/performance.md`, "A frame
//! budget").

use super::character::Character;
use super::crowd::{Crowd, Gate};
use crate::Error;
use std::borrow::BorrowMut;

/// How much ticking one frame may do, for [`Crowd::advance_within`].
///
/// The budget is a number of character ticks, not a time: the schedule then depends only on
/// its inputs (the same frames give the same streams on every machine). Convert a time budget
/// with [`Budget::from_seconds`] and the cost of one character's tick measured on the target
/// machine (`docs/performance.md` gives this machine's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// The most character ticks the frame runs.
    pub ticks: u32,
    /// Of those, the ticks kept for the characters the priorities leave out (*the rest*):
    /// they share them, the character with the fewest ticks so far first, so each of them
    /// still ticks at a lower rate instead of freezing. When none of the rest is due, the
    /// characters by priority use them too.
    pub rest_ticks: u32,
    /// How far a character may fall behind, in ticks. A character the budget leaves out keeps
    /// the time it owes and ticks in a later frame; time owed beyond this is dropped, so a
    /// character the budget cannot keep at full rate runs slower (one DFN tick is one model
    /// period of motion) rather than falling further behind. Its pose stays interpolated
    /// between its last two ticks ([`Character::alpha`] stops at 1 while it owes a tick).
    /// `0`: time that does not fit in the frame is dropped at once.
    pub max_lag_ticks: u32,
}

impl Budget {
    /// A budget of `seconds` per frame for ticks of `tick_seconds` each: `floor(seconds /
    /// tick_seconds)` ticks (0 for non-finite or non-positive values), a quarter of them
    /// (rounded down) for the rest, and a lag of 2 ticks.
    pub fn from_seconds(seconds: f64, tick_seconds: f64) -> Budget {
        let ticks = seconds / tick_seconds;
        let ticks = if ticks.is_finite() && ticks > 0.0 {
            ticks.min(u32::MAX as f64) as u32
        } else {
            0
        };
        Budget {
            ticks,
            rest_ticks: ticks / 4,
            max_lag_ticks: 2,
        }
    }
}

/// What [`Crowd::advance_within`] (or [`Crowd::advance_until`]) did in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BudgetReport {
    /// Character ticks run (at most [`Budget::ticks`]).
    pub ticks: u32,
    /// Of those, the ticks of the first rounds by priority (before the rest's share).
    pub priority_ticks: u32,
    /// Characters that owe at least one tick after the frame.
    pub behind: u32,
    /// Ticks of time dropped beyond the lag (or the characters' own tick caps): the
    /// characters ran slower by that much.
    pub dropped_ticks: u32,
    /// [`Crowd::advance_until`] only: the game's count ran fewer ticks than the budget would
    /// have (it ended the frame, or cut the priorities short to keep the rest's share).
    pub cut: bool,
}

impl BudgetReport {
    /// The budget under which [`Crowd::advance_within`] runs exactly the ticks this frame
    /// ran, from the same characters, priorities and `dt` (`budget` is the frame's own): how
    /// a replay or a rollback reproduces a frame that [`Crowd::advance_until`] cut by the
    /// clock. (A report not written by the runtime, with more priority ticks than ticks,
    /// gives `rest_ticks` 0.)
    pub fn replay(&self, budget: &Budget) -> Budget {
        Budget {
            ticks: self.ticks,
            rest_ticks: self.ticks.saturating_sub(self.priority_ticks),
            max_lag_ticks: budget.max_lag_ticks,
        }
    }
}

/// The priority used for ordering: NaN counts as the lowest.
fn rank(p: f32) -> f32 {
    if p.is_nan() { f32::NEG_INFINITY } else { p }
}

impl Crowd {
    /// Add `dt` seconds to every character and run at most `budget.ticks` of the ticks that
    /// became due. First by priority: the highest `priorities` tick (one tick per character
    /// and round, so every due character's first tick comes before anyone's second; equal
    /// priorities by index) within `budget.ticks - budget.rest_ticks`. Then the rest: the due
    /// characters that did not tick, the fewest [`ticks`](Character::ticks) first, one tick
    /// each within what is left; then, with budget left, more rounds by priority. The
    /// characters of a round tick together, each bit-identical to itself ticked alone. A
    /// character left out keeps the owed time for a later frame, up to
    /// `budget.max_lag_ticks`; time beyond it, and beyond the character's own
    /// [`max_ticks_per_advance`](Character::max_ticks_per_advance), is dropped.
    ///
    /// With enough budget this is [`advance`](Self::advance). The schedule depends only on the
    /// inputs (characters, priorities, `dt`, budget): deterministic. `priorities` are the
    /// game's (e.g. the negated distance to the camera); NaN counts as the lowest.
    ///
    /// Errors (nothing changed): those of [`advance`](Self::advance), and
    /// [`Error::InvalidArgument`] when `priorities` is not one per character. Allocation-free.
    pub fn advance_within<C: BorrowMut<Character>>(
        &mut self,
        characters: &mut [C],
        priorities: &[f32],
        dt: f64,
        budget: &Budget,
    ) -> Result<BudgetReport, Error> {
        self.schedule(characters, priorities, dt, budget, &mut Gate::open())
    }

    /// [`advance_within`](Self::advance_within) that also stops when the frame's time is up:
    /// before every batch of at most [`MAX_GATED_BATCH`](crate::MAX_GATED_BATCH)
    /// characters it calls `ticks_left`, the game's count of character ticks that still fit
    /// the frame (e.g. the time left over the cost of one tick: `docs/performance.md`, "A
    /// frame budget"), runs at most that many next, and ends the frame when it says 0
    /// ([`BudgetReport::cut`]). While the priorities tick, `budget.rest_ticks` of the count
    /// are kept for the rest: a count that runs short ends the priorities' rounds early and
    /// the rest still get their share, so none of them freezes. The priorities keep their
    /// order, and the characters left out owe the time as under `advance_within`.
    ///
    /// The clock makes the frame depend on the machine; [`BudgetReport::replay`] gives the
    /// budget under which `advance_within` runs the same ticks, bit for bit (a replay or a
    /// rollback records it). The runtime reads no clock itself: `ticks_left` is the game's and
    /// runs on the calling thread. Errors and allocations as `advance_within`.
    pub fn advance_until<C: BorrowMut<Character>>(
        &mut self,
        characters: &mut [C],
        priorities: &[f32],
        dt: f64,
        budget: &Budget,
        ticks_left: &mut dyn FnMut() -> u32,
    ) -> Result<BudgetReport, Error> {
        self.schedule(
            characters,
            priorities,
            dt,
            budget,
            &mut Gate::new(ticks_left),
        )
    }

    /// The schedule of [`advance_within`](Self::advance_within), as far as `gate` lets it go.
    fn schedule<C: BorrowMut<Character>>(
        &mut self,
        characters: &mut [C],
        priorities: &[f32],
        dt: f64,
        budget: &Budget,
        gate: &mut Gate,
    ) -> Result<BudgetReport, Error> {
        self.check_advance(characters, dt)?;
        if priorities.len() != characters.len() {
            return Err(Error::InvalidArgument(
                "advance_within takes one priority per character",
            ));
        }
        self.start_frame(characters, dt);
        self.order.sort_unstable_by(|&a, &b| {
            rank(priorities[b])
                .total_cmp(&rank(priorities[a]))
                .then(a.cmp(&b))
        });
        let total = budget.ticks as usize;
        let by_priority = total - (budget.rest_ticks as usize).min(total);
        // Under a count, the rest's share is kept from the priorities: a count that runs short
        // ends their rounds early, not the rest's.
        gate.reserve(total - by_priority);
        let mut used = self.rounds_in_order(characters, by_priority, gate);
        gate.reserve(0);
        let priority_ticks = used;
        // The rest: due characters that have not ticked, the fewest ticks so far first.
        self.rest.clear();
        for &i in &self.order {
            if self.ran[i] == 0 && characters[i].borrow().is_due(0) {
                self.rest.push(i);
            }
        }
        // (Unstable sorts allocate nothing; ties go by priority, then index.)
        self.rest.sort_unstable_by(|&a, &b| {
            let t = |i: usize| characters[i].borrow().ticks();
            t(a).cmp(&t(b))
                .then(rank(priorities[b]).total_cmp(&rank(priorities[a])))
                .then(a.cmp(&b))
        });
        self.rest.truncate(total - used);
        if !self.rest.is_empty() {
            std::mem::swap(&mut self.due, &mut self.rest);
            used += self.timed_round(characters, gate);
            std::mem::swap(&mut self.due, &mut self.rest);
        }
        used += self.rounds_in_order(characters, total - used, gate);
        let mut report = BudgetReport {
            ticks: used as u32,
            priority_ticks: priority_ticks as u32,
            cut: gate.cut(),
            ..BudgetReport::default()
        };
        for (i, c) in characters.iter_mut().enumerate() {
            let c = c.borrow_mut();
            if self.ran[i] >= c.max_ticks_per_advance() {
                report.dropped_ticks += c.owed_ticks() as u32;
                c.settle_time();
            } else {
                report.dropped_ticks += c.limit_lag(budget.max_lag_ticks);
            }
            if c.owed_ticks() >= 1.0 {
                report.behind += 1;
            }
        }
        Ok(report)
    }
}
