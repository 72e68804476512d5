//! The loss-curve PNG of a training run (from the per-stage CSV logs).

use crate::plot::{Canvas, Chart, Mark, Series, palette};
use std::path::Path;

/// Read a loss CSV: header names and rows.
fn read_csv(path: &Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let t = std::fs::read_to_string(path).ok()?;
    let mut lines = t.lines();
    let head = lines.next()?.split(',').map(str::to_string).collect();
    let rows = lines
        .map(|l| l.split(',').filter_map(|v| v.parse().ok()).collect())
        .collect();
    Some((head, rows))
}

/// Render `loss_{ae,traj,dyn}.csv` of `work_dir` into `work_dir/loss_curves.png`: one panel
/// per stage, log10 of every logged term (non-positive values are skipped) against the step.
pub fn plot_losses(work_dir: &Path) -> Result<std::path::PathBuf, String> {
    let (w, h) = (560u32, 380u32);
    let stages = [
        ("ae", "stage 1: pose auto-encoder"),
        ("traj", "stage 2: trajectory seq2seq"),
        ("dyn", "stage 3: dynamics"),
    ];
    let mut canvas = Canvas::new(w * stages.len() as u32, h, [255, 255, 255]);
    for (i, (stage, title)) in stages.iter().enumerate() {
        let Some((head, rows)) = read_csv(&work_dir.join(format!("loss_{stage}.csv"))) else {
            continue;
        };
        let series = (1..head.len())
            .filter(|&c| head[c] != "beta")
            .enumerate()
            .map(|(k, c)| Series {
                label: head[c].clone(),
                color: palette(k),
                points: rows
                    .iter()
                    .filter(|r| r.len() > c && r[c] > 0.0)
                    .map(|r| (r[0], r[c].log10()))
                    .collect(),
                mark: if c == 1 { Mark::Line } else { Mark::ThinLine },
            })
            .collect();
        let chart = Chart {
            title: title.to_string(),
            x_label: "step".into(),
            y_label: "log10 loss".into(),
            series,
            ..Default::default()
        };
        canvas.paste(&chart.render(w, h), (i as u32 * w) as i32, 0);
    }
    let out = work_dir.join("loss_curves.png");
    canvas.save_png(&out)?;
    Ok(out)
}
