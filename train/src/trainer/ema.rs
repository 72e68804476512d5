//! An exponential moving average of a stage's weights (`dynamics.ema`, `docs/training.md`):
//! the average, not the last step's weights, is what the stage exports, so a run's result
//! depends less on where the last few hundred noisy steps left it.

use crate::nets::Tensors;

/// Name prefix of the average's tensors inside a mid-stage checkpoint.
const PREFIX: &str = "ema.";

/// The moving average of a model's tensors.
pub(super) struct Ema {
    decay: f32,
    avg: Option<Tensors>,
}

impl Ema {
    /// An average with the given decay (within `0..1`), empty until the first update.
    pub(super) fn new(decay: f32) -> Result<Ema, String> {
        if !(0.0..1.0).contains(&decay) {
            return Err(format!("dynamics.ema {decay} must be within 0..1"));
        }
        Ok(Ema { decay, avg: None })
    }

    /// Move the average toward `live`, the weights after optimiser step `step` (0-based), by
    /// `1 - min(decay, (1 + step) / (10 + step))`: the early average forgets the initial
    /// weights quickly, the late one spans about `1 / (1 - decay)` steps.
    pub(super) fn update(&mut self, step: usize, live: Tensors) {
        let d = self.decay.min((1 + step) as f32 / (10 + step) as f32);
        match &mut self.avg {
            None => self.avg = Some(live),
            Some(avg) => {
                for ((_, _, a), (_, _, l)) in avg.iter_mut().zip(&live) {
                    for (a, &l) in a.iter_mut().zip(l) {
                        *a = d * *a + (1.0 - d) * l;
                    }
                }
            }
        }
    }

    /// The average (`None` before the first update).
    pub(super) fn average(&self) -> Option<&Tensors> {
        self.avg.as_ref()
    }

    /// A checkpoint's tensors: `live` and, under prefixed names, the average.
    pub(super) fn checkpoint(&self, mut live: Tensors) -> Tensors {
        if let Some(avg) = &self.avg {
            live.extend(
                avg.iter()
                    .map(|(n, s, v)| (format!("{PREFIX}{n}"), s.clone(), v.clone())),
            );
        }
        live
    }

    /// Take the average back from a checkpoint's tensors (nothing when it holds none).
    pub(super) fn restore(&mut self, t: &Tensors) {
        let avg: Tensors = t
            .iter()
            .filter_map(|(n, s, v)| {
                Some((n.strip_prefix(PREFIX)?.to_string(), s.clone(), v.clone()))
            })
            .collect();
        self.avg = (!avg.is_empty()).then_some(avg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(v: f32) -> Tensors {
        vec![("w".into(), vec![1], vec![v])]
    }

    #[test]
    fn averages_and_round_trips_through_a_checkpoint() {
        assert!(Ema::new(1.0).is_err());
        assert!(Ema::new(f32::NAN).is_err());
        let mut e = Ema::new(0.5).unwrap();
        assert!(e.average().is_none());
        e.update(0, one(4.0));
        assert_eq!(e.average().unwrap()[0].2, [4.0]);
        // Step 0: d = min(0.5, 1/10) = 0.1.
        e.update(0, one(0.0));
        assert!((e.average().unwrap()[0].2[0] - 0.4).abs() < 1e-6);
        // Late steps: d = 0.5.
        e.update(1000, one(1.0));
        assert!((e.average().unwrap()[0].2[0] - 0.7).abs() < 1e-6);
        let ck = e.checkpoint(one(9.0));
        assert_eq!(ck.len(), 2);
        assert_eq!(ck[1].0, "ema.w");
        let mut r = Ema::new(0.5).unwrap();
        r.restore(&ck);
        assert_eq!(r.average(), e.average());
        r.restore(&one(3.0));
        assert!(r.average().is_none());
    }
}
