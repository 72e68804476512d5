//! [`Crowd`]: many characters of one model ticked together, each network layer run once for
//! all of them (`docs/performance.md`, "Crowds").

use super::character::Character;
use crate::Error;
use crate::generator::Model;
use crate::generator::batch::{BatchScratch, generate_batch};
use std::borrow::BorrowMut;
use std::ops::Range;
use std::sync::Arc;

/// The most characters one [`Crowd`] ticks at once.
pub const MAX_CROWD: usize = 4096;

/// Working memory to tick up to `capacity` characters of one model together.
///
/// The characters stay the caller's (a slice of `Character`s or of `&mut Character`s, any
/// order, any subset per call): a crowd holds only batched buffers, so an engine may split its characters into chunks and
/// give each worker thread its own `Crowd` (the runtime has no thread pool). Each network
/// runs once per layer for the whole batch, reading every weight row once; every character
/// comes out bit-identical to the same character ticked alone ([`Character::tick`],
/// [`Character::advance`]). Allocation-free after [`new`](Self::new).
#[derive(Clone, Debug)]
pub struct Crowd {
    model: Arc<Model>,
    bs: BatchScratch,
    /// Indices of the characters that tick in the current round.
    pub(super) due: Vec<usize>,
    /// Ticks run per character in the current [`advance`](Self::advance).
    pub(super) ran: Vec<u32>,
    /// The order in which characters tick when a round is cut short (by priority in
    /// [`advance_within`](Self::advance_within)).
    pub(super) order: Vec<usize>,
    /// The characters beyond the priorities in the current
    /// [`advance_within`](Self::advance_within).
    pub(super) rest: Vec<usize>,
}

impl Crowd {
    /// Buffers to tick up to `capacity` (1 to [`MAX_CROWD`]) characters of `model` at once.
    /// The only allocation of a crowd's life.
    pub fn new(model: Arc<Model>, capacity: usize) -> Result<Crowd, Error> {
        if !(1..=MAX_CROWD).contains(&capacity) {
            return Err(Error::InvalidArgument(
                "crowd capacity must be 1 to MAX_CROWD characters",
            ));
        }
        let bs = BatchScratch::new(&model, capacity);
        Ok(Crowd {
            model,
            bs,
            due: Vec::with_capacity(capacity),
            ran: vec![0; capacity],
            order: Vec::with_capacity(capacity),
            rest: Vec::with_capacity(capacity),
        })
    }

    /// The model whose characters it ticks.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The most characters one call takes.
    pub fn capacity(&self) -> usize {
        self.bs.capacity()
    }

    fn check<C: BorrowMut<Character>>(&self, characters: &[C]) -> Result<(), Error> {
        if characters.len() > self.capacity() {
            return Err(Error::BufferTooSmall {
                needed: characters.len(),
                got: self.capacity(),
            });
        }
        if !characters.iter().all(|c| c.borrow().runs(&self.model)) {
            return Err(Error::InvalidArgument(
                "a character of another model was given to a crowd",
            ));
        }
        Ok(())
    }

    /// Run exactly one tick of every character, as [`Character::tick`] on each.
    ///
    /// Errors (nothing ticked): [`Error::BufferTooSmall`] for more characters than the
    /// capacity, [`Error::InvalidArgument`] for a character of another model (another `Arc`,
    /// even of an equal file). Allocation-free.
    pub fn tick<C: BorrowMut<Character>>(&mut self, characters: &mut [C]) -> Result<(), Error> {
        self.check(characters)?;
        self.due.clear();
        self.due.extend(0..characters.len());
        self.batch(characters, 0..characters.len());
        Ok(())
    }

    /// Add `dt` seconds to every character and run the ticks that became due, as
    /// [`Character::advance`] on each: the characters due at the same time tick together.
    /// Returns the number of character ticks run.
    ///
    /// Errors (nothing changed): those of [`tick`](Self::tick), and [`Error::InvalidArgument`]
    /// for a `dt` that is not finite and `>= 0`. Allocation-free.
    pub fn advance<C: BorrowMut<Character>>(
        &mut self,
        characters: &mut [C],
        dt: f64,
    ) -> Result<u64, Error> {
        self.check_advance(characters, dt)?;
        self.start_frame(characters, dt);
        let total = self.rounds_in_order(characters, usize::MAX, &mut Gate::open());
        for c in characters.iter_mut() {
            c.borrow_mut().settle_time();
        }
        Ok(total as u64)
    }

