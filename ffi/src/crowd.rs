//! `dfn_crowd`: many characters of one model ticked together (`dfn::Crowd`).

use crate::character::dfn_character;
use crate::error::{Failure, dfn_status, fail};
use crate::model::dfn_model;
use crate::ptr::{self, arg, arg_mut, out};
use crate::run;
use dfn_rt::{Character, Crowd};
use std::borrow::{Borrow, BorrowMut};
use std::ffi::c_void;

/// The most characters `dfn_crowd_advance_until` ticks between two calls of the game's
/// `dfn_ticks_left` (`dfn::MAX_GATED_BATCH`).
pub const DFN_MAX_GATED_BATCH: u32 = dfn_rt::MAX_GATED_BATCH as u32;

/// Working memory to tick up to `capacity` characters of one model together (opaque; a
/// `dfn::Crowd`): each network layer runs once for all of them, and every character comes out
/// bit-identical to itself ticked alone with `dfn_character_tick` / `dfn_character_advance`.
///
/// Thread safety: use a crowd from one thread at a time. To spread characters over a job
/// system, give each job its own crowd and its own, disjoint, characters.
/// Lifetime: created by `dfn_crowd_new`, freed by `dfn_crowd_free`; it keeps its model alive.
/// It holds no characters between calls. Memory: allocated at creation; ticking allocates
/// nothing.
pub struct dfn_crowd {
    crowd: Crowd,
    /// The characters of the current call.
    chars: Vec<CharRef>,
    /// Their addresses, sorted (to refuse a character given twice).
    sorted: Vec<usize>,
}

/// A character of the current call. Made only from a pointer checked non-NULL, aligned and
/// distinct from the call's others, and dropped before the call returns.
struct CharRef(*mut Character);

impl Borrow<Character> for CharRef {
    fn borrow(&self) -> &Character {
        // SAFETY: a live character (the caller's contract) that no other reference of this
        // call points at (distinct, checked), used only during the call.
        unsafe { &*self.0 }
    }
}

impl BorrowMut<Character> for CharRef {
    fn borrow_mut(&mut self) -> &mut Character {
        // SAFETY: as in `borrow`; the crowd holds no other reference to it while this one lives.
        unsafe { &mut *self.0 }
    }
}

/// Create a crowd for up to `capacity` characters of `model` (1 to 4096). On success stores
/// the handle in `*out`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (capacity out of range).
///
/// # Safety
/// `model` must be a live model handle; `out` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_crowd_new(
    model: *const dfn_model,
    capacity: usize,
    out_crowd: *mut *mut dfn_crowd,
) -> dfn_status {
    run("dfn_crowd_new", || {
        // SAFETY: the caller's contract above.
        let (m, o) = unsafe { (arg(model, "model")?, out(out_crowd, "out")?) };
        let crowd = Crowd::new(m.inner.clone(), capacity)?;
        o.write(Box::into_raw(Box::new(dfn_crowd {
            crowd,
            chars: Vec::with_capacity(capacity),
            sorted: Vec::with_capacity(capacity),
        })));
        Ok(())
    })
}

/// Release a crowd handle. NULL is ignored. Its characters are not touched.
///
/// # Safety
/// `crowd` must be NULL or a handle from `dfn_crowd_new` not freed before; it must not be used
/// afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_crowd_free(crowd: *mut dfn_crowd) {
    // SAFETY: NULL or a live handle from its constructor (the caller's contract).
    unsafe { ptr::free_box(crowd) }
}

/// Check the call's character array and fill `crowd.chars` with it.
///
/// # Safety
/// `characters` as in [`dfn_crowd_tick`].
unsafe fn gather(
    crowd: &mut dfn_crowd,
    characters: *const *mut dfn_character,
    count: usize,
) -> Result<(), Failure> {
    crowd.chars.clear();
    if count == 0 {
        return Ok(());
    }
    let cap = crowd.crowd.capacity();
    if count > cap {
        return Err(fail(
            dfn_status::DFN_ERR_BUFFER_TOO_SMALL,
            format_args!("{count} characters for a crowd of capacity {cap}"),
        ));
    }
    // SAFETY: the caller's contract (an array of `count` pointers).
    let handles = unsafe { ptr::slice(characters, count, "characters")? };
    crowd.sorted.clear();
    for (i, &h) in handles.iter().enumerate() {
        if h.is_null() || !h.is_aligned() {
            return Err(fail(
                dfn_status::DFN_ERR_NULL,
                format_args!("characters[{i}] is NULL or misaligned"),
            ));
        }
        crowd.sorted.push(h as usize);
    }
    crowd.sorted.sort_unstable();
    if crowd.sorted.windows(2).any(|w| w[0] == w[1]) {
        return Err(fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!("a character is given twice"),
        ));
    }
    for &h in handles {
        // SAFETY: non-NULL and aligned (checked); a live handle (the caller's contract).
        let c: &mut Character = unsafe { &mut (*h).inner };
        crowd.chars.push(CharRef(c));
    }
    Ok(())
}

