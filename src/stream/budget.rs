//! A per-frame tick budget for a [`Crowd`]: the characters that matter most tick at full rate,
//! the rest at a lower rate, never frozen (`docs/performance.md`, "A frame budget").

use super::character::Character;
use super::crowd::Crowd;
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
    /// How far a character may fall behind, in ticks (`L`, at least 1 to take effect). A
    /// character the budget leaves out keeps the time it owes and ticks in a later frame; once
    /// it owes `L` ticks it is *overdue*: it ticks before every character that is not (as
    /// often as the budget allows), and the time it still owes after the frame is dropped. So
    /// a character the budget cannot
    /// keep at full rate still ticks at least at `1 / L` of it: its motion then plays slower,
    /// since one DFN tick is one model period of motion. Its pose stays interpolated between
    /// its last two ticks ([`Character::alpha`] stops at 1 while it owes a tick). `0`: no lag,
    /// time that does not fit in the frame is dropped at once.
    pub max_lag_ticks: u32,
}

impl Budget {
    /// A budget of `seconds` per frame for ticks of `tick_seconds` each: `floor(seconds /
    /// tick_seconds)` ticks (0 for non-finite or non-positive values), and a lag of 2 ticks.
    pub fn from_seconds(seconds: f64, tick_seconds: f64) -> Budget {
        let ticks = seconds / tick_seconds;
        Budget {
            ticks: if ticks.is_finite() && ticks > 0.0 {
                ticks.min(u32::MAX as f64) as u32
            } else {
                0
            },
            max_lag_ticks: 2,
        }
    }
}

/// What [`Crowd::advance_within`] did in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BudgetReport {
    /// Character ticks run (at most [`Budget::ticks`]).
    pub ticks: u32,
    /// Characters that owe at least one tick after the frame.
    pub behind: u32,
    /// Ticks of time dropped (overdue characters, and time beyond the lag): the characters
    /// ran slower by that much.
    pub dropped_ticks: u32,
}

/// The priority used for ordering: NaN counts as the lowest.
fn rank(p: f32) -> f32 {
    if p.is_nan() { f32::NEG_INFINITY } else { p }
}

impl Crowd {
    /// Add `dt` seconds to every character and run the ticks that became due, at most
    /// `budget.ticks` of them: overdue characters first ([`Budget::max_lag_ticks`]), then the
    /// highest `priorities` (one tick per character and round: every due character's first
    /// tick before anyone's second; equal priorities by index). The characters due in a
    /// round tick together, each bit-identical to itself ticked alone. A character the budget
    /// left out keeps the owed time for a later frame, up to the lag; time beyond it, beyond
    /// an overdue character's tick, and beyond the character's own
    /// [`max_ticks_per_advance`](Character::max_ticks_per_advance) is dropped.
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
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidArgument("dt must be finite and >= 0"));
        }
        self.check(characters)?;
        if priorities.len() != characters.len() {
            return Err(Error::InvalidArgument(
                "advance_within takes one priority per character",
            ));
        }
        let n = characters.len();
        self.ran[..n].fill(0);
        for c in characters.iter_mut() {
            c.borrow_mut().accumulator += dt;
        }
        let lag = budget.max_lag_ticks;
        let overdue = |c: &C| lag > 0 && c.borrow().owed_ticks() >= lag as f64;
        self.order.clear();
        self.order.extend(0..n);
        self.order.sort_unstable_by(|&a, &b| {
            overdue(&characters[b])
                .cmp(&overdue(&characters[a]))
                .then(rank(priorities[b]).total_cmp(&rank(priorities[a])))
                .then(a.cmp(&b))
        });
        // Overdue characters (first in the order) drop their owed time after their tick.
        for (i, c) in characters.iter().enumerate() {
            self.late[i] = overdue(c);
        }
        let mut report = BudgetReport::default();
        let mut left = budget.ticks as usize;
        while left > 0 {
            self.due.clear();
            for &i in &self.order {
                if self.due.len() == left {
                    break;
                }
                if characters[i].borrow().is_due(self.ran[i]) {
                    self.due.push(i);
                }
            }
            if self.due.is_empty() {
                break;
            }
            self.round(characters);
            for &i in &self.due {
                characters[i].borrow_mut().spend_tick();
                self.ran[i] += 1;
            }
            left -= self.due.len();
            report.ticks += self.due.len() as u32;
        }
        for (i, c) in characters.iter_mut().enumerate() {
            let c = c.borrow_mut();
            if self.ran[i] >= c.max_ticks_per_advance() || (self.late[i] && self.ran[i] > 0) {
                report.dropped_ticks += c.owed_ticks() as u32;
                c.settle_time();
            } else {
                report.dropped_ticks += c.limit_lag(lag);
            }
            if c.owed_ticks() >= 1.0 {
                report.behind += 1;
            }
        }
        Ok(report)
    }
}
