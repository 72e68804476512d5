//! The frozen model file (`.dfn`): versioned binary container, validation, loading and writing.
//!
//! Layout (all integers little-endian; see `docs/model-format.md`):
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | magic `DFNMODEL` |
//! | 8 | 4 | format version (`u32`, currently [`FORMAT_VERSION`]) |
//! | 12 | 4 | reserved, zero |
//! | 16 | 8 | manifest length in bytes (`u64`) |
//! | 24 | 8 | blob offset (`u64`, multiple of 64) |
//! | 32 | 8 | blob length in bytes (`u64`, multiple of 4) |
//! | 40 | manifest length | RON [`Manifest`] (UTF-8) |
//! | ... | | zero padding up to the blob offset |
//! | blob offset | blob length | tensor data: little-endian f32 (bf16 for some weights) |
//! | end - 8 | 8 | FNV-1a 64 checksum of every preceding byte |
//!
//! This module is a container: it checks the header, checksum, manifest syntax, tensor table
//! and finiteness. The DFN architecture check (which tensors, which shapes) lives in
//! the runtime's `generator` module, which builds the user-facing [`crate::Model`] on top of a
//! [`ModelFile`].

mod error;
mod manifest;
mod writer;

pub use error::ModelError;
pub use manifest::{
    ControlSpec, Dims, Dtype, FacingJoints, FootContact, FootContacts, MAX_FEET, Manifest,
    Provenance, Sampling, SeedStateEntry, StyleInfo, TensorEntry, rows,
};
#[cfg(feature = "write")]
pub use writer::ModelWriter;
#[cfg(not(feature = "write"))]
use writer::ModelWriter;

/// First 8 bytes of every model file.
pub const MAGIC: [u8; 8] = *b"DFNMODEL";
/// The newest format version this runtime reads and writes. Version 2 adds bf16 weight
/// matrices ([`Dtype::Bf16`]), version 3 int8 ones with per-row scales ([`Dtype::I8`]); the
/// writer writes the oldest version that holds the file's tensors (1 when every tensor is
/// f32), so such files stay readable by older runtimes.
pub const FORMAT_VERSION: u32 = 3;
/// The oldest format version this runtime reads.
pub const MIN_FORMAT_VERSION: u32 = 1;
/// Size of the fixed header.
pub const HEADER_LEN: usize = 40;
/// Alignment of the blob in the file, in bytes.
pub const BLOB_ALIGN: usize = 64;
/// Largest manifest accepted (bytes); a sanity cap against hostile headers.
pub const MAX_MANIFEST_LEN: u64 = 64 << 20;
/// Largest tensor blob accepted (bytes).
pub const MAX_BLOB_LEN: u64 = 1 << 31;
/// Most bits in which the magic of a file whose checksum does not match may differ from
/// [`MAGIC`] for the file to be reported as a damaged model file
/// ([`ModelError::ChecksumMismatch`]) rather than as another kind of file
/// ([`ModelError::BadMagic`]).
pub const MAGIC_DAMAGE_BITS: u32 = 4;

/// FNV-1a 64-bit hash: the file checksum. Any single changed byte changes it.
pub fn checksum(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The f32 value of a bf16 `bits` (exact: the bits become the upper half).
#[inline(always)]
pub fn bf16_to_f32(bits: u16) -> f32 {
    f32::from_bits((bits as u32) << 16)
}

/// The bf16 nearest to `x` (ties to even), as bits. Values beyond bf16's range round to
/// infinity; a NaN stays a NaN.
pub fn f32_to_bf16(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        return ((b >> 16) | 0x40) as u16;
    }
    let round = 0x7fff + ((b >> 16) & 1);
    (b.wrapping_add(round) >> 16) as u16
}