/// Run exactly one tick of each of the `count` characters `characters[0..count]` (distinct
/// handles of the crowd's model, at most its capacity), as `dfn_character_tick` on each.
/// Allocation-free.
///
/// Errors (no character changes): `DFN_ERR_NULL` (`crowd`, `characters` with `count > 0`, or
/// an element), `DFN_ERR_BUFFER_TOO_SMALL` (more characters than the capacity),
/// `DFN_ERR_INVALID_ARG` (a character given twice, or of another model handle).
///
/// # Safety
/// `crowd` must be a live crowd handle; `characters` an array of `count` live character
/// handles (NULL when `count` is 0), none in use by another thread during the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_crowd_tick(
    crowd: *mut dfn_crowd,
    characters: *const *mut dfn_character,
    count: usize,
) -> dfn_status {
    run("dfn_crowd_tick", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { arg_mut(crowd, "crowd")? };
        // SAFETY: the caller's contract above.
        unsafe { gather(c, characters, count)? };
        let r = c.crowd.tick(&mut c.chars);
        c.chars.clear();
        Ok(r?)
    })
}

/// Add `dt` seconds to each of the `count` characters and run the ticks that became due, as
/// `dfn_character_advance` on each (each its own clock and tick cap); stores the number of
/// character ticks run in `*ticks_run`. Allocation-free.
///
/// Errors (no character changes): those of `dfn_crowd_tick`, `DFN_ERR_NULL` (`ticks_run`),
/// `DFN_ERR_INVALID_ARG` (`dt` negative, NaN or infinite).
///
/// # Safety
/// As for `dfn_crowd_tick`; `ticks_run` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_crowd_advance(
    crowd: *mut dfn_crowd,
    characters: *const *mut dfn_character,
    count: usize,
    dt: f64,
    ticks_run: *mut u64,
) -> dfn_status {
    run("dfn_crowd_advance", || {
        // SAFETY: the caller's contract above.
        let (c, n) = unsafe { (arg_mut(crowd, "crowd")?, out(ticks_run, "ticks_run")?) };
        // SAFETY: the caller's contract above.
        unsafe { gather(c, characters, count)? };
        let r = c.crowd.advance(&mut c.chars, dt);
        c.chars.clear();
        n.write(r?);
        Ok(())
    })
}

/// A per-frame tick budget for `dfn_crowd_advance_within` (a `dfn::Budget`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct dfn_budget {
    /// The most character ticks the frame runs. A count, not a time, so that the schedule
    /// depends only on the inputs: convert a time with `dfn_budget_from_seconds`.
    pub ticks: u32,
    /// Of those, the ticks kept for the characters the priorities leave out (the rest): they
    /// share them, the character with the fewest ticks so far first, so each still ticks at
    /// a lower rate instead of freezing. Used by the priorities when none of the rest is due.
    pub rest_ticks: u32,
    /// How far a character may fall behind, in ticks. A character the budget leaves out keeps
    /// the time it owes for a later frame; time owed beyond this is dropped, so it runs slower
    /// (one tick is one model period of motion). 0: time that does not fit in the frame is
    /// dropped at once.
    pub max_lag_ticks: u32,
}

