//! What int8 weights would do to the motion, before any int8 kernel exists: every weight matrix
//! of a model file quantised to int8 with one scale per row (symmetric, `scale = max |w| / 127`,
//! `q = round(w / scale)`), then stored back as the f32 values `q * scale`: the weights an int8
//! file would stand for (a kernel applying the scale after the dot rounds a little
//! differently). `dfn eval` of the result against the f32 file tells whether int8 storage
//! keeps the quality (docs/performance.md, "Smaller weights").
//!
//! `cargo run --release -p dfn-train --example int8_sim -- MODEL.dfn OUT.dfn`

use dfn::model::{ModelFile, ModelWriter, is_weight_matrix};
use std::path::PathBuf;

/// Row-wise symmetric int8 quantisation of a `[rows][cols]` matrix, dequantised.
fn quantise_rows(values: &[f32], cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(values.len());
    for row in values.chunks(cols.max(1)) {
        let max = row.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        if max == 0.0 {
            out.extend_from_slice(row);
            continue;
        }
        let scale = max / 127.0;
        out.extend(
            row.iter()
                .map(|&w| (w / scale).round().clamp(-127.0, 127.0) * scale),
        );
    }
    out
}

fn main() -> Result<(), String> {
    let usage = "usage: int8_sim MODEL.dfn OUT.dfn";
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, out] = args.as_slice() else {
        return Err(usage.into());
    };
    let (input, out) = (PathBuf::from(input), PathBuf::from(out));
    let f = ModelFile::load(&input).map_err(|e| format!("{}: {e}", input.display()))?;
    let mut w = ModelWriter::new();
    let (mut n, mut err2, mut sum2) = (0usize, 0.0f64, 0.0f64);
    for e in &f.manifest.tensors {
        let values = f
            .values(&e.name)
            .ok_or_else(|| format!("{}: tensor {} unreadable", input.display(), e.name))?;
        if is_weight_matrix(e) {
            let q = quantise_rows(&values, e.shape[1]);
            for (a, b) in values.iter().zip(&q) {
                err2 += ((a - b) as f64).powi(2);
                sum2 += (*a as f64).powi(2);
            }
            n += values.len();
            w.add(&e.name, &e.shape, q);
        } else {
            w.add(&e.name, &e.shape, values);
        }
    }
    let mut man = f.manifest.clone();
    man.provenance.notes.push_str(
        "; weight matrices rounded to int8 with per-row scales (stored as f32) by \
         `cargo run --release -p dfn-train --example int8_sim`",
    );
    let bytes = w.to_bytes(&man);
    dfn::Model::from_bytes(&bytes).map_err(|e| format!("the quantised model: {e}"))?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!(
        "wrote {}: {n} weights quantised, relative RMS error {:.2e}",
        out.display(),
        (err2 / sum2.max(f64::MIN_POSITIVE)).sqrt()
    );
    Ok(())
}