/// Symmetric int8 quantisation of a row-major matrix of rows of `cols` values, one scale a
/// row: `scale = max |w| / 127` and `q = round(w / scale)` (ties away from zero; 0 for an
/// all-zero row, whose scale is 0). Returns the scales and the values ([`Dtype::I8`]).
/// Finite input gives finite, non-negative scales.
pub fn quantise_i8(values: &[f32], cols: usize) -> (Vec<f32>, Vec<i8>) {
    let mut scales = Vec::with_capacity(values.len() / cols.max(1));
    let mut q = Vec::with_capacity(values.len());
    for row in values.chunks(cols.max(1)) {
        let max = row.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        let scale = max / 127.0;
        scales.push(scale);
        q.extend(row.iter().map(|&w| match scale > 0.0 {
            true => (w / scale).round().clamp(-127.0, 127.0) as i8,
            false => 0,
        }));
    }
    (scales, q)
}

/// Whether `e` is a weight matrix by the format's naming (`NET.L.weight`, `NET.weight_ih`,
/// `NET.weight_hh`, two dimensions): the tensors that may be stored as bf16 or int8.
pub fn is_weight_matrix(e: &TensorEntry) -> bool {
    e.shape.len() == 2
        && [".weight", ".weight_ih", ".weight_hh"]
            .iter()
            .any(|s| e.name.ends_with(s))
}

/// A parsed and container-validated model file: manifest plus tensor values.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    /// The manifest.
    pub manifest: Manifest,
    /// All tensor values (the blob), in file order.
    pub data: Vec<f32>,
}

fn read_u32(b: &[u8], at: usize) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(a)
}

fn read_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

impl ModelFile {
    /// Read and validate a model file from disk.
    pub fn load(path: &std::path::Path) -> Result<ModelFile, ModelError> {
        let bytes =
            std::fs::read(path).map_err(|e| ModelError::Io(format!("{}: {e}", path.display())))?;
        Self::from_bytes(&bytes)
    }

