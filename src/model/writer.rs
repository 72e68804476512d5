//! Writing model files (used by the trainer and by test fixtures).
#![cfg_attr(not(feature = "write"), allow(dead_code))]

use super::{BLOB_ALIGN, FORMAT_VERSION, HEADER_LEN, MAGIC, Manifest, TensorEntry, checksum};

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
    tensors: Vec<(TensorEntry, Vec<f32>)>,
    len: usize,
}

impl ModelWriter {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a tensor. Each tensor starts on a 64-byte boundary of the blob. Panics if the value
    /// count does not match the shape (a programming error of the writer's caller).
    pub fn add(&mut self, name: &str, shape: &[usize], values: Vec<f32>) -> &mut Self {
        let n: usize = shape.iter().product();
        assert_eq!(
            n,
            values.len(),
            "tensor {name}: shape {shape:?} vs {} values",
            values.len()
        );
        let offset = self.len.div_ceil(16) * 16;
        self.len = offset + n;
        self.tensors.push((
            TensorEntry {
                name: name.to_string(),
                shape: shape.to_vec(),
                offset,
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
        let text = ron::ser::to_string_pretty(&m, ron::ser::PrettyConfig::default())
            .expect("manifest serialises");
        let blob_offset = (HEADER_LEN + text.len()).div_ceil(BLOB_ALIGN) * BLOB_ALIGN;
        let blob_len = self.len * 4;
        let mut out = Vec::with_capacity(blob_offset + blob_len + 8);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&(text.len() as u64).to_le_bytes());
        out.extend_from_slice(&(blob_offset as u64).to_le_bytes());
        out.extend_from_slice(&(blob_len as u64).to_le_bytes());
        out.extend_from_slice(text.as_bytes());
        out.resize(blob_offset, 0);
        for (e, v) in &self.tensors {
            out.resize(blob_offset + e.offset * 4, 0);
            for x in v {
                out.extend_from_slice(&x.to_le_bytes());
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
