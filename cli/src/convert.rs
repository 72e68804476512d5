//! `dfn convert`: rewrite a model file with its weight matrices stored in another precision
//! (bf16 halves the weight bytes a tick streams, int8 quarters them; `docs/model-format.md`,
//! `docs/performance.md`).

use clap::{Args, ValueEnum};
use dfn::model::{Dtype, ModelFile};
use std::path::PathBuf;

/// `dfn convert` arguments.
#[derive(Args)]
pub struct ConvertArgs {
    /// Model file to read (.dfn). Default: the model built into this binary.
    pub model: Option<PathBuf>,
    /// How to store the weight matrices: bf16 (each weight rounded to the nearest bf16), int8
    /// (one scale per row, max |w| / 127, each weight rounded to the nearest step) or f32
    /// (bf16 weights widened exactly, int8 ones as scale times value). Biases, normalisation
    /// and seed states stay f32.
    #[arg(long, value_enum)]
    pub precision: Precision,
    /// Output file (.dfn); must differ from the input.
    #[arg(long)]
    pub out: PathBuf,
}

/// The weight precisions `dfn convert` writes.
#[derive(Clone, Copy, ValueEnum)]
pub enum Precision {
    /// 2 bytes a weight.
    Bf16,
    /// 1 byte a weight, plus 4 bytes a row.
    Int8,
    /// 4 bytes a weight.
    F32,
}

/// Run `dfn convert`: load and validate the input, convert, check the result loads, write.
pub fn run(a: ConvertArgs) -> Result<(), String> {
    if a.model.as_deref() == Some(a.out.as_path()) {
        return Err(format!(
            "--out {} is the input file: write the converted model elsewhere",
            a.out.display()
        ));
    }
    let (model, name) = crate::bundled::load(a.model.as_deref())?;
    let file: &ModelFile = model.file();
    let dtype = match a.precision {
        Precision::Bf16 => Dtype::Bf16,
        Precision::Int8 => Dtype::I8,
        Precision::F32 => Dtype::F32,
    };
    let mut manifest = file.manifest.clone();
    let note = format!("weights converted to {} by dfn convert", dtype.name());
    manifest.provenance.notes = match manifest.provenance.notes.as_str() {
        "" => note,
        n => format!("{n}; {note}"),
    };
    let bytes = file
        .to_bytes_with_weights(&manifest, dtype)
        .map_err(|e| format!("{name}: {e}"))?;
    // The converted file must load (shapes, finiteness) before it is written.
    let converted =
        dfn::Model::from_bytes(&bytes).map_err(|e| format!("the converted model: {e}"))?;
    std::fs::write(&a.out, &bytes).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let (before, after) = (weight_bytes(file), weight_bytes(converted.file()));
    eprintln!(
        "wrote {} ({} B): weight matrices {} ({} -> {} B), from {name}",
        a.out.display(),
        bytes.len(),
        dtype.name(),
        before,
        after
    );
    Ok(())
}

/// Bytes the weight matrices of `file` occupy (what a tick streams).
pub fn weight_bytes(file: &ModelFile) -> usize {
    file.manifest
        .tensors
        .iter()
        .filter(|e| dfn::model::is_weight_matrix(e))
        .map(|e| match e.dtype {
            Dtype::F32 => 4 * e.numel(),
            Dtype::Bf16 => 2 * e.numel(),
            Dtype::I8 => e.numel() + 4 * dfn::model::rows(&e.shape),
        })
        .sum()
}
