//! The frame budget (`Crowd::advance_within`, and `advance_until` with the game's clock): at
//! most the budget's ticks per frame, the highest priorities first and at full rate, the rest
//! behind by a bounded lag, every character still bit-identical to itself ticked alone as
//! often, the same inputs give the same streams, and a frame the clock cut replays.

use dfn::{Budget, BudgetReport, Character, Crowd, Error, fixture};
use std::sync::Arc;

mod common;
use common::{bits, seeded};

const FRAME: f64 = 1.0 / 60.0;

fn model() -> Arc<dfn::Model> {
    Arc::new(fixture::tiny_control_model())
}

fn crowd_of(model: &Arc<dfn::Model>, n: usize) -> Vec<Character> {
    (0..n)
        .map(|i| Character::new(model.clone(), &seeded(i % 2, 500 + i as u64)).unwrap())
        .collect()
}

/// Characters 0..n with priority n - i (character 0 first).
fn priorities(n: usize) -> Vec<f32> {
    (0..n).map(|i| (n - i) as f32).collect()
}

#[test]
fn with_enough_budget_it_is_advance() {
    let m = model();
    let (mut a, mut b) = (crowd_of(&m, 9), crowd_of(&m, 9));
    let mut crowd = Crowd::new(m.clone(), 9).unwrap();
    let budget = Budget {
        ticks: 1000,
        rest_ticks: 0,
        max_lag_ticks: 2,
    };
    let p = priorities(9);
    for f in 0..200 {
        let dt = FRAME * [1.0, 0.5, 2.5, 0.0][f % 4];
        let ran = crowd.advance(&mut a, dt).unwrap();
        let r = crowd.advance_within(&mut b, &p, dt, &budget).unwrap();
        assert_eq!(r.ticks as u64, ran);
        assert_eq!((r.behind, r.dropped_ticks), (0, 0));
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(bits(x), bits(y), "frame {f}");
            assert_eq!(x.alpha(), y.alpha());
        }
    }
}

#[test]
fn the_budget_goes_to_the_highest_priorities_and_each_stays_itself() {
    let m = model();
    let n = 12;
    let mut chars = crowd_of(&m, n);
    let mut alone = crowd_of(&m, n);
    let mut crowd = Crowd::new(m.clone(), n).unwrap();
    // 12 characters at 30 Hz in 60-fps frames want 6 ticks a frame on average; 4 fit, 1 of
    // them kept for the rest.
    let budget = Budget {
        ticks: 4,
        rest_ticks: 1,
        max_lag_ticks: 2,
    };
    // Shuffled priorities: character i ranks rank[i] (0 first); one NaN, ranked last.
    let mut p: Vec<f32> = (0..n).map(|i| ((i * 7) % n) as f32).collect();
    p[3] = f32::NAN;
    let frames = 240;
    let (mut dropped, mut total) = (0, 0);
    let start: Vec<u64> = chars.iter().map(|c| c.ticks()).collect();
    for f in 0..frames {
        let r = crowd
            .advance_within(&mut chars, &p, FRAME, &budget)
            .unwrap();
        assert!(r.ticks <= budget.ticks, "frame {f}: {r:?}");
        dropped += r.dropped_ticks;
        total += r.ticks as u64;
        // Each character is the same stream as a lone one ticked as often.
        for (c, a) in chars.iter().zip(alone.iter_mut()) {
            while a.ticks() < c.ticks() {
                a.tick();
            }
            assert_eq!(bits(a), bits(c), "frame {f}");
            assert!(c.alpha() <= 1.0);
        }
    }
    let ticks: Vec<u64> = chars
        .iter()
        .zip(&start)
        .map(|(c, s)| c.ticks() - s)
        .collect();
    eprintln!("ticks in 4 s by character: {ticks:?}, {total} in all, dropped {dropped}");
    assert_eq!(ticks.iter().sum::<u64>(), total);
    assert!(total <= (frames * 4) as u64 && total > (frames * 4 - 8) as u64);
    // By priority (the NaN last): the first six at the full 30 Hz (120 ticks in 4 s: 3 ticks
    // a frame by priority), the other six sharing the rest's tick (10 Hz each), none frozen.
    let mut by_rank: Vec<usize> = (0..n).collect();
    by_rank.sort_by(|&a, &b| {
        let k = |i: usize| if p[i].is_nan() { f32::MIN } else { p[i] };
        k(b).total_cmp(&k(a))
    });
    assert_eq!(by_rank[n - 1], 3);
    for &i in &by_rank[..6] {
        assert!(ticks[i] >= 118, "character {i}: {} ticks", ticks[i]);
    }
    for &i in &by_rank[6..] {
        assert!(
            (36..=44).contains(&ticks[i]),
            "character {i}: {} ticks",
            ticks[i]
        );
    }
    assert!(dropped > 0);
}

