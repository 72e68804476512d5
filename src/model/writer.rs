//! Writing model files (used by the trainer and by test fixtures).
#![cfg_attr(not(feature = "write"), allow(dead_code))]

use super::manifest::rows;
use super::{
    BLOB_ALIGN, Dtype, HEADER_LEN, MAGIC, MIN_FORMAT_VERSION, Manifest, TensorEntry, checksum,
    f32_to_bf16,
};

/// Collects tensors and writes a complete model file.
///
/// ```
/// # use dfn::model::ModelWriter;
/// let mut w = ModelWriter::new();
/// w.add("norm.mean", &[3], vec![0.0, 1.0, 2.0]);
/// assert_eq!(w.tensors().len(), 1);
/// ```
#[derive(Clone, Debug, Default)]
pub struct ModelWriter {
    tensors: Vec<(TensorEntry, Values)>,
    /// Blob length so far, in 4-byte words.
    len: usize,
}

/// A tensor's values as they will be stored.
#[derive(Clone, Debug)]
enum Values {
    F32(Vec<f32>),
    Bf16(Vec<u16>),
    /// Per-row scales, then the values.
    I8(Vec<f32>, Vec<i8>),
}

impl ModelWriter {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a tensor. Each tensor starts on a 64-byte boundary of the blob. Panics if the value
    /// count does not match the shape (a programming error of the writer's caller).
    pub fn add(&mut self, name: &str, shape: &[usize], values: Vec<f32>) -> &mut Self {
        self.push(name, shape, values.len(), Values::F32(values))
    }

    /// Add a tensor stored as bf16, each value rounded to the nearest bf16 (ties to even);
    /// the file becomes format version 2. Panics like [`add`](Self::add).
    pub fn add_bf16(&mut self, name: &str, shape: &[usize], values: &[f32]) -> &mut Self {
        let bits = values.iter().map(|&x| f32_to_bf16(x)).collect();
        self.add_bf16_bits(name, shape, bits)
    }

    /// Add a tensor of bf16 values given as bits. Panics like [`add`](Self::add).
    pub fn add_bf16_bits(&mut self, name: &str, shape: &[usize], bits: Vec<u16>) -> &mut Self {
        self.push(name, shape, bits.len(), Values::Bf16(bits))
    }

    /// Add a tensor stored as int8 with one scale per row ([`Dtype::I8`]): `scales` has one
    /// entry per row (every dimension of `shape` but the last), `values` one per element; the
    /// file becomes format version 3. Panics like [`add`](Self::add), and if the scale count
    /// does not match the rows.
    pub fn add_i8(
        &mut self,
        name: &str,
        shape: &[usize],
        scales: Vec<f32>,
        values: Vec<i8>,
    ) -> &mut Self {
        assert_eq!(
            scales.len(),
            rows(shape),
            "tensor {name}: shape {shape:?} vs {} scales",
            scales.len()
        );
        self.push(name, shape, values.len(), Values::I8(scales, values))
    }

    fn push(&mut self, name: &str, shape: &[usize], count: usize, values: Values) -> &mut Self {
        let n: usize = shape.iter().product();
        assert_eq!(n, count, "tensor {name}: shape {shape:?} vs {count} values");
        let dtype = match values {
            Values::F32(_) => Dtype::F32,
            Values::Bf16(_) => Dtype::Bf16,
            Values::I8(..) => Dtype::I8,
        };
        let offset = self.len.div_ceil(16) * 16;
        self.len = offset + dtype.words(shape);
        self.tensors.push((
            TensorEntry {
                name: name.to_string(),
                shape: shape.to_vec(),
                offset,
                dtype,
            },
            values,
        ));
        self
    }

    /// The tensors added so far.
    pub fn tensors(&self) -> Vec<&TensorEntry> {
        self.tensors.iter().map(|(e, _)| e).collect()
    }

    /// Serialise: the manifest's tensor table is replaced by the writer's.
    pub fn to_bytes(&self, manifest: &Manifest) -> Vec<u8> {
        let mut m = manifest.clone();
        m.tensors = self.tensors.iter().map(|(e, _)| e.clone()).collect();
        // "\n" on every platform (ron's default is "\r\n" on Windows): the same model gives
        // the same bytes, hence the same fingerprint, everywhere.
        let pretty = ron::ser::PrettyConfig::default().new_line("\n");
        let text = ron::ser::to_string_pretty(&m, pretty).expect("manifest serialises");
        let blob_offset = (HEADER_LEN + text.len()).div_ceil(BLOB_ALIGN) * BLOB_ALIGN;
        let blob_len = self.len * 4;
        let mut out = Vec::with_capacity(blob_offset + blob_len + 8);
        out.extend_from_slice(&MAGIC);
        // The oldest version that holds every tensor (1 for f32, 2 with bf16, 3 with int8), so
        // files stay readable by the oldest runtimes that can read them.
        let version = self
            .tensors
            .iter()
            .map(|(e, _)| e.dtype.min_version())
            .fold(MIN_FORMAT_VERSION, u32::max);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&(text.len() as u64).to_le_bytes());
        out.extend_from_slice(&(blob_offset as u64).to_le_bytes());
        out.extend_from_slice(&(blob_len as u64).to_le_bytes());
        out.extend_from_slice(text.as_bytes());
        out.resize(blob_offset, 0);
        for (e, v) in &self.tensors {
            out.resize(blob_offset + e.offset * 4, 0);
            match v {
                Values::F32(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Values::Bf16(v) => v
                    .iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
                Values::I8(s, v) => {
                    s.iter()
                        .for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
                    v.iter()
                        .for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
                }
            }
        }
        out.resize(blob_offset + blob_len, 0);
        let c = checksum(&out);
        out.extend_from_slice(&c.to_le_bytes());
        out
    }

    /// Serialise and write to `path`.
    pub fn write(&self, manifest: &Manifest, path: &std::path::Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_bytes(manifest))
    }
}