/// What `dfn_crowd_advance_within` (or `dfn_crowd_advance_until`) did in one frame (a
/// `dfn::BudgetReport`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct dfn_budget_report {
    /// Character ticks run (at most the budget's).
    pub ticks: u32,
    /// Of those, the ticks of the first rounds by priority (before the rest's share).
    pub priority_ticks: u32,
    /// Characters that owe at least one tick after the frame.
    pub behind: u32,
    /// Ticks of time dropped: the characters ran slower by that much.
    pub dropped_ticks: u32,
    /// `dfn_crowd_advance_until` only: 1 when the game's count ran fewer ticks than the budget
    /// would have (it ended the frame, or cut the priorities short to keep the rest's share),
    /// else 0.
    pub cut: u32,
}

impl From<dfn_rt::BudgetReport> for dfn_budget_report {
    fn from(r: dfn_rt::BudgetReport) -> Self {
        dfn_budget_report {
            ticks: r.ticks,
            priority_ticks: r.priority_ticks,
            behind: r.behind,
            dropped_ticks: r.dropped_ticks,
            cut: r.cut as u32,
        }
    }
}

impl From<&dfn_budget_report> for dfn_rt::BudgetReport {
    fn from(r: &dfn_budget_report) -> Self {
        dfn_rt::BudgetReport {
            ticks: r.ticks,
            priority_ticks: r.priority_ticks,
            behind: r.behind,
            dropped_ticks: r.dropped_ticks,
            cut: r.cut != 0,
        }
    }
}

impl From<dfn_rt::Budget> for dfn_budget {
    fn from(b: dfn_rt::Budget) -> Self {
        dfn_budget {
            ticks: b.ticks,
            rest_ticks: b.rest_ticks,
            max_lag_ticks: b.max_lag_ticks,
        }
    }
}

impl From<&dfn_budget> for dfn_rt::Budget {
    fn from(b: &dfn_budget) -> Self {
        dfn_rt::Budget {
            ticks: b.ticks,
            rest_ticks: b.rest_ticks,
            max_lag_ticks: b.max_lag_ticks,
        }
    }
}

/// The budget under which `dfn_crowd_advance_within` runs exactly the ticks of the frame
/// `report` describes, from the same characters, priorities and `dt` (`budget` is that frame's
/// own): how a replay or a rollback reproduces a frame `dfn_crowd_advance_until` cut by the
/// clock. A `report` whose `priority_ticks` exceeds its `ticks` (not one the runtime wrote)
/// gives `rest_ticks` 0.
///
/// # Safety
/// `report` and `budget` valid for reads, or NULL (then the zero budget).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_budget_replay(
    report: *const dfn_budget_report,
    budget: *const dfn_budget,
) -> dfn_budget {
    // SAFETY: the caller's contract above (valid for reads or NULL).
    let (r, b) = unsafe { (report.as_ref(), budget.as_ref()) };
    match (r, b) {
        (Some(r), Some(b)) => dfn_rt::BudgetReport::from(r).replay(&b.into()).into(),
        _ => dfn_budget {
            ticks: 0,
            rest_ticks: 0,
            max_lag_ticks: 0,
        },
    }
}

/// A budget of `seconds` per frame for character ticks of `tick_seconds` each (measured on the
/// target machine): `floor(seconds / tick_seconds)` ticks (0 for non-finite or non-positive
/// values), a quarter of them (rounded down) for the rest, and a lag of 2 ticks.
#[unsafe(no_mangle)]
pub extern "C" fn dfn_budget_from_seconds(seconds: f64, tick_seconds: f64) -> dfn_budget {
    dfn_rt::Budget::from_seconds(seconds, tick_seconds).into()
}

/// Add `dt` seconds to each of the `count` characters and run at most `budget->ticks` of the
/// ticks that became due: the highest `priorities[i]` first (one per character, the game's:
/// e.g. the negated distance to the camera; NaN counts as the lowest; ties by position)
/// within `ticks - rest_ticks`, then the rest, the fewest ticks so far first (see
/// `dfn_budget`). With enough budget this is `dfn_crowd_advance`. Deterministic: the same inputs give the same schedule and streams.
/// Stores what it did in `*report`. Allocation-free.
///
/// Errors (no character changes): those of `dfn_crowd_advance`, `DFN_ERR_NULL` (`budget`,
/// `report`, or `priorities` with `count > 0`).
///
/// # Safety
/// As for `dfn_crowd_tick`; `priorities` an array of `count` floats (NULL when `count` is 0);
/// `budget` valid for a read and `report` for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_crowd_advance_within(
    crowd: *mut dfn_crowd,
    characters: *const *mut dfn_character,
    count: usize,
    priorities: *const f32,
    dt: f64,
    budget: *const dfn_budget,
    report: *mut dfn_budget_report,
) -> dfn_status {
    run("dfn_crowd_advance_within", || {
        // SAFETY: the caller's contract above.
        unsafe {
            budgeted(
                crowd,
                characters,
                count,
                priorities,
                budget,
                report,
                |k, chars, p, b| k.advance_within(chars, p, dt, b),
            )
        }
    })
}

