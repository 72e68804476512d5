//! Per-stage loss logs (`work_dir/loss_{ae,traj,dyn}.csv`, a row every 10 steps) and the
//! progress line on stderr.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// A CSV loss log.
pub(super) struct Log {
    file: std::fs::File,
}

impl Log {
    /// Open `path` with the column names `header`: appended to when `append` (a resumed stage),
    /// else truncated. The header is written to a new or truncated file.
    pub(super) fn new(path: &Path, header: &str, append: bool) -> Result<Log, String> {
        let exists = path.exists();
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(append)
            .write(true)
            .truncate(!append)
            .open(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if !append || !exists {
            writeln!(file, "{header}").map_err(|e| e.to_string())?;
        }
        Ok(Log { file })
    }

    fn row(&mut self, v: &[f64]) {
        let s: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
        let _ = writeln!(self.file, "{}", s.join(","));
    }

    /// Every 10th step and the last one: append the row (step, loss, terms...) and print the
    /// progress line. The row is only computed then (it reads tensors back).
    pub(super) fn report(
        &mut self,
        stage: &str,
        step: usize,
        steps: usize,
        t0: Instant,
        row: impl FnOnce() -> Vec<f64>,
    ) {
        if step.is_multiple_of(10) || step + 1 == steps {
            let r = row();
            self.row(&r);
            progress(stage, step, steps, t0, r[1]);
        }
    }
}

fn progress(stage: &str, step: usize, steps: usize, t0: Instant, loss: f64) {
    let el = t0.elapsed().as_secs_f64();
    let eta = el / (step as f64 + 1.0) * (steps - step - 1) as f64;
    eprint!(
        "\r[{stage}] {:>6}/{steps} {:>5.1}% loss {loss:>10.4}  {:>6.0}s elapsed, ~{eta:>5.0}s left   ",
        step + 1,
        100.0 * (step + 1) as f64 / steps as f64,
        el
    );
    if step + 1 == steps {
        eprintln!();
    }
}

/// First and last logged losses of a stage's CSV (for smoke tests and docs): the means of the
/// first and of the last fifth of the rows.
pub fn loss_trend(path: &Path) -> Option<(f64, f64)> {
    let t = std::fs::read_to_string(path).ok()?;
    let rows: Vec<f64> = t
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(1)?.parse().ok())
        .collect();
    let k = (rows.len() / 5).max(1);
    let first = rows.iter().take(k).sum::<f64>() / k.min(rows.len()).max(1) as f64;
    let last = rows.iter().rev().take(k).sum::<f64>() / k.min(rows.len()).max(1) as f64;
    Some((first, last))
}