#[test]
fn the_lag_is_bounded_and_paid_back_when_the_budget_returns() {
    let m = model();
    let mut chars = crowd_of(&m, 3);
    let mut crowd = Crowd::new(m.clone(), 3).unwrap();
    let p = priorities(3);
    let none = Budget {
        ticks: 0,
        rest_ticks: 0,
        max_lag_ticks: 2,
    };
    let mut last = BudgetReport::default();
    for _ in 0..30 {
        last = crowd.advance_within(&mut chars, &p, FRAME, &none).unwrap();
        assert_eq!(last.ticks, 0);
    }
    // Half a second without ticks: each owes its 2-tick lag, the rest was dropped.
    assert_eq!(last.behind, 3);
    let t0: Vec<u64> = chars.iter().map(|c| c.ticks()).collect();
    assert!(chars.iter().all(|c| c.alpha() <= 1.0));
    // Budget back: the characters catch up (3 ticks each) and are in step again.
    let all = Budget {
        ticks: 100,
        rest_ticks: 0,
        max_lag_ticks: 2,
    };
    let r = crowd.advance_within(&mut chars, &p, FRAME, &all).unwrap();
    assert_eq!((r.ticks, r.behind, r.dropped_ticks), (9, 0, 0), "{r:?}");
    assert!(chars.iter().zip(&t0).all(|(c, t)| c.ticks() == t + 3));
    // Room for one tick only: the first by priority takes it, the others stay behind.
    for _ in 0..30 {
        crowd.advance_within(&mut chars, &p, FRAME, &none).unwrap();
    }
    let one = Budget {
        ticks: 1,
        rest_ticks: 0,
        max_lag_ticks: 2,
    };
    let r = crowd.advance_within(&mut chars, &p, FRAME, &one).unwrap();
    let t1: Vec<u64> = chars.iter().map(|c| c.ticks()).collect();
    assert_eq!((r.ticks, r.behind), (1, 3), "{r:?}");
    assert_eq!((t1[0], t1[1], t1[2]), (t0[0] + 4, t0[1] + 3, t0[2] + 3));
    let t0 = t1;
    // A lag of 0: whatever does not fit is dropped at once; character 0 (first by priority)
    // takes the one tick of every frame.
    let tight = Budget {
        ticks: 1,
        rest_ticks: 0,
        max_lag_ticks: 0,
    };
    for _ in 0..4 {
        let r = crowd
            .advance_within(&mut chars, &p, 2.0 * FRAME, &tight)
            .unwrap();
        assert_eq!((r.ticks, r.behind), (1, 0));
    }
    assert_eq!(chars[0].ticks(), t0[0] + 4);
    assert_eq!(chars[1].ticks(), t0[1]);
}