    /// Parse and validate a model file held in memory. Never panics.
    ///
    /// The checksum is verified before any header field after the magic is interpreted, so a
    /// damaged file reads as damaged (never as, say, a file of another format version):
    ///
    /// - shorter than the fixed header and checksum: [`ModelError::Truncated`];
    /// - a magic other than `DFNMODEL`: [`ModelError::BadMagic`], unless the checksum does
    ///   not match and the magic is at most [`MAGIC_DAMAGE_BITS`] bits off `DFNMODEL` (a
    ///   damaged model file rather than another kind of file);
    /// - checksum mismatch: [`ModelError::Truncated`] when the file is shorter than its header
    ///   says (a cut download, or damaged size fields), [`ModelError::Layout`] when it is an
    ///   intact file followed by extra bytes, otherwise [`ModelError::ChecksumMismatch`];
    /// - intact (checksum matches): [`ModelError::UnsupportedVersion`] for another format
    ///   version, then the layout, manifest and tensor table checks.
    ///
    /// Every format version keeps the magic, the version field and the trailing checksum where
    /// version 1 has them (`docs/model-format.md`), so a newer file is told apart from a damaged
    /// one.
    pub fn from_bytes(bytes: &[u8]) -> Result<ModelFile, ModelError> {
        let got = bytes.len() as u64;
        let min = (HEADER_LEN + 8) as u64;
        let magic_bits =
            |b: &[u8]| -> u32 { b.iter().zip(MAGIC).map(|(x, m)| (x ^ m).count_ones()).sum() };
        if bytes.len() >= 8 && bytes[..8] != MAGIC && bytes.len() < HEADER_LEN + 8 {
            return Err(ModelError::BadMagic);
        }
        if bytes.len() < HEADER_LEN + 8 {
            return Err(ModelError::Truncated { needed: min, got });
        }
        let stored = read_u64(bytes, bytes.len() - 8);
        let computed = checksum(&bytes[..bytes.len() - 8]);
        let intact = stored == computed;
        if bytes[..8] != MAGIC && (intact || magic_bits(&bytes[..8]) > MAGIC_DAMAGE_BITS) {
            return Err(ModelError::BadMagic);
        }
        let manifest_len = read_u64(bytes, 16);
        let blob_offset = read_u64(bytes, 24);
        let blob_len = read_u64(bytes, 32);
        if !intact {
            let needed = blob_offset
                .checked_add(blob_len)
                .and_then(|n| n.checked_add(8));
            return Err(match needed {
                Some(needed) if needed > got => ModelError::Truncated { needed, got },
                // An intact file with bytes appended after its checksum.
                Some(needed)
                    if needed < got
                        && needed >= min
                        && read_u64(bytes, needed as usize - 8)
                            == checksum(&bytes[..needed as usize - 8]) =>
                {
                    ModelError::Layout(format!(
                        "{} trailing bytes after the checksum",
                        got - needed
                    ))
                }
                _ => ModelError::ChecksumMismatch { stored, computed },
            });
        }
        let version = read_u32(bytes, 8);
        if !(MIN_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(ModelError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        if read_u32(bytes, 12) != 0 {
            return Err(ModelError::Layout(
                "reserved header field is not zero".into(),
            ));
        }
        if manifest_len > MAX_MANIFEST_LEN || blob_len > MAX_BLOB_LEN {
            return Err(ModelError::Layout(format!(
                "manifest ({manifest_len} B) or blob ({blob_len} B) larger than the limits"
            )));
        }
        if !blob_offset.is_multiple_of(BLOB_ALIGN as u64) || !blob_len.is_multiple_of(4) {
            return Err(ModelError::Layout(format!(
                "blob offset {blob_offset} is not 64-byte aligned or blob length {blob_len} is not a multiple of 4"
            )));
        }
        if blob_offset < HEADER_LEN as u64 + manifest_len {
            return Err(ModelError::Layout(format!(
                "blob offset {blob_offset} overlaps the manifest (ends at {})",
                HEADER_LEN as u64 + manifest_len
            )));
        }
        let needed = blob_offset + blob_len + 8;
        if got != needed {
            return Err(ModelError::Layout(format!(
                "the header gives a file of {needed} bytes, the file has {got}"
            )));
        }
        let m_end = HEADER_LEN + manifest_len as usize;
        let text = std::str::from_utf8(&bytes[HEADER_LEN..m_end])
            .map_err(|e| ModelError::Manifest(format!("not UTF-8: {e}")))?;
        let manifest: Manifest =
            ron::from_str(text).map_err(|e| ModelError::Manifest(e.to_string()))?;
        if let Some(t) = manifest
            .tensors
            .iter()
            .find(|t| t.dtype.min_version() > version)
        {
            return Err(ModelError::Layout(format!(
                "tensor {:?} is {} in a format version {version} file ({} needs version {})",
                t.name,
                t.dtype.name(),
                t.dtype.name(),
                t.dtype.min_version()
            )));
        }
        let blob = &bytes[blob_offset as usize..(blob_offset + blob_len) as usize];
        // The blob is little-endian f32; on little-endian hosts bytemuck copies it as is (into an
        // aligned Vec, since the input slice need not be 4-byte aligned).
        #[cfg(target_endian = "little")]
        let data: Vec<f32> = bytemuck::pod_collect_to_vec(blob);
        #[cfg(not(target_endian = "little"))]
        let data: Vec<f32> = blob
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        #[allow(unused_mut)]
        let mut file = ModelFile { manifest, data };
        file.validate_tensor_table()?;
        // A bf16 tensor's words are read as pairs of u16 in memory order (`bf16_bits`), an
        // int8 tensor's values as bytes (`i8_rows`): on a big-endian host, swap the halves or
        // the bytes of each such word so that the first value comes first.
        #[cfg(not(target_endian = "little"))]
        for e in &file.manifest.tensors {
            match e.dtype {
                Dtype::F32 => {}
                Dtype::Bf16 => {
                    for w in &mut file.data[e.offset..e.offset + e.words()] {
                        *w = f32::from_bits(w.to_bits().rotate_left(16));
                    }
                }
                Dtype::I8 => {
                    let start = e.offset + manifest::rows(&e.shape);
                    for w in &mut file.data[start..e.offset + e.words()] {
                        *w = f32::from_bits(w.to_bits().swap_bytes());
                    }
                }
            }
        }
        Ok(file)
    }

    fn validate_tensor_table(&self) -> Result<(), ModelError> {
        let total = self.data.len();
        let mut spans: Vec<(usize, usize, &str)> = Vec::with_capacity(self.manifest.tensors.len());
        for (i, t) in self.manifest.tensors.iter().enumerate() {
            if t.name.is_empty() || self.manifest.tensors[..i].iter().any(|o| o.name == t.name) {
                return Err(ModelError::Layout(format!(
                    "tensor name {:?} is empty or used twice",
                    t.name
                )));
            }
            let numel = t
                .shape
                .iter()
                .try_fold(1usize, |a, &d| a.checked_mul(d))
                .ok_or_else(|| {
                    ModelError::Layout(format!("tensor {:?} shape overflows", t.name))
                })?;
            let end = t
                .offset
                .checked_add(t.dtype.words(&t.shape))
                .filter(|&e| e <= total)
                .ok_or_else(|| {
                    ModelError::Layout(format!(
                        "tensor {:?} (offset {}, {} {} values) runs past the blob ({} words)",
                        t.name,
                        t.offset,
                        numel,
                        t.dtype.name(),
                        total
                    ))
                })?;
            spans.push((t.offset, end, &t.name));
        }
        spans.sort_unstable();
        for w in spans.windows(2) {
            if w[1].0 < w[0].1 {
                return Err(ModelError::Layout(format!(
                    "tensors {:?} and {:?} overlap",
                    w[0].2, w[1].2
                )));
            }
        }
        for t in &self.manifest.tensors {
            let words = &self.data[t.offset..t.offset + t.words()];
            let bad = match t.dtype {
                Dtype::F32 => words.iter().position(|v| !v.is_finite()),
                // Each word holds two values, the first in the low half (little-endian file
                // order; the halves are swapped for big-endian hosts after this check).
                Dtype::Bf16 => (0..t.numel()).position(|i| {
                    let half = (words[i / 2].to_bits() >> (16 * (i % 2))) as u16;
                    !bf16_to_f32(half).is_finite()
                }),
                // Every byte is a valid value; the scales must be finite and not negative.
                Dtype::I8 => words[..manifest::rows(&t.shape)]
                    .iter()
                    .position(|s| !(s.is_finite() && *s >= 0.0)),
            };
            if let Some(i) = bad {
                return Err(ModelError::NonFinite {
                    tensor: t.name.clone(),
                    index: i,
                });
            }
        }
        Ok(())
    }

    /// The table entry of tensor `name`.
    pub fn entry(&self, name: &str) -> Option<&TensorEntry> {
        self.manifest.tensors.iter().find(|t| t.name == name)
    }

    /// The values of tensor `name` if it is stored as f32 (validated to lie inside the blob);
    /// `None` for a missing or bf16 tensor (see [`values`](Self::values)).
    pub fn tensor(&self, name: &str) -> Option<&[f32]> {
        let e = self.entry(name).filter(|e| e.dtype == Dtype::F32)?;
        self.data.get(e.offset..e.offset + e.numel())
    }

    /// The bf16 values of tensor `name` if it is stored as bf16.
    pub fn bf16_bits(&self, name: &str) -> Option<&[u16]> {
        let e = self.entry(name).filter(|e| e.dtype == Dtype::Bf16)?;
        let words = self.data.get(e.offset..e.offset + e.words())?;
        bytemuck::cast_slice::<f32, u16>(words).get(..e.numel())
    }

    /// The per-row scales and the values of tensor `name` if it is stored as int8
    /// ([`Dtype::I8`]).
    pub fn i8_rows(&self, name: &str) -> Option<(&[f32], &[i8])> {
        let e = self.entry(name).filter(|e| e.dtype == Dtype::I8)?;
        let words = self.data.get(e.offset..e.offset + e.words())?;
        let (scales, q) = words.split_at_checked(manifest::rows(&e.shape))?;
        Some((scales, bytemuck::cast_slice::<f32, i8>(q).get(..e.numel())?))
    }

    /// The values of tensor `name` as f32 whatever its storage (bf16 widened exactly, int8 as
    /// `scale * q` rounded to f32); an allocation, for tools.
    pub fn values(&self, name: &str) -> Option<Vec<f32>> {
        let e = self.entry(name)?;
        match e.dtype {
            Dtype::F32 => self.tensor(name).map(<[f32]>::to_vec),
            Dtype::Bf16 => Some(
                self.bf16_bits(name)?
                    .iter()
                    .map(|&b| bf16_to_f32(b))
                    .collect(),
            ),
            Dtype::I8 => {
                let (scales, q) = self.i8_rows(name)?;
                let cols = e.shape.last().copied().unwrap_or(1).max(1);
                Some(
                    q.chunks(cols)
                        .zip(scales)
                        .flat_map(|(row, &s)| row.iter().map(move |&v| s * v as f32))
                        .collect(),
                )
            }
        }
    }

    /// Add tensor `e` of this file to `w` as it is stored (f32 or bf16).
    fn add_stored(&self, w: &mut ModelWriter, e: &TensorEntry) {
        match e.dtype {
            Dtype::F32 => w.add(
                &e.name,
                &e.shape,
                self.data[e.offset..][..e.numel()].to_vec(),
            ),
            Dtype::Bf16 => w.add_bf16_bits(
                &e.name,
                &e.shape,
                self.bf16_bits(&e.name).unwrap_or_default().to_vec(),
            ),
            Dtype::I8 => {
                let (s, q) = self.i8_rows(&e.name).unwrap_or_default();
                w.add_i8(&e.name, &e.shape, s.to_vec(), q.to_vec())
            }
        };
    }

    /// This file's tensors serialised with another manifest (its tensor table is rebuilt):
    /// how a tool edits metadata such as [`Manifest::sampling`] without touching a weight.
    pub fn to_bytes_with(&self, manifest: &Manifest) -> Vec<u8> {
        let mut w = ModelWriter::new();
        for e in &self.manifest.tensors {
            self.add_stored(&mut w, e);
        }
        w.to_bytes(manifest)
    }

    /// This file with every weight matrix ([`is_weight_matrix`]) stored as `dtype` (bf16: each
    /// value rounded to the nearest bf16, ties to even; int8: [`quantise_i8`]; f32: widened
    /// exactly, int8 as `scale * q`) and everything else unchanged, serialised with `manifest`
    /// (its tensor table is rebuilt). Fails with [`ModelError::NonFinite`] if a weight rounds
    /// beyond bf16's range.
    pub fn to_bytes_with_weights(
        &self,
        manifest: &Manifest,
        dtype: Dtype,
    ) -> Result<Vec<u8>, ModelError> {
        let mut w = ModelWriter::new();
        for e in &self.manifest.tensors {
            // Other tensors, and weights already stored so, are copied as they are.
            if !is_weight_matrix(e) || e.dtype == dtype {
                self.add_stored(&mut w, e);
                continue;
            }
            let values = self.values(&e.name).unwrap_or_default();
            match dtype {
                Dtype::Bf16 => {
                    let bits: Vec<u16> = values.iter().map(|&x| f32_to_bf16(x)).collect();
                    if let Some(i) = bits.iter().position(|&b| !bf16_to_f32(b).is_finite()) {
                        return Err(ModelError::NonFinite {
                            tensor: e.name.clone(),
                            index: i,
                        });
                    }
                    w.add_bf16_bits(&e.name, &e.shape, bits)
                }
                Dtype::I8 => {
                    let (scales, q) = quantise_i8(&values, e.shape[1]);
                    w.add_i8(&e.name, &e.shape, scales, q)
                }
                Dtype::F32 => w.add(&e.name, &e.shape, values),
            };
        }
        Ok(w.to_bytes(manifest))
    }

    /// The storage of the file's weight matrices: `Some` when they all share one, `None` for
    /// a mix (or a file without any).
    pub fn weight_dtype(&self) -> Option<Dtype> {
        let mut it = self.manifest.tensors.iter().filter(|e| is_weight_matrix(e));
        let first = it.next()?.dtype;
        it.all(|e| e.dtype == first).then_some(first)
    }

    /// Total number of parameters (floats) in the tensor table.
    pub fn parameter_count(&self) -> usize {
        self.manifest
            .tensors
            .iter()
            .map(|t| t.shape.iter().product::<usize>())
            .sum()
    }
}
