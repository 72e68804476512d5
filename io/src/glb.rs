//! Writing GLB files: the error type, JSON helpers and the binary chunk with its buffer views
//! and accessors, shared by the animation exporter and the procedural rigs.

use dfn::retarget::BindError;
use gltf::json::Value;
use std::borrow::Cow;

/// Why an export failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExportError(pub String);

impl std::fmt::Display for ExportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot export glTF: {}", self.0)
    }
}

impl std::error::Error for ExportError {}

impl From<BindError> for ExportError {
    fn from(e: BindError) -> Self {
        ExportError(e.to_string())
    }
}

pub(crate) fn obj<const N: usize>(pairs: [(&str, Value); N]) -> Value {
    Value::Object(pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
}

pub(crate) fn num(x: f32) -> Value {
    Value::from(x as f64)
}

pub(crate) fn nums(v: &[f32]) -> Value {
    Value::Array(v.iter().map(|&x| num(x)).collect())
}

pub(crate) const FLOAT: u32 = 5126;
pub(crate) const UNSIGNED_SHORT: u32 = 5123;
pub(crate) const UNSIGNED_BYTE: u32 = 5121;
pub(crate) const ARRAY_BUFFER: u32 = 34962;
pub(crate) const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// Binary chunk and the buffer views / accessors that point into it.
pub(crate) struct Bin {
    pub(crate) data: Vec<u8>,
    pub(crate) views: Vec<Value>,
    pub(crate) accessors: Vec<Value>,
}

impl Bin {
    pub(crate) fn align(&mut self, to: usize) {
        while !self.data.len().is_multiple_of(to) {
            self.data.push(0);
        }
    }

    /// Append bytes as a new buffer view of buffer 0; returns the view index.
    pub(crate) fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        self.align(4);
        let mut v = obj([
            ("buffer", Value::from(0)),
            ("byteOffset", Value::from(self.data.len())),
            ("byteLength", Value::from(bytes.len())),
        ]);
        if let (Some(t), Value::Object(m)) = (target, &mut v) {
            m.insert("target".into(), Value::from(t));
        }
        self.data.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    /// An accessor over a whole view; `minmax` adds per-component bounds of f32 data.
    pub(crate) fn accessor(
        &mut self,
        view: usize,
        component: u32,
        count: usize,
        kind: &str,
        minmax: Option<&[f32]>,
    ) -> usize {
        let mut a = obj([
            ("bufferView", Value::from(view)),
            ("componentType", Value::from(component)),
            ("count", Value::from(count)),
            ("type", Value::from(kind)),
        ]);
        if let (Some(data), Value::Object(m)) = (minmax, &mut a) {
            let w = data.len() / count.max(1);
            let mut lo = vec![f32::INFINITY; w];
            let mut hi = vec![f32::NEG_INFINITY; w];
            for c in data.chunks_exact(w.max(1)) {
                for i in 0..w {
                    lo[i] = lo[i].min(c[i]);
                    hi[i] = hi[i].max(c[i]);
                }
            }
            m.insert("min".into(), nums(&lo));
            m.insert("max".into(), nums(&hi));
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    pub(crate) fn f32_accessor(
        &mut self,
        data: &[f32],
        kind: &str,
        minmax: bool,
        target: Option<u32>,
    ) -> usize {
        let w = match kind {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            _ => 16,
        };
        let view = self.view(bytemuck::cast_slice(data), target);
        let mm = minmax.then_some(data);
        self.accessor(view, FLOAT, data.len() / w, kind, mm)
    }
}

pub(crate) fn glb(json: &Value, bin: &[u8]) -> Result<Vec<u8>, ExportError> {
    let text =
        gltf::json::serialize::to_vec(json).map_err(|e| ExportError(format!("JSON: {e}")))?;
    let g = gltf::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: Cow::Owned(text),
        bin: (!bin.is_empty()).then_some(Cow::Borrowed(bin)),
    };
    g.to_vec().map_err(|e| ExportError(format!("GLB: {e}")))
}

pub(crate) fn array_mut<'a>(
    root: &'a mut Value,
    key: &str,
) -> Result<&'a mut Vec<Value>, ExportError> {
    let Value::Object(m) = root else {
        return Err(ExportError("the document is not a JSON object".into()));
    };
    let v = m
        .entry(key.to_string())
        .or_insert_with(|| Value::Array(Vec::new()));
    match v {
        Value::Array(a) => Ok(a),
        _ => Err(ExportError(format!("{key:?} is not an array"))),
    }
}