#[test]
fn the_same_inputs_give_the_same_schedule() {
    let m = model();
    let run = || {
        let mut chars = crowd_of(&m, 10);
        let mut crowd = Crowd::new(m.clone(), 10).unwrap();
        let mut out = Vec::new();
        for f in 0..150 {
            // Priorities that move (a camera passing by) and a budget that varies.
            let p: Vec<f32> = (0..10)
                .map(|i| -((i as f32 - (f as f32 / 15.0)).abs()))
                .collect();
            let b = Budget {
                ticks: [2, 3, 5][f % 3],
                rest_ticks: 1,
                max_lag_ticks: 1,
            };
            let r = crowd.advance_within(&mut chars, &p, FRAME, &b).unwrap();
            out.push((r, chars.iter().map(bits).collect::<Vec<_>>()));
        }
        out
    };
    assert!(run() == run());
}

#[test]
fn bad_calls_change_nothing() {
    let m = model();
    let mut chars = crowd_of(&m, 4);
    let before: Vec<_> = chars.iter().map(bits).collect();
    let mut crowd = Crowd::new(m.clone(), 4).unwrap();
    let b = Budget::from_seconds(0.001, 0.0001);
    assert_eq!(b.ticks, 10);
    for (p, dt) in [
        (vec![1.0; 3], FRAME),
        (vec![1.0; 4], f64::NAN),
        (vec![1.0; 4], -1.0),
    ] {
        assert!(matches!(
            crowd.advance_within(&mut chars, &p, dt, &b),
            Err(Error::InvalidArgument(_))
        ));
    }
    let mut five = crowd_of(&m, 5);
    assert!(matches!(
        crowd.advance_within(&mut five, &[0.0; 5], FRAME, &b),
        Err(Error::BufferTooSmall { .. })
    ));
    assert_eq!(chars.iter().map(bits).collect::<Vec<_>>(), before);
    assert!(chars.iter().all(|c| c.alpha() == 0.0));
    for (s, t) in [
        (f64::NAN, 1.0),
        (1.0, 0.0),
        (-1.0, 1.0),
        (1.0, f64::INFINITY),
    ] {
        assert_eq!(Budget::from_seconds(s, t).ticks, 0, "{s} / {t}");
    }
}

/// `advance_until` with a count that never runs out is `advance_within`, batch by batch of
/// at most `MAX_GATED_BATCH` characters.
#[test]
fn a_count_that_never_runs_out_changes_nothing() {
    let m = model();
    let n = 30;
    let (mut a, mut b) = (crowd_of(&m, n), crowd_of(&m, n));
    let mut crowd = Crowd::new(m.clone(), n).unwrap();
    let budget = Budget {
        ticks: 20,
        rest_ticks: 5,
        max_lag_ticks: 2,
    };
    let p = priorities(n);
    for f in 0..60 {
        let dt = FRAME * [1.0, 2.5, 0.5][f % 3];
        let want = crowd.advance_within(&mut a, &p, dt, &budget).unwrap();
        let mut asked = 0;
        let mut plenty = || {
            asked += 1;
            1000
        };
        let got = crowd
            .advance_until(&mut b, &p, dt, &budget, &mut plenty)
            .unwrap();
        assert_eq!(got, want, "frame {f}");
        assert!(!got.cut);
        assert!(asked >= (got.ticks as usize).div_ceil(dfn::MAX_GATED_BATCH));
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(bits(x), bits(y), "frame {f}");
        }
    }
}

