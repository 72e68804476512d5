//! Reading a skin's inverse bind matrices from its glTF accessor, every offset and size checked.
//!
//! The gltf crate's reader trusts the accessor: a type other than `MAT4`, a count of zero, a
//! stride shorter than the element or a sparse block of zero entries trip its assertions or
//! overflow its arithmetic. A rig is untrusted input, so this module reads the accessor itself
//! and refuses, with the reason, anything the glTF 2.0 specification does not allow.

use super::BindError;
use gltf::accessor::{DataType, Dimensions, sparse::IndexType};

/// Bytes of one `MAT4` of `FLOAT`s.
const MAT4_BYTES: usize = 64;

/// The `expected` matrices of a `MAT4`/`FLOAT` accessor (column-major, as stored), its sparse
/// substitutions applied. `buffers` are the document's buffers in order.
pub(super) fn read_mat4s(
    accessor: &gltf::Accessor<'_>,
    expected: usize,
    buffers: &[Vec<u8>],
) -> Result<Vec<[f32; 16]>, BindError> {
    let err = |what: String| {
        BindError::Skin(format!(
            "inverse bind matrices (accessor {}): {what}",
            accessor.index()
        ))
    };
    if accessor.dimensions() != Dimensions::Mat4 || accessor.data_type() != DataType::F32 {
        return Err(err(format!(
            "{:?} of {:?}, where the glTF specification requires MAT4 of FLOAT",
            accessor.dimensions(),
            accessor.data_type()
        )));
    }
    if accessor.normalized() {
        return Err(err("FLOAT components marked normalized".into()));
    }
    let count = accessor.count();
    if count != expected || count == 0 {
        return Err(err(format!("{count} matrices for {expected} joints")));
    }
    let mut out = vec![[0.0f32; 16]; count];
    if let Some(view) = accessor.view() {
        let stride = view.stride().unwrap_or(MAT4_BYTES);
        if stride < MAT4_BYTES || stride % 4 != 0 {
            return Err(err(format!("byte stride {stride}")));
        }
        let bytes = view_bytes(&view, buffers).map_err(&err)?;
        let end = (count - 1)
            .checked_mul(stride)
            .and_then(|s| s.checked_add(accessor.offset()))
            .and_then(|s| s.checked_add(MAT4_BYTES));
        match end {
            Some(end) if end <= bytes.len() => {}
            _ => {
                return Err(err(format!(
                    "{count} matrices at offset {} with stride {stride} exceed its buffer \
                     view's {} bytes",
                    accessor.offset(),
                    bytes.len()
                )));
            }
        }
        for (i, m) in out.iter_mut().enumerate() {
            *m = mat4_at(bytes, accessor.offset() + i * stride);
        }
    }
    // Without a buffer view the base values are zeros (glTF 2.0, 3.6.2.3); sparse entries
    // replace some of them.
    if let Some(sparse) = accessor.sparse() {
        let n = sparse.count();
        if n == 0 || n > count {
            return Err(err(format!("{n} sparse entries for {count} matrices")));
        }
        let indices = sparse.indices();
        let index_bytes = match indices.index_type() {
            IndexType::U8 => 1,
            IndexType::U16 => 2,
            IndexType::U32 => 4,
        };
        let ib = view_bytes(&indices.view(), buffers).map_err(&err)?;
        let ib = slice(ib, indices.offset(), n, index_bytes)
            .ok_or_else(|| err(format!("{n} sparse indices exceed their buffer view")))?;
        let values = sparse.values();
        let vb = view_bytes(&values.view(), buffers).map_err(&err)?;
        let vb = slice(vb, values.offset(), n, MAT4_BYTES)
            .ok_or_else(|| err(format!("{n} sparse values exceed their buffer view")))?;
        let mut previous = None;
        for k in 0..n {
            let b = &ib[k * index_bytes..(k + 1) * index_bytes];
            let i = b.iter().rev().fold(0usize, |a, &x| (a << 8) | x as usize);
            // The specification requires strictly increasing indices.
            if i >= count || previous.is_some_and(|p| i <= p) {
                return Err(err(format!(
                    "sparse index {i} (entry {k}) out of order or beyond {count}"
                )));
            }
            previous = Some(i);
            out[i] = mat4_at(vb, k * MAT4_BYTES);
        }
    }
    Ok(out)
}

/// The bytes of a buffer view, checked against its buffer.
fn view_bytes<'b>(
    view: &gltf::buffer::View<'_>,
    buffers: &'b [Vec<u8>],
) -> Result<&'b [u8], String> {
    let buffer = buffers
        .get(view.buffer().index())
        .ok_or_else(|| format!("buffer view {} has no buffer", view.index()))?;
    view.offset()
        .checked_add(view.length())
        .and_then(|end| buffer.get(view.offset()..end))
        .ok_or_else(|| {
            format!(
                "buffer view {} ({} bytes at offset {}) exceeds its buffer's {} bytes",
                view.index(),
                view.length(),
                view.offset(),
                buffer.len()
            )
        })
}

/// `n` tightly packed elements of `size` bytes at `offset` of `bytes`, if they fit.
fn slice(bytes: &[u8], offset: usize, n: usize, size: usize) -> Option<&[u8]> {
    let end = n.checked_mul(size)?.checked_add(offset)?;
    bytes.get(offset..end)
}

/// The little-endian matrix at `at` (the caller has checked that its 64 bytes exist).
fn mat4_at(bytes: &[u8], at: usize) -> [f32; 16] {
    let mut m = [0.0f32; 16];
    for (k, v) in m.iter_mut().enumerate() {
        let b = &bytes[at + 4 * k..at + 4 * k + 4];
        *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    }
    m
}
