//! The control evaluation's PNG figures (`docs/evaluation.md`, "Plots"): top views of the
//! path runs and of the changes of direction, commanded against achieved speed and turn rate.

use super::control::ControlFigures;
use super::control_report::ControlReport;
use super::figures::slug;
use crate::plot::{Canvas, Chart, Mark, Series, Track, palette, top_view};
use std::path::Path;

fn save(c: &Canvas, dir: &Path, name: &str, out: &mut Vec<String>) -> Result<(), String> {
    c.save_png(&dir.join(name))?;
    out.push(name.to_string());
    Ok(())
}

/// Write the control figures; returns the file names.
pub(super) fn write_all(
    dir: &Path,
    rep: &ControlReport,
    figs: &ControlFigures,
) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    for (name, tracks) in &figs.paths {
        let Some(path) = tracks.first().and_then(|t| t.path.as_ref()) else {
            continue;
        };
        let row = rep.paths.iter().find(|p| &p.path == name);
        let commanded = Track {
            label: "COMMANDED PATH".into(),
            color: [90, 90, 90],
            points: path.outline(),
        };
        let achieved: Vec<Track> = tracks
            .iter()
            .enumerate()
            .map(|(k, t)| Track {
                label: format!("SEED {}", k + 1),
                color: palette(k),
                points: t.root.clone(),
            })
            .collect();
        let title = match row {
            Some(r) => format!(
                "{} {} {:.1} M/S: MEAN {:.2} MAX {:.2} M",
                name.to_uppercase(),
                r.style.to_uppercase(),
                r.speed,
                r.mean_distance,
                r.max_distance
            ),
            None => name.to_uppercase(),
        };
        let c = top_view(&title, &[commanded], &achieved, 640, 640);
        save(
            &c,
            dir,
            &format!("control_path_{}.png", slug(name)),
            &mut out,
        )?;
    }
    if !figs.redirects.is_empty() {
        let mut commanded = Vec::new();
        let mut achieved = Vec::new();
        for (k, (angle, at, t)) in figs.redirects.iter().enumerate() {
            let Some(&p) = t.root.get(*at) else { continue };
            let h = t.yaw[0] + angle.to_radians();
            let len = 3.0;
            commanded.push(Track {
                label: String::new(),
                color: palette(k),
                points: vec![p, [p[0] + len * h.sin(), p[1] + len * h.cos()]],
            });
            achieved.push(Track {
                label: format!("{angle:+.0} DEG"),
                color: palette(k),
                points: t.root.clone(),
            });
        }
        let c = top_view(
            "DIRECTION CHANGES, SEED 1 (DASHED: NEW)",
            &commanded,
            &achieved,
            640,
            640,
        );
        save(&c, dir, "control_redirect.png", &mut out)?;
    }
    if !rep.speed_tracking.is_empty() {
        let mut ch = Chart {
            title: "SPEED TRACKING: ACHIEVED VS COMMANDED".into(),
            x_label: "COMMANDED SPEED (M/S)".into(),
            y_label: "ACHIEVED MEAN ROOT SPEED (M/S)".into(),
            y_from_zero: true,
            ..Default::default()
        };
        let top = rep
            .speed_tracking
            .iter()
            .map(|s| s.range[1] as f64)
            .fold(0.5, f64::max);
        ch.series.push(Series {
            label: "COMMANDED".into(),
            color: [90, 90, 90],
            points: vec![(0.0, 0.0), (top, top)],
            mark: Mark::Dashed,
        });
        for (i, s) in rep.speed_tracking.iter().enumerate() {
            ch.series.push(Series {
                label: s.style.to_uppercase(),
                color: palette(i),
                points: s
                    .commands
                    .iter()
                    .flat_map(|c| c.achieved.iter().map(|&a| (c.commanded, a)))
                    .collect(),
                mark: Mark::Dots,
            });
        }
        save(&ch.render(640, 480), dir, "control_speed.png", &mut out)?;
    }
    if !rep.turning.is_empty() {
        let mut ch = Chart {
            title: "TURNING: ACHIEVED VS COMMANDED".into(),
            x_label: "COMMANDED TURN RATE (DEG/S, + LEFT)".into(),
            y_label: "ACHIEVED HEADING RATE (DEG/S)".into(),
            ..Default::default()
        };
        let top = rep
            .turning
            .iter()
            .flat_map(|t| t.commands.iter().map(|c| c.commanded_deg_s.abs()))
            .fold(10.0, f64::max);
        ch.series.push(Series {
            label: "COMMANDED".into(),
            color: [90, 90, 90],
            points: vec![(-top, -top), (top, top)],
            mark: Mark::Dashed,
        });
        for (i, t) in rep.turning.iter().enumerate() {
            ch.series.push(Series {
                label: format!("{} {}", t.style, t.mode.replace('_', " ")).to_uppercase(),
                color: palette(i),
                points: t
                    .commands
                    .iter()
                    .flat_map(|c| c.achieved_deg_s.iter().map(|&a| (c.commanded_deg_s, a)))
                    .collect(),
                mark: Mark::Dots,
            });
        }
        save(&ch.render(640, 480), dir, "control_turn.png", &mut out)?;
    }
    Ok(out)
}