/// A count that runs out cuts the frame after exactly the ticks it allowed, never more than
/// it said fit at any call; `advance_within` under the report's `replay` budget runs the same
/// frame bit for bit, wherever the cut fell (by priority, in the rest, in the last rounds).
#[test]
fn a_cut_frame_is_a_prefix_of_the_schedule_and_replays() {
    let m = model();
    let n = 12;
    let (mut live, mut replayed) = (crowd_of(&m, n), crowd_of(&m, n));
    let mut crowd = Crowd::new(m.clone(), n).unwrap();
    let budget = Budget {
        ticks: 10,
        rest_ticks: 3,
        max_lag_ticks: 2,
    };
    let mut cuts = 0;
    for f in 0..150 {
        let p: Vec<f32> = (0..n).map(|i| ((i * 7 + f) % n) as f32).collect();
        let allowed = [0u32, 1, 3, 7, 8, 9, 11, 40][f % 8];
        let mut left = allowed;
        let mut count = || {
            let now = left;
            // What the game's clock says before each batch: what is left of its allowance.
            left = left.saturating_sub(left.min(dfn::MAX_GATED_BATCH as u32));
            now
        };
        let r = crowd
            .advance_until(&mut live, &p, 2.0 * FRAME, &budget, &mut count)
            .unwrap();
        assert!(r.ticks <= allowed.min(budget.ticks), "frame {f}: {r:?}");
        match allowed {
            0 => assert!(r.cut && r.ticks == 0),
            40 => assert!(!r.cut, "frame {f}: more than the budget fits"),
            _ => {}
        }
        cuts += r.cut as usize;
        let again = crowd
            .advance_within(&mut replayed, &p, 2.0 * FRAME, &r.replay(&budget))
            .unwrap();
        assert_eq!(
            (
                again.ticks,
                again.priority_ticks,
                again.behind,
                again.dropped_ticks
            ),
            (r.ticks, r.priority_ticks, r.behind, r.dropped_ticks),
            "frame {f}"
        );
        for (x, y) in live.iter().zip(&replayed) {
            assert_eq!(bits(x), bits(y), "frame {f}");
            assert_eq!(x.alpha(), y.alpha());
        }
    }
    assert!(cuts > 50, "{cuts} cut frames");
}

/// A count of 0 from the start: nothing ticks, the time is owed (up to the lag).
#[test]
fn no_time_no_ticks() {
    let m = model();
    let mut chars = crowd_of(&m, 4);
    let before: Vec<_> = chars.iter().map(bits).collect();
    let mut crowd = Crowd::new(m.clone(), 4).unwrap();
    let b = Budget::from_seconds(0.001, 0.0001);
    let r = crowd
        .advance_until(&mut chars, &[0.0; 4], 0.1, &b, &mut || 0)
        .unwrap();
    assert_eq!((r.ticks, r.cut, r.behind), (0, true, 4));
    // 0.1 s at 30 Hz is 3 ticks owed each: 2 kept (the lag), 1 dropped.
    assert_eq!(r.dropped_ticks, 4);
    assert_eq!(chars.iter().map(bits).collect::<Vec<_>>(), before);
    // Bad calls are refused before the count is asked.
    let mut asked = false;
    assert!(
        crowd
            .advance_until(&mut chars, &[0.0; 3], 0.1, &b, &mut || {
                asked = true;
                9
            })
            .is_err()
    );
    assert!(!asked);
}

/// A count that runs short every frame still leaves the rest their share: while the
/// priorities tick, `rest_ticks` of the count are kept, so the characters the priorities leave
/// out keep ticking (fewest ticks first) instead of freezing.
#[test]
fn a_short_count_keeps_the_rests_share() {
    let m = model();
    let n = 16;
    let mut chars = crowd_of(&m, n);
    let mut crowd = Crowd::new(m.clone(), n).unwrap();
    let budget = Budget {
        ticks: 16,
        rest_ticks: 4,
        max_lag_ticks: 1,
    };
    let p = priorities(n);
    for f in 0..48 {
        // Time runs out as batches run: 3 ticks' worth at the start, one less per look.
        let mut left = 3u32;
        let mut count = || {
            let now = left;
            left = left.saturating_sub(1);
            now
        };
        let r = crowd
            .advance_until(&mut chars, &p, 1.0 / 30.0, &budget, &mut count)
            .unwrap();
        assert!(r.cut && r.ticks <= 3, "frame {f}: {r:?}");
        assert_eq!(
            r.priority_ticks, 0,
            "frame {f}: the reserve covers the whole count"
        );
    }
    let ticks: Vec<u64> = chars.iter().map(|c| c.ticks()).collect();
    assert!(
        ticks.iter().all(|&t| t >= 5),
        "a character froze: {ticks:?}"
    );
}