/// The checks of a budgeted advance, `advance` on the crowd, the call's characters, the
/// priorities and the budget, and its report written.
///
/// # Safety
/// As for `dfn_crowd_advance_within`.
unsafe fn budgeted(
    crowd: *mut dfn_crowd,
    characters: *const *mut dfn_character,
    count: usize,
    priorities: *const f32,
    budget: *const dfn_budget,
    report: *mut dfn_budget_report,
    advance: impl FnOnce(
        &mut Crowd,
        &mut [CharRef],
        &[f32],
        &dfn_rt::Budget,
    ) -> Result<dfn_rt::BudgetReport, dfn_rt::Error>,
) -> Result<(), Failure> {
    // SAFETY: the caller's contract (that of `dfn_crowd_advance_within`).
    let (c, b, r) = unsafe {
        (
            arg_mut(crowd, "crowd")?,
            arg(budget, "budget")?,
            out(report, "report")?,
        )
    };
    let p: &[f32] = match count {
        0 => &[],
        // SAFETY: the caller's contract (an array of `count` floats).
        _ => unsafe { ptr::slice(priorities, count, "priorities")? },
    };
    // SAFETY: the caller's contract.
    unsafe { gather(c, characters, count)? };
    let done = advance(&mut c.crowd, &mut c.chars, p, &b.into());
    c.chars.clear();
    r.write(done?.into());
    Ok(())
}

/// The game's count of character ticks that still fit the frame, for
/// `dfn_crowd_advance_until`: called with the `user` pointer given there, on the calling
/// thread, before every batch of at most `DFN_MAX_GATED_BATCH` characters. It must not call
/// back into the crowd or its characters.
pub type dfn_ticks_left = Option<unsafe extern "C" fn(user: *mut c_void) -> u32>;

/// `dfn_crowd_advance_within` that also stops when the frame's time is up: before every batch
/// of at most `DFN_MAX_GATED_BATCH` characters it calls `ticks_left(user)`, the game's count of
/// character ticks that still fit (e.g. the time left divided by the cost of one tick), runs
/// at most that many next, and ends the frame when it returns 0 (`report->cut`). While the
/// priorities tick, `budget->rest_ticks` of the count are kept for the rest, so a count that
/// runs short cuts the priorities' rounds and the rest still tick. The clock makes the frame
/// depend on the machine: `dfn_budget_replay` gives the budget under which
/// `dfn_crowd_advance_within` runs the same ticks, bit for bit. The runtime reads no clock
/// itself. Allocation-free.
///
/// Errors (no character changes, `ticks_left` not called): those of
/// `dfn_crowd_advance_within`, `DFN_ERR_NULL` for a NULL `ticks_left`.
///
/// # Safety
/// As for `dfn_crowd_advance_within`; `ticks_left` safe to call with `user`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_crowd_advance_until(
    crowd: *mut dfn_crowd,
    characters: *const *mut dfn_character,
    count: usize,
    priorities: *const f32,
    dt: f64,
    budget: *const dfn_budget,
    ticks_left: dfn_ticks_left,
    user: *mut c_void,
    report: *mut dfn_budget_report,
) -> dfn_status {
    run("dfn_crowd_advance_until", || {
        let Some(f) = ticks_left else {
            return Err(fail(
                dfn_status::DFN_ERR_NULL,
                format_args!("argument 'ticks_left' is NULL"),
            ));
        };
        // SAFETY: the caller's contract above: `ticks_left` may be called with `user`.
        let mut left = || unsafe { f(user) };
        // SAFETY: the caller's contract above.
        unsafe {
            budgeted(
                crowd,
                characters,
                count,
                priorities,
                budget,
                report,
                |k, chars, p, b| k.advance_until(chars, p, dt, b, &mut left),
            )
        }
    })
}