    /// The checks of an advance: `dt` finite and `>= 0`, and those of [`tick`](Self::tick).
    pub(super) fn check_advance<C: BorrowMut<Character>>(
        &self,
        characters: &[C],
        dt: f64,
    ) -> Result<(), Error> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidArgument("dt must be finite and >= 0"));
        }
        self.check(characters)
    }

    /// Begin an advance of checked characters: `dt` on every clock, no ticks run yet, the
    /// order their index.
    pub(super) fn start_frame<C: BorrowMut<Character>>(&mut self, characters: &mut [C], dt: f64) {
        let n = characters.len();
        self.ran[..n].fill(0);
        for c in characters.iter_mut() {
            c.borrow_mut().accumulator += dt;
        }
        self.order.clear();
        self.order.extend(0..n);
    }

    /// Rounds of one tick per due character, in the order of `self.order`, at most `limit`
    /// ticks in all (the first due characters in that order tick when the limit cuts a round)
    /// and as far as `gate` lets them; the ticks run. Counts them in `self.ran`.
    pub(super) fn rounds_in_order<C: BorrowMut<Character>>(
        &mut self,
        characters: &mut [C],
        limit: usize,
        gate: &mut Gate,
    ) -> usize {
        let mut used = 0;
        while used < limit {
            self.due.clear();
            for &i in &self.order {
                if self.due.len() == limit - used {
                    break;
                }
                if characters[i].borrow().is_due(self.ran[i]) {
                    self.due.push(i);
                }
            }
            if self.due.is_empty() {
                break;
            }
            let ran = self.timed_round(characters, gate);
            used += ran;
            if ran < self.due.len() {
                break;
            }
        }
        used
    }

    /// One tick of the characters in `self.due` as part of an advance, in batches as far as `gate` lets them: each
    /// ticked character's clock pays for its tick and the tick is counted in `self.ran`. The
    /// number of ticks run (the first of `self.due`).
    pub(super) fn timed_round<C: BorrowMut<Character>>(
        &mut self,
        characters: &mut [C],
        gate: &mut Gate,
    ) -> usize {
        let mut done = 0;
        while done < self.due.len() {
            let n = gate.allow(self.due.len() - done);
            if n == 0 {
                break;
            }
            self.batch(characters, done..done + n);
            for &i in &self.due[done..done + n] {
                characters[i].borrow_mut().spend_tick();
                self.ran[i] += 1;
            }
            done += n;
        }
        done
    }

    /// One tick of the characters `self.due[range]` (checked: this model, within the
    /// capacity), together.
    fn batch<C: BorrowMut<Character>>(&mut self, characters: &mut [C], range: Range<usize>) {
        let due = &self.due[range];
        let done = generate_batch(&self.model, characters, due, &mut self.bs);
        debug_assert!(done, "crowd: the batch was checked");
        for &i in due {
            characters[i].borrow_mut().finish_tick();
        }
    }
}

/// How far the ticks of an advance may go: everywhere ([`Gate::open`]), or as far as the
/// game's count of character ticks that still fit the frame ([`Crowd::advance_until`]).
#[derive(Default)]
pub(super) struct Gate<'a> {
    /// The game's count, asked before every batch.
    ticks_left: Option<&'a mut dyn FnMut() -> u32>,
    /// Ticks of the count kept for later (the rest's share while the priorities tick).
    reserve: usize,
    /// The count (or the reserve) stopped a batch that the budget would have run.
    held: bool,
    /// The count said 0: nothing more runs this frame.
    closed: bool,
}

impl<'a> Gate<'a> {
    /// No limit.
    pub(super) fn open() -> Gate<'static> {
        Gate::default()
    }

    /// Limited by `ticks_left`.
    pub(super) fn new(ticks_left: &'a mut dyn FnMut() -> u32) -> Gate<'a> {
        Gate {
            ticks_left: Some(ticks_left),
            ..Gate::default()
        }
    }

    /// Keep `ticks` of the count for later: until it is set back to 0, a batch runs only
    /// within what the count says beyond them.
    pub(super) fn reserve(&mut self, ticks: usize) {
        self.reserve = ticks;
    }

    /// How many of the next `want` ticks run now as one batch: all of them without a count,
    /// else at most the count beyond the reserve and [`MAX_GATED_BATCH`]; 0 (for good) once
    /// the count says 0, 0 (for now) while the reserve takes all of it.
    fn allow(&mut self, want: usize) -> usize {
        if self.closed {
            return 0;
        }
        let Some(f) = self.ticks_left.as_mut() else {
            return want;
        };
        let left = f() as usize;
        self.closed = left == 0;
        let n = left.saturating_sub(self.reserve);
        self.held |= n == 0;
        n.min(want).min(MAX_GATED_BATCH)
    }

    /// Whether the count ran fewer ticks than the budget would have: it ended the frame, or
    /// the reserve ended the priorities' rounds.
    pub(super) fn cut(&self) -> bool {
        self.held
    }
}

/// The most characters [`Crowd::advance_until`] ticks between two looks at the game's count:
/// beyond 8 a batch reads its weights no faster per character (`docs/performance.md`,
/// "Crowds"), and a frame then overruns by at most one batch's worth of misjudged ticks.
pub const MAX_GATED_BATCH: usize = 8;
