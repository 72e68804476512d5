//! The evaluation's PNG figures (see `docs/evaluation.md` for what each shows).

use super::datastats::DataStats;
use super::report::{EvalReport, latent_pca};
use super::{FigureInput, LATENT_TICKS, LatentOut, Start};
use crate::plot::{Band, Chart, FilmRow, Mark, Series, StickSkeleton, View, filmstrip, palette};
use dfn::Model;
use std::path::Path;

/// A file-name-safe version of a start name.
pub fn slug(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn save(
    c: &crate::plot::Canvas,
    dir: &Path,
    name: &str,
    out: &mut Vec<String>,
) -> Result<(), String> {
    c.save_png(&dir.join(name))?;
    out.push(name.to_string());
    Ok(())
}

/// Write every figure; returns the file names.
pub(super) fn write_all(
    dir: &Path,
    model: &Model,
    stats: &DataStats,
    starts: &[Start],
    inputs: &[FigureInput],
    lat: &[LatentOut],
    rep: &EvalReport,
) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let rate = model.rate_hz() as f64;
    let r = 3 * stats.joints;
    // Diversity over time, all starts.
    let mut ch = Chart {
        title: "APD OF ROLLOUTS OVER TIME".into(),
        x_label: "TIME (S)".into(),
        y_label: "APD (M)".into(),
        y_from_zero: true,
        ..Default::default()
    };
    for (i, (st, fi)) in starts.iter().zip(inputs).enumerate() {
        let pts: Vec<(f64, f64)> = fi
            .apd_curve
            .iter()
            .enumerate()
            .map(|(k, &a)| ((k + 1) as f64 / rate, a))
            .collect();
        let t1 = pts.last().map(|p| p.0).unwrap_or(1.0);
        let data_apd = rep.starts[i].diversity.data_apd;
        ch.series.push(Series {
            label: st.name.clone(),
            color: palette(i),
            points: pts,
            mark: Mark::Line,
        });
        ch.series.push(Series {
            label: format!("DATA {}", st.data_class),
            color: palette(i),
            points: vec![(0.0, data_apd), (t1, data_apd)],
            mark: Mark::Dashed,
        });
    }
    save(&ch.render(720, 420), dir, "diversity.png", &mut out)?;
    for (i, (st, fi)) in starts.iter().zip(inputs).enumerate() {
        let s = slug(&st.name);
        let f9 = &rep.starts[i].fig9;
        let col = palette(i);
        // Fig. 9, short: the diversity rollouts.
        let t_end = f9.series.last().map(|p| p[0]).unwrap_or(1.0);
        let ch = Chart {
            title: format!("DISTANCE TO MEAN POSE: {}", st.name),
            x_label: "TIME (S)".into(),
            y_label: "MEAN JOINT DISTANCE TO DATA MEAN POSE (M)".into(),
            y_from_zero: true,
            bands: vec![
                Band {
                    label: format!("DATA {} P5-P95", f9.data_class),
                    color: [90, 90, 90],
                    points: vec![
                        (0.0, f9.data_p5, f9.data_p95),
                        (t_end, f9.data_p5, f9.data_p95),
                    ],
                },
                Band {
                    label: "ROLLOUTS P5-P95".into(),
                    color: col,
                    points: f9.series.iter().map(|p| (p[0], p[2], p[3])).collect(),
                },
            ],
            series: vec![
                Series {
                    label: "DATA MEDIAN".into(),
                    color: [90, 90, 90],
                    points: vec![(0.0, f9.data_p50), (t_end, f9.data_p50)],
                    mark: Mark::Dashed,
                },
                Series {
                    label: "ROLLOUT MEAN".into(),
                    color: col,
                    points: f9.series.iter().map(|p| (p[0], p[1])).collect(),
                    mark: Mark::Line,
                },
            ],
            ..Default::default()
        };
        save(
            &ch.render(720, 420),
            dir,
            &format!("fig9_{s}.png"),
            &mut out,
        )?;
        // Fig. 9, long: per-second means of the stability rollouts.
        let len = fi.dist_per_s.iter().map(|v| v.len()).max().unwrap_or(0) as f64;
        let mut ch = Chart {
            title: format!("DISTANCE TO MEAN POSE, LONG ROLLOUTS: {}", st.name),
            x_label: "TIME (S)".into(),
            y_label: "1-S MEAN DISTANCE TO DATA MEAN POSE (M)".into(),
            y_from_zero: true,
            bands: vec![Band {
                label: format!("DATA {} P5-P95", f9.data_class),
                color: [90, 90, 90],
                points: vec![
                    (0.0, f9.data_p5, f9.data_p95),
                    (len, f9.data_p5, f9.data_p95),
                ],
            }],
            ..Default::default()
        };
        for (k, d) in fi.dist_per_s.iter().enumerate() {
            ch.series.push(Series {
                label: format!("ROLLOUT {}", k + 1),
                color: palette(k),
                points: d
                    .iter()
                    .enumerate()
                    .map(|(t, &v)| ((t + 1) as f64, v))
                    .collect(),
                mark: Mark::ThinLine,
            });
        }
        save(
            &ch.render(900, 420),
            dir,
            &format!("fig9_long_{s}.png"),
            &mut out,
        )?;
        // Class occupancy over time.
        let tr = &rep.starts[i].transitions;
        let mut ch = Chart {
            title: format!(
                "NEAREST-CLASS OCCUPANCY: {} ({:.2} TRANSITIONS/MIN)",
                st.name, tr.per_minute
            ),
            x_label: "TIME (S)".into(),
            y_label: "FRACTION OF LABELS".into(),
            x_range: Some((0.0, tr.occupancy_over_time.len() as f64 * tr.bin_s)),
            y_range: Some((0.0, 1.05)),
            ..Default::default()
        };
        for (c, name) in tr.classes.iter().enumerate() {
            ch.series.push(Series {
                label: name.clone(),
                color: palette(c),
                points: tr
                    .occupancy_over_time
                    .iter()
                    .enumerate()
                    .map(|(b, occ)| ((b as f64 + 0.5) * tr.bin_s, occ[c]))
                    .collect(),
                mark: Mark::Line,
            });
        }
        save(
            &ch.render(720, 420),
            dir,
            &format!("occupancy_{s}.png"),
            &mut out,
        )?;
        // Filmstrip: up to 4 rollouts (front) and the first from the side, one frame a second.
        let ticks = fi.div.first().map(|v| v.len() / r).unwrap_or(0);
        if ticks > 0 {
            let cols = 8usize.min((ticks as f64 / rate).floor() as usize + 1);
            let at: Vec<usize> = (0..cols)
                .map(|c| ((c as f64 * rate).round() as usize).min(ticks - 1))
                .collect();
            let frames = |v: &Vec<f32>| -> Vec<Vec<[f32; 3]>> {
                at.iter()
                    .map(|&k| {
                        v[k * r..(k + 1) * r]
                            .chunks_exact(3)
                            .map(|p| [p[0], p[1], p[2]])
                            .collect()
                    })
                    .collect()
            };
            let sk = StickSkeleton::from_names(&model.skeleton().names, &model.skeleton().parents);
            let mut rows: Vec<FilmRow> = fi
                .div
                .iter()
                .take(4)
                .enumerate()
                .map(|(k, v)| FilmRow {
                    label: format!("ROLLOUT {}", k + 1),
                    skeleton: &sk,
                    views: vec![View::Front],
                    frames: frames(v),
                })
                .collect();
            if let Some(v) = fi.div.first() {
                rows.push(FilmRow {
                    label: "ROLLOUT 1".into(),
                    skeleton: &sk,
                    views: vec![View::Side],
                    frames: frames(v),
                });
            }
            let labels: Vec<String> = at
                .iter()
                .map(|&k| format!("T={:.0}S", (k + 1) as f64 / rate))
                .collect();
            let c = filmstrip(
                &rows,
                &labels,
                &format!("ROLLOUTS FROM {}", st.name),
                130,
                2.4,
            );
            save(&c, dir, &format!("filmstrip_{s}.png"), &mut out)?;
        }
    }
    // Fig. 8-style latent scatter.
    if lat.len() >= 2 {
        for (z, name) in [(true, "z"), (false, "s")] {
            let pca = latent_pca(lat, z);
            let mut ch = Chart {
                title: format!(
                    "PCA OF {} FROM {} ({} ROLLOUTS)",
                    name.to_uppercase(),
                    starts[0].name,
                    lat.len()
                ),
                x_label: "PC 1".into(),
                y_label: "PC 2".into(),
                equal_aspect: true,
                ..Default::default()
            };
            for (slot, &t) in LATENT_TICKS.iter().enumerate() {
                let pts = lat
                    .iter()
                    .map(|l| {
                        let v = if z { &l[slot].0 } else { &l[slot].1 };
                        let x: Vec<f64> = v.iter().map(|&a| a as f64).collect();
                        let mut p = [0.0f64; 2];
                        pca.project(&x, &mut p);
                        (p[0], p[1])
                    })
                    .collect();
                ch.series.push(Series {
                    label: format!("T = {t}"),
                    color: palette(slot),
                    points: pts,
                    mark: Mark::Dots,
                });
            }
            save(
                &ch.render(560, 560),
                dir,
                &format!("latent_{name}.png"),
                &mut out,
            )?;
        }
    }
    Ok(out)
}
