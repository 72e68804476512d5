//! The C ABI (`include/dfn.h`) driven by a program read from the input: each op byte picks a
//! `dfn_*` function, the following bytes its arguments (handles from a few slots, NULL
//! pointers, misaligned pointers, short, zero or oversized buffers, NaN and infinite floats,
//! out-of-range indices), in any order (tick before anything exists, restore another model's
//! snapshot, apply a rig with another rig's scratch, crowd calls with characters of other
//! models, duplicates or NULLs...).
//!
//! What it never does, because the C contract makes it undefined behaviour: use a freed
//! handle, free one twice, or tell a function a buffer is longer than it is (a buffer is a
//! `Vec` of the length told, or longer; "too small" means a shorter length than needed).
//! Handles are freed only when their slot is overwritten or cleared, and all at the end.
//!
//! Checked after every call: the status is a known one and not `DFN_ERR_PANIC` (a Rust panic
//! caught at the boundary is a bug), and outputs written on success are finite.
#![no_main]

mod common;

use dfn_ffi::*;
use libfuzzer_sys::fuzz_target;
use std::ffi::{CStr, c_char, c_void};
use std::ptr::{null, null_mut};
use std::sync::OnceLock;

/// Most ops one input runs (keeps a single input fast).
const MAX_OPS: usize = 48;
/// Most fresh loads of the bundled model (4 MB to validate) per input.
const MAX_FRESH_LOADS: u32 = 1;
/// Most model loads of any kind per input: parsing a model costs as much as hundreds of other
/// calls, and the `model_bytes` target fuzzes the parser itself; further load ops only read
/// their argument bytes.
const MAX_LOADS: u32 = 2;

fuzz_target!(|data: &[u8]| {
    let mut p = Program {
        inp: Input { data },
        s: Slots::default(),
    };
    for _ in 0..MAX_OPS {
        if p.inp.data.is_empty() {
            break;
        }
        p.step();
    }
    // `Slots::drop` frees every handle left.
});

// ---------------------------------------------------------------------------------------
// Files the program uses, read once per process.

struct Assets {
    /// The bundled model file.
    model_bytes: Vec<u8>,
    /// The bundled glTF mannequin.
    mannequin: Vec<u8>,
    /// A small controllable fixture model (the `model_bytes` seed).
    tiny: &'static [u8],
    /// The bundled model, loaded once through the C ABI and never freed: slots may borrow it.
    shared: SharedModel,
    /// The tiny model, likewise (most programs use it: its ticks cost microseconds).
    shared_tiny: SharedModel,
}

struct SharedModel(*mut dfn_model);

// SAFETY: a `dfn_model` may be used from any number of threads at once (dfn.h, "Thread
// safety"); this handle is never freed.
unsafe impl Send for SharedModel {}
// SAFETY: as above (every function taking a `const dfn_model*` only reads it).
unsafe impl Sync for SharedModel {}

fn assets() -> &'static Assets {
    static A: OnceLock<Assets> = OnceLock::new();
    A.get_or_init(|| {
        let model_bytes = std::fs::read(common::MODEL_PATH).expect("bundled model");
        let mannequin = std::fs::read(common::MANNEQUIN_PATH).expect("bundled mannequin");
        let tiny: &'static [u8] = include_bytes!("../seeds/model_bytes/tiny-control.dfn");
        let load = |bytes: &[u8]| {
            let mut m = null_mut();
            // SAFETY: `bytes` is valid for reads of its length; `m` for a write.
            let s = unsafe { dfn_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut m) };
            assert_eq!(s, dfn_status::DFN_OK, "the shared models load");
            SharedModel(m)
        };
        Assets {
            shared: load(&model_bytes),
            shared_tiny: load(tiny),
            model_bytes,
            mannequin,
            tiny,
        }
    })
}

// ---------------------------------------------------------------------------------------
// Reading arguments from the input. An exhausted input reads as zeros.

struct Input<'a> {
    data: &'a [u8],
}

impl<'a> Input<'a> {
    fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, rest) = self.data.split_at(n.min(self.data.len()));
        self.data = rest;
        head
    }

    fn byte(&mut self) -> u8 {
        self.take(1).first().copied().unwrap_or(0)
    }

    fn u32(&mut self) -> u32 {
        let mut b = [0; 4];
        let t = self.take(4);
        b[..t.len()].copy_from_slice(t);
        u32::from_le_bytes(b)
    }

    fn u64(&mut self) -> u64 {
        self.u32() as u64 | (self.u32() as u64) << 32
    }

    /// True for one byte value in `n`.
    fn one_in(&mut self, n: u8) -> bool {
        self.byte().is_multiple_of(n)
    }

    fn bool(&mut self) -> bool {
        self.byte() & 1 == 1
    }

    /// Mostly small values, sometimes NaN, infinities, extremes or raw bits.
    fn float(&mut self) -> f32 {
        match self.byte() {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => f32::NEG_INFINITY,
            3 => f32::MAX,
            4 => -f32::MIN_POSITIVE / 2.0, // a negative subnormal
            5 => f32::from_bits(self.u32()),
            b => (b as i8) as f32 / 16.0,
        }
    }

    fn double(&mut self) -> f64 {
        match self.byte() {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => f64::MAX,
            4 => -1.0,
            5 => 1e-300,
            b => (b % 64) as f64 / 60.0,
        }
    }

    /// An index: mostly small (valid or just out of range), sometimes huge.
    fn index(&mut self) -> usize {
        match self.byte() {
            0 => usize::MAX,
            1 => u32::MAX as usize + 1,
            b => (b % 40) as usize,
        }
    }

    /// A tick cap: the limits and just outside them, but never a large valid one (a test
    /// input must stay fast).
    fn max_ticks(&mut self) -> u32 {
        [0, 1, 2, 3, 5, 100_001, u32::MAX][self.byte() as usize % 7]
    }

    /// A C string argument (with its NUL), or `None` for NULL.
    fn c_string(&mut self) -> Option<Vec<u8>> {
        let s: Vec<u8> = match self.byte() % 10 {
            0 => return None,
            1 => b"walk".to_vec(),
            2 => b"idle".to_vec(),
            3 => Vec::new(),
            4 => b"\xff\xfe not utf-8".to_vec(),
            5 => b"Armature".to_vec(),
            6 => vec![b'a'; 700], // longer than any error message
            7 => b"Hips".to_vec(),
            _ => {
                let n = self.byte() as usize % 16;
                self.take(n).iter().copied().filter(|&b| b != 0).collect()
            }
        };
        Some(s.into_iter().chain([0]).collect())
    }
}

fn c_ptr(s: &Option<Vec<u8>>) -> *const c_char {
    s.as_ref().map_or(null(), |v| v.as_ptr().cast())
}

/// Where an output pointer points.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Place {
    /// NULL.
    Null,
    /// A buffer of ours, properly aligned.
    Valid,
    /// One byte into a buffer of ours large enough for the whole output (a misaligned
    /// pointer, which the library must refuse before writing).
    Misaligned,
}

fn place<T>(inp: &mut Input) -> Place {
    match inp.byte() % 16 {
        0 => Place::Null,
        1 if std::mem::align_of::<T>() > 1 => Place::Misaligned,
        _ => Place::Valid,
    }
}

/// An output argument for one value.
struct OutArg<T> {
    value: T,
    raw: [u64; 8],
    place: Place,
}

impl<T: Copy> OutArg<T> {
    fn new(inp: &mut Input, init: T) -> Self {
        const { assert!(std::mem::size_of::<T>() < std::mem::size_of::<[u64; 8]>()) };
        OutArg {
            value: init,
            raw: [0; 8],
            place: place::<T>(inp),
        }
    }

    fn ptr(&mut self) -> *mut T {
        match self.place {
            Place::Null => null_mut(),
            Place::Misaligned => self.raw.as_mut_ptr().cast::<u8>().wrapping_add(1).cast(),
            Place::Valid => &mut self.value,
        }
    }

    /// The value written, after a call that returned `ok`.
    fn get(&self, ok: bool, call: &str) -> Option<T> {
        if !ok {
            return None;
        }
        assert_eq!(
            self.place,
            Place::Valid,
            "{call} succeeded with this output"
        );
        Some(self.value)
    }
}

/// An output array: the pointer and the length told to the library, which is never more
/// than the buffer holds.
struct OutBuf<T> {
    vec: Vec<T>,
    raw: Vec<u64>,
    len: usize,
    place: Place,
}

impl<T: Copy> OutBuf<T> {
    /// A buffer for `needed` elements, often passed as something else: NULL (with a zero or
    /// non-zero length), one element short, empty, misaligned, exact or longer. `fill` is
    /// the initial value of every element.
    fn new(inp: &mut Input, needed: usize, fill: T) -> Self {
        let (place, vec_len, len) = match inp.byte() % 10 {
            0 => (Place::Null, 0, 0),
            1 => (Place::Null, 0, needed.max(1)),
            2 => (
                Place::Valid,
                needed.saturating_sub(1),
                needed.saturating_sub(1),
            ),
            3 => (Place::Valid, 0, 0),
            4 if std::mem::align_of::<T>() > 1 => (Place::Misaligned, 0, needed),
            5 => {
                let n = needed + inp.byte() as usize % 8;
                (Place::Valid, n, n)
            }
            _ => (Place::Valid, needed, needed),
        };
        let raw_words = match place {
            Place::Misaligned => (needed * std::mem::size_of::<T>()).div_ceil(8) + 1,
            _ => 0,
        };
        OutBuf {
            vec: vec![fill; vec_len],
            raw: vec![0; raw_words],
            len,
            place,
        }
    }

    fn ptr(&mut self) -> *mut T {
        match self.place {
            Place::Null => null_mut(),
            Place::Misaligned => self.raw.as_mut_ptr().cast::<u8>().wrapping_add(1).cast(),
            Place::Valid => self.vec.as_mut_ptr(),
        }
    }

    /// The elements, after a call that returned `ok`.
    fn get(&self, ok: bool, call: &str) -> Option<&[T]> {
        if !ok {
            return None;
        }
        assert_eq!(
            self.place,
            Place::Valid,
            "{call} succeeded with this buffer"
        );
        Some(&self.vec)
    }
}

// ---------------------------------------------------------------------------------------
// Status and output checks.

fn last_error() -> String {
    let mut buf = [0u8; DFN_ERROR_MESSAGE_MAX];
    let mut n = 0usize;
    // SAFETY: `buf` is valid for writes of its length; `n` for a write.
    unsafe { dfn_last_error_message(buf.as_mut_ptr().cast(), buf.len(), &mut n) };
    String::from_utf8_lossy(&buf[..n.min(buf.len())]).into_owned()
}

/// Check a returned status; true for `DFN_OK`.
fn ok(s: dfn_status, call: &str) -> bool {
    let name = dfn_status_name(s as u32);
    assert!(!name.is_null(), "{call}: dfn_status_name returned NULL");
    // SAFETY: dfn_status_name returns a static NUL-terminated string.
    let name = unsafe { CStr::from_ptr(name) };
    assert_ne!(
        name.to_bytes(),
        b"DFN_UNKNOWN_STATUS",
        "{call}: unknown status {}",
        s as u32
    );
    assert_ne!(
        s,
        dfn_status::DFN_ERR_PANIC,
        "{call} panicked: {}",
        last_error()
    );
    s == dfn_status::DFN_OK
}

fn finite(call: &str, v: &[f32]) {
    assert!(
        v.iter().all(|x| x.is_finite()),
        "{call} wrote non-finite values: {v:?}"
    );
}

fn finite_transforms(call: &str, ts: &[dfn_transform]) {
    for t in ts {
        finite(call, &t.rotation);
        finite(call, &t.translation);
    }
}

fn finite_trs(call: &str, ts: &[dfn_trs]) {
    for t in ts {
        finite(call, &t.translation);
        finite(call, &t.rotation);
        finite(call, &t.scale);
    }
}

const T0: dfn_transform = dfn_transform {
    rotation: [0.0; 4],
    translation: [0.0; 3],
};
const TRS0: dfn_trs = dfn_trs {
    translation: [0.0; 3],
    rotation: [0.0; 4],
    scale: [0.0; 3],
};

// ---------------------------------------------------------------------------------------
// Handle slots. An empty slot is a NULL handle, so picking one also passes NULLs.

struct Slots {
    /// Model handles; the flag is false for the shared models (never freed).
    models: [(*mut dfn_model, bool); 3],
    characters: [*mut dfn_character; 4],
    rigs: [*mut dfn_rig; 2],
    scratches: [*mut dfn_rig_scratch; 3],
    crowds: [*mut dfn_crowd; 2],
    snapshots: [Vec<u8>; 2],
    fresh_loads: u32,
    loads: u32,
}

impl Default for Slots {
    fn default() -> Self {
        Slots {
            models: [(null_mut(), false); 3],
            characters: [null_mut(); 4],
            rigs: [null_mut(); 2],
            scratches: [null_mut(); 3],
            crowds: [null_mut(); 2],
            snapshots: Default::default(),
            fresh_loads: 0,
            loads: 0,
        }
    }
}

impl Slots {
    fn clear_model(&mut self, i: usize) {
        let (m, owned) = std::mem::replace(&mut self.models[i], (null_mut(), false));
        if owned {
            // SAFETY: an owned handle from dfn_model_load_bytes, removed from its slot here, so
            // it is freed once and never used again.
            unsafe { dfn_model_free(m) };
        }
    }

    fn clear_character(&mut self, i: usize) {
        let c = std::mem::replace(&mut self.characters[i], null_mut());
        // SAFETY: NULL or a live handle from dfn_character_new, removed from its slot here.
        unsafe { dfn_character_free(c) };
    }

    fn clear_rig(&mut self, i: usize) {
        let r = std::mem::replace(&mut self.rigs[i], null_mut());
        // SAFETY: NULL or a live rig handle, removed from its slot here.
        unsafe { dfn_rig_free(r) };
    }

    fn clear_scratch(&mut self, i: usize) {
        let s = std::mem::replace(&mut self.scratches[i], null_mut());
        // SAFETY: NULL or a live scratch handle, removed from its slot here.
        unsafe { dfn_rig_scratch_free(s) };
    }

    fn clear_crowd(&mut self, i: usize) {
        let c = std::mem::replace(&mut self.crowds[i], null_mut());
        // SAFETY: NULL or a live crowd handle, removed from its slot here.
        unsafe { dfn_crowd_free(c) };
    }
}

impl Drop for Slots {
    fn drop(&mut self) {
        // Any order is allowed (characters, crowds and scratches keep what they need alive);
        // free models first to exercise that.
        for i in 0..self.models.len() {
            self.clear_model(i);
        }
        for i in 0..self.rigs.len() {
            self.clear_rig(i);
        }
        for i in 0..self.characters.len() {
            self.clear_character(i);
        }
        for i in 0..self.scratches.len() {
            self.clear_scratch(i);
        }
        for i in 0..self.crowds.len() {
            self.clear_crowd(i);
        }
    }
}

struct Program<'a> {
    inp: Input<'a>,
    s: Slots,
}

impl Program<'_> {
    fn pick(&mut self, n: usize) -> usize {
        self.inp.byte() as usize % n
    }

    fn model(&mut self) -> *mut dfn_model {
        let i = self.pick(self.s.models.len() + 1);
        self.s.models.get(i).map_or(null_mut(), |&(m, _)| m)
    }

    fn character(&mut self) -> *mut dfn_character {
        let i = self.pick(self.s.characters.len() + 1);
        self.s.characters.get(i).map_or(null_mut(), |&c| c)
    }

    fn rig(&mut self) -> *mut dfn_rig {
        let i = self.pick(self.s.rigs.len() + 1);
        self.s.rigs.get(i).map_or(null_mut(), |&r| r)
    }

    fn scratch(&mut self) -> *mut dfn_rig_scratch {
        let i = self.pick(self.s.scratches.len() + 1);
        self.s.scratches.get(i).map_or(null_mut(), |&r| r)
    }

    fn crowd(&mut self) -> *mut dfn_crowd {
        let i = self.pick(self.s.crowds.len() + 1);
        self.s.crowds.get(i).map_or(null_mut(), |&r| r)
    }

    /// Joint count of a model handle (0 for NULL).
    fn model_joints(m: *const dfn_model) -> usize {
        let mut n = 0;
        if !m.is_null() {
            // SAFETY: `m` is a live model handle (from a slot); `n` is valid for a write.
            let s = unsafe { dfn_model_joint_count(m, &mut n) };
            ok(s, "dfn_model_joint_count");
        }
        n
    }

    /// Joint count of a character handle (0 for NULL).
    fn character_joints(c: *const dfn_character) -> usize {
        let mut n = 0;
        if !c.is_null() {
            // SAFETY: `c` is a live character handle (from a slot); `n` valid for a write.
            let s = unsafe { dfn_character_joint_count(c, &mut n) };
            ok(s, "dfn_character_joint_count");
        }
        n
    }

    /// Joint count of a rig handle (0 for NULL).
    fn rig_joints(r: *const dfn_rig) -> usize {
        let mut n = 0;
        if !r.is_null() {
            // SAFETY: `r` is a live rig handle (from a slot); `n` valid for a write.
            let s = unsafe { dfn_rig_joint_count(r, &mut n) };
            ok(s, "dfn_rig_joint_count");
        }
        n
    }

    /// `base` with a few bytes overwritten from the input, and maybe its checksum fixed.
    fn patched(&mut self, base: &[u8]) -> Vec<u8> {
        let mut v = base.to_vec();
        for _ in 0..self.inp.byte() % 4 {
            let at = self.inp.u32() as usize;
            let b = self.inp.byte();
            if let Some(x) = v.get_mut(at % base.len().max(1)) {
                *x = b;
            }
        }
        if self.inp.bool()
            && let Some(f) = common::with_checksum_fixed(&v)
        {
            v = f;
        }
        v
    }

    fn step(&mut self) {
        match self.inp.byte() % 40 {
            0 => self.load_model(),
            1 => {
                let i = self.pick(3);
                self.s.clear_model(i);
            }
            2 => self.model_query(),
            3 => self.model_string(),
            4 => self.model_arrays(),
            5 => self.model_lookup(),
            6 => self.style_ranges(),
            7 | 8 => self.character_new(),
            9 => {
                let i = self.pick(4);
                self.s.clear_character(i);
            }
            10 => self.reset(),
            11 => self.prime(),
            12 | 13 => self.advance(),
            14 => {
                let c = self.character();
                // SAFETY: `c` is NULL or a live character handle.
                ok(unsafe { dfn_character_tick(c) }, "dfn_character_tick");
            }
            15 => self.character_query(),
            16 | 17 => self.pose(),
            18 => self.settings(),
            19 | 20 => self.control(),
            21 => self.snapshot(),
            22 => self.restore(),
            23 => self.load_rig(),
            24 => self.rig_new(),
            25 => {
                let i = self.pick(2);
                self.s.clear_rig(i);
            }
            26 => self.rig_query(),
            27 => self.scratch_new(),
            28 => {
                let i = self.pick(3);
                self.s.clear_scratch(i);
            }
            29 | 30 => self.apply(),
            31 => self.crowd_new(),
            32 => {
                let i = self.pick(2);
                self.s.clear_crowd(i);
            }
            33 | 34 => self.crowd_run(),
            35 => self.budget(),
            36 => self.last_error_copy(),
            37 => {
                let n = self.inp.u32();
                // Any value has a name (DFN_UNKNOWN_STATUS for unknown ones).
                assert!(!dfn_status_name(n).is_null());
                assert_eq!(dfn_abi_version(), DFN_ABI_VERSION);
                assert!(!dfn_version().is_null());
            }
            _ => {
                // Use a shared model in a slot (no load): the tiny one, the bundled one in 8.
                let m = if self.inp.one_in(8) {
                    assets().shared.0
                } else {
                    assets().shared_tiny.0
                };
                let i = self.pick(3);
                self.s.clear_model(i);
                self.s.models[i] = (m, false);
            }
        }
    }

    // --- models -------------------------------------------------------------------------

    fn load_model(&mut self) {
        let a = assets();
        self.s.loads += 1;
        let skip = self.s.loads > MAX_LOADS;
        let bytes: Vec<u8> = match self.pick(4) {
            // A fresh load of the bundled model costs as much as hundreds of other calls.
            0 if self.s.fresh_loads < MAX_FRESH_LOADS && self.inp.one_in(16) => {
                self.s.fresh_loads += 1;
                a.model_bytes.clone()
            }
            1 => {
                let n = self.inp.byte() as usize;
                self.inp.take(n).to_vec()
            }
            2 => self.patched(a.tiny),
            _ => a.tiny.to_vec(),
        };
        let null_bytes = self.inp.one_in(16);
        let mut out = OutArg::new(&mut self.inp, null_mut());
        let (p, len) = if null_bytes {
            (null(), 0)
        } else {
            (bytes.as_ptr(), bytes.len())
        };
        if skip {
            return;
        }
        // SAFETY: `p` is NULL or valid for reads of `len` bytes; the output is NULL, misaligned
        // in a large enough buffer, or valid for a write.
        let s = unsafe { dfn_model_load_bytes(p, len, out.ptr()) };
        if let Some(m) = out.get(ok(s, "dfn_model_load_bytes"), "dfn_model_load_bytes") {
            let i = self.pick(3);
            self.s.clear_model(i);
            self.s.models[i] = (m, true);
        }
    }

    fn model_query(&mut self) {
        let m = self.model();
        let which = self.pick(9);
        let mut a = OutArg::new(&mut self.inp, 0usize);
        let mut f = OutArg::new(&mut self.inp, 0f32);
        let mut g = OutArg::new(&mut self.inp, 0f32);
        let mut u = OutArg::new(&mut self.inp, 0u64);
        // SAFETY: `m` is NULL or a live model handle; every output is NULL, misaligned in a
        // large enough buffer, or valid for a write.
        unsafe {
            let (call, s) = match which {
                0 => ("dfn_model_joint_count", dfn_model_joint_count(m, a.ptr())),
                1 => (
                    "dfn_model_seed_state_count",
                    dfn_model_seed_state_count(m, a.ptr()),
                ),
                2 => (
                    "dfn_model_parameter_count",
                    dfn_model_parameter_count(m, a.ptr()),
                ),
                3 => ("dfn_model_style_count", dfn_model_style_count(m, a.ptr())),
                4 => ("dfn_model_rate_hz", dfn_model_rate_hz(m, f.ptr())),
                5 => (
                    "dfn_model_style_guidance",
                    dfn_model_style_guidance(m, f.ptr()),
                ),
                6 => ("dfn_model_fingerprint", dfn_model_fingerprint(m, u.ptr())),
                7 => (
                    "dfn_model_sampling",
                    dfn_model_sampling(m, f.ptr(), g.ptr()),
                ),
                _ => (
                    "dfn_model_free_sampling",
                    dfn_model_free_sampling(m, f.ptr(), g.ptr()),
                ),
            };
            let good = ok(s, call);
            match which {
                0..=3 => {
                    let _ = a.get(good, call);
                }
                4 | 5 => {
                    if let Some(v) = f.get(good, call) {
                        finite(call, &[v]);
                    }
                }
                6 => {
                    let _ = u.get(good, call);
                }
                _ => {
                    if let (Some(x), Some(y)) = (f.get(good, call), g.get(good, call)) {
                        finite(call, &[x, y]);
                    }
                }
            }
        }
    }

    fn model_string(&mut self) {
        let m = self.model();
        let which = self.pick(3);
        let index = self.inp.index();
        let mut buf = OutBuf::new(&mut self.inp, 64, 0 as c_char);
        let mut written = OutArg::new(&mut self.inp, 0usize);
        let (p, len) = (buf.ptr(), buf.len);
        // SAFETY: `m` is NULL or a live model handle; `p` is NULL or valid for writes of `len`
        // bytes; `written` is NULL, misaligned in a large enough buffer, or valid.
        let (call, s) = unsafe {
            match which {
                0 => (
                    "dfn_model_joint_name",
                    dfn_model_joint_name(m, index, p, len, written.ptr()),
                ),
                1 => (
                    "dfn_model_seed_state_name",
                    dfn_model_seed_state_name(m, index, p, len, written.ptr()),
                ),
                _ => (
                    "dfn_model_style_name",
                    dfn_model_style_name(m, index, p, len, written.ptr()),
                ),
            }
        };
        check_string(s, call, &buf, &written);
    }

    fn model_arrays(&mut self) {
        let m = self.model();
        let j = Self::model_joints(m);
        if self.inp.bool() {
            let mut buf = OutBuf::new(&mut self.inp, j, 0i32);
            // SAFETY: `m` NULL or live; `buf` NULL or valid for writes of `buf.len` values.
            let s = unsafe { dfn_model_joint_parents(m, buf.ptr(), buf.len) };
            if let Some(v) = buf.get(ok(s, "dfn_model_joint_parents"), "dfn_model_joint_parents") {
                for (k, &p) in v.iter().take(j).enumerate() {
                    assert!(p < k as i32 && p >= -1, "parent {p} of joint {k}");
                }
            }
        } else {
            let mut buf = OutBuf::new(&mut self.inp, j, T0);
            // SAFETY: as above, for transforms.
            let s = unsafe { dfn_model_rest_pose(m, buf.ptr(), buf.len) };
            if let Some(v) = buf.get(ok(s, "dfn_model_rest_pose"), "dfn_model_rest_pose") {
                finite_transforms("dfn_model_rest_pose", v);
            }
        }
    }

    fn model_lookup(&mut self) {
        let m = self.model();
        let name = self.inp.c_string();
        let mut index = OutArg::new(&mut self.inp, 0usize);
        // SAFETY: `m` NULL or live; `name` NULL or NUL-terminated; `index` NULL, misaligned in a
        // large enough buffer, or valid.
        let (call, s) = unsafe {
            if self.inp.bool() {
                (
                    "dfn_model_seed_state_index",
                    dfn_model_seed_state_index(m, c_ptr(&name), index.ptr()),
                )
            } else {
                (
                    "dfn_model_style_index",
                    dfn_model_style_index(m, c_ptr(&name), index.ptr()),
                )
            }
        };
        index.get(ok(s, call), call);
    }

    fn style_ranges(&mut self) {
        let m = self.model();
        let index = self.inp.index();
        let mut speed = OutArg::new(&mut self.inp, [0f32; 2]);
        let mut turn = OutArg::new(&mut self.inp, [0f32; 2]);
        // SAFETY: `m` NULL or live; `speed` and `turn` NULL, misaligned in a large enough
        // buffer, or valid for writes of 2 floats.
        let s = unsafe { dfn_model_style_ranges(m, index, speed.ptr().cast(), turn.ptr().cast()) };
        let call = "dfn_model_style_ranges";
        let good = ok(s, call);
        if let (Some(a), Some(b)) = (speed.get(good, call), turn.get(good, call)) {
            finite(call, &a);
            finite(call, &b);
            assert!(a[0] <= a[1] && b[0] <= b[1], "{call}: ranges {a:?} {b:?}");
        }
    }

    // --- characters ---------------------------------------------------------------------

    /// A prefix of `frames` frames for `joints` joints: `frames * joints * 4` rotation and
    /// `frames * 3` hips floats (unit quaternions at a standing height, some perturbed).
    fn prefix(&mut self, joints: usize, frames: usize) -> (Vec<f32>, Vec<f32>) {
        let mut rot: Vec<f32> = (0..frames * joints)
            .flat_map(|_| [0.0, 0.0, 0.0, 1.0])
            .collect();
        let mut hips: Vec<f32> = (0..frames).flat_map(|_| [0.0, 0.9, 0.0]).collect();
        for _ in 0..self.inp.byte() % 3 {
            let at = self.inp.u32() as usize;
            let v = self.inp.float();
            let target = if self.inp.bool() { &mut rot } else { &mut hips };
            let n = target.len().max(1);
            if let Some(x) = target.get_mut(at % n) {
                *x = v;
            }
        }
        (rot, hips)
    }

    fn control_arg(&mut self) -> dfn_control {
        let style = match self.inp.byte() % 6 {
            0 => DFN_STYLE_NONE,
            1 => i32::MIN,
            2 => 64,
            b => b as i32 - 3,
        };
        dfn_control {
            style,
            has_velocity: self.inp.byte() as i32 % 3 - 1,
            velocity: [self.inp.float(), self.inp.float()],
            has_turn: self.inp.byte() as i32 % 2,
            turn: self.inp.float(),
        }
    }

    fn character_new(&mut self) {
        let m = self.model();
        let joints = Self::model_joints(m).max(1);
        let name = self.inp.c_string();
        let frames = self.inp.byte() as usize % 4;
        let (rot, hips) = self.prefix(joints, frames);
        let mut o = dfn_character_options::default();
        // SAFETY: `o` is valid for a write.
        let s = unsafe { dfn_character_options_default(&mut o) };
        ok(s, "dfn_character_options_default");
        let tweaks = self.inp.byte();
        if tweaks & 1 != 0 {
            o.seed_state_index = self.inp.index();
        }
        if tweaks & 2 != 0 {
            o.seed_state_name = c_ptr(&name);
        }
        if tweaks & 4 != 0 {
            // The prefix pointers: both, or one (DFN_ERR_NULL); the frame count told is at
            // most the frames the arrays hold (the frame count of the model's joints).
            let which = self.inp.byte() % 3;
            if which != 1 {
                o.prefix_rotations = rot.as_ptr();
            }
            if which != 2 {
                o.prefix_hips = hips.as_ptr();
            }
            o.prefix_frames = frames;
        }
        if tweaks & 8 != 0 {
            o.temperature = self.inp.float();
        }
        if tweaks & 16 != 0 {
            o.foot_lock = self.inp.byte() as i32 - 1;
        }
        o.max_ticks_per_advance = self.inp.max_ticks();
        if tweaks & 32 != 0 {
            o.control = self.control_arg();
        }
        if tweaks & 64 != 0 {
            o.command_tracking = self.inp.byte() as i32 - 1;
        }
        o.rng_seed = self.inp.u64();
        let null_options = tweaks == 0xff;
        let mut out = OutArg::new(&mut self.inp, null_mut());
        // SAFETY: `m` NULL or live; `o` outlives the call and its non-NULL pointers are valid:
        // the name is NUL-terminated, and the prefix arrays hold `prefix_frames` frames of the
        // model's joints (for a NULL model, where the joint count is unknown, 1 joint: the
        // call fails on the model first).
        let s = unsafe {
            let opts: *const dfn_character_options = if null_options { null() } else { &o };
            dfn_character_new(m, opts, out.ptr())
        };
        if let Some(c) = out.get(ok(s, "dfn_character_new"), "dfn_character_new") {
            let i = self.pick(4);
            self.s.clear_character(i);
            self.s.characters[i] = c;
            Self::check_pose(c);
        }
    }

    /// The character's current pose must be finite.
    fn check_pose(c: *const dfn_character) {
        let j = Self::character_joints(c);
        let mut pose = vec![T0; j];
        let mut root = T0;
        // SAFETY: `c` is a live character; `pose` holds `j` transforms; `root` is valid.
        let s = unsafe { dfn_character_pose(c, pose.as_mut_ptr(), j, &mut root) };
        if ok(s, "dfn_character_pose") {
            finite_transforms("dfn_character_pose", &pose);
            finite_transforms("dfn_character_pose (root)", &[root]);
        }
    }

    fn reset(&mut self) {
        let c = self.character();
        let index = self.inp.index();
        let seed = self.inp.u64();
        // SAFETY: `c` is NULL or a live character handle.
        let s = unsafe { dfn_character_reset(c, index, seed) };
        if ok(s, "dfn_character_reset") {
            Self::check_pose(c);
        }
    }

    fn prime(&mut self) {
        let c = self.character();
        let joints = Self::character_joints(c).max(1);
        let frames = self.inp.byte() as usize % 4;
        let (rot, hips) = self.prefix(joints, frames);
        let which_null = self.inp.byte() % 8;
        let r = if which_null == 1 {
            null()
        } else {
            rot.as_ptr()
        };
        let h = if which_null == 2 {
            null()
        } else {
            hips.as_ptr()
        };
        let seed = self.inp.u64();
        // SAFETY: `c` NULL or live; `r` and `h` NULL or valid for `frames` frames of the
        // character's joints.
        let s = unsafe { dfn_character_prime(c, r, h, frames, seed) };
        if ok(s, "dfn_character_prime") {
            Self::check_pose(c);
        }
    }

    fn advance(&mut self) {
        let c = self.character();
        let dt = self.inp.double();
        let mut n = OutArg::new(&mut self.inp, 0u32);
        // SAFETY: `c` NULL or live; `n` NULL, misaligned in a large enough buffer, or valid.
        let s = unsafe { dfn_character_advance(c, dt, n.ptr()) };
        if n.get(ok(s, "dfn_character_advance"), "dfn_character_advance")
            .is_some()
        {
            Self::check_pose(c);
        }
    }

    fn character_query(&mut self) {
        let c = self.character();
        let which = self.pick(14);
        let mut f = OutArg::new(&mut self.inp, 0f32);
        let mut g = OutArg::new(&mut self.inp, 0f32);
        let mut d = OutArg::new(&mut self.inp, 0f64);
        let mut u = OutArg::new(&mut self.inp, 0u64);
        let mut z = OutArg::new(&mut self.inp, 0usize);
        let mut i = OutArg::new(&mut self.inp, 0i32);
        let mut w = OutArg::new(&mut self.inp, 0u32);
        let mut ctl = OutArg::new(&mut self.inp, dfn_control::default());
        let mut st = OutArg::new(
            &mut self.inp,
            dfn_steering {
                kind: 0,
                xz: [0.0; 2],
                speed: 0.0,
            },
        );
        let foot = self.inp.u32() % 4;
        // SAFETY: `c` NULL or live; every output NULL, misaligned in a large enough buffer, or
        // valid for a write.
        let (call, s) = unsafe {
            match which {
                0 => ("dfn_character_alpha", dfn_character_alpha(c, f.ptr())),
                1 => (
                    "dfn_character_tick_seconds",
                    dfn_character_tick_seconds(c, d.ptr()),
                ),
                2 => ("dfn_character_ticks", dfn_character_ticks(c, u.ptr())),
                3 => (
                    "dfn_character_fault_ticks",
                    dfn_character_fault_ticks(c, u.ptr()),
                ),
                4 => (
                    "dfn_character_joint_count",
                    dfn_character_joint_count(c, z.ptr()),
                ),
                5 => (
                    "dfn_character_temperature",
                    dfn_character_temperature(c, f.ptr()),
                ),
                6 => (
                    "dfn_character_sampling",
                    dfn_character_sampling(c, f.ptr(), g.ptr()),
                ),
                7 => (
                    "dfn_character_foot_lock",
                    dfn_character_foot_lock(c, i.ptr()),
                ),
                8 => (
                    "dfn_character_foot_pinned",
                    dfn_character_foot_pinned(c, foot, i.ptr()),
                ),
                9 => (
                    "dfn_character_max_ticks_per_advance",
                    dfn_character_max_ticks_per_advance(c, w.ptr()),
                ),
                10 => (
                    "dfn_character_snapshot_size",
                    dfn_character_snapshot_size(c, z.ptr()),
                ),
                11 => ("dfn_character_control", dfn_character_control(c, ctl.ptr())),
                12 => (
                    "dfn_character_steering",
                    dfn_character_steering(c, st.ptr()),
                ),
                _ => (
                    "dfn_character_command_tracking",
                    dfn_character_command_tracking(c, i.ptr()),
                ),
            }
        };
        let good = ok(s, call);
        match which {
            0 => {
                if let Some(a) = f.get(good, call) {
                    assert!((0.0..1.0).contains(&a), "{call}: alpha {a} outside [0, 1)");
                }
            }
            1 => {
                if let Some(t) = d.get(good, call) {
                    assert!(t.is_finite() && t > 0.0, "{call}: {t}");
                }
            }
            2 | 3 => {
                let _ = u.get(good, call);
            }
            4 | 10 => {
                let _ = z.get(good, call);
            }
            5 => {
                if let Some(t) = f.get(good, call) {
                    finite(call, &[t]);
                }
            }
            6 => {
                if let (Some(x), Some(y)) = (f.get(good, call), g.get(good, call)) {
                    finite(call, &[x, y]);
                }
            }
            7 | 8 | 13 => {
                if let Some(v) = i.get(good, call) {
                    assert!(v == 0 || v == 1, "{call}: {v}");
                }
            }
            9 => {
                let _ = w.get(good, call);
            }
            11 => {
                if let Some(k) = ctl.get(good, call) {
                    finite(call, &k.velocity);
                    finite(call, &[k.turn]);
                }
            }
            _ => {
                if let Some(k) = st.get(good, call) {
                    assert!(k.kind <= DFN_STEERING_ALONG, "{call}: kind {}", k.kind);
                    finite(call, &k.xz);
                    finite(call, &[k.speed]);
                }
            }
        }
    }

    fn pose(&mut self) {
        let c = self.character();
        let j = Self::character_joints(c);
        let which = self.pick(3);
        let alpha = self.inp.float();
        let mut root = OutArg::new(&mut self.inp, T0);
        if which == 2 {
            let mut xyz = OutBuf::new(&mut self.inp, 3 * j, 0f32);
            // Capacity is in joints: tell at most the whole triples the buffer holds.
            let cap = xyz.len / 3;
            // SAFETY: `c` NULL or live; `xyz` NULL or valid for writes of `3 * cap` floats.
            let s = unsafe { dfn_character_world_positions(c, xyz.ptr(), cap) };
            let call = "dfn_character_world_positions";
            if let Some(v) = xyz.get(ok(s, call), call) {
                finite(call, v);
            }
            return;
        }
        let mut buf = OutBuf::new(&mut self.inp, j, T0);
        // SAFETY: `c` NULL or live; `buf` NULL or valid for writes of `buf.len` transforms;
        // `root` NULL, misaligned in a large enough buffer, or valid.
        let (call, s) = unsafe {
            if which == 0 {
                (
                    "dfn_character_pose",
                    dfn_character_pose(c, buf.ptr(), buf.len, root.ptr()),
                )
            } else {
                (
                    "dfn_character_interpolated_pose",
                    dfn_character_interpolated_pose(c, alpha, buf.ptr(), buf.len, root.ptr()),
                )
            }
        };
        let good = ok(s, call);
        if let (Some(v), Some(r)) = (buf.get(good, call), root.get(good, call)) {
            finite_transforms(call, v);
            finite_transforms(call, &[r]);
        }
    }

    fn settings(&mut self) {
        let c = self.character();
        // SAFETY: `c` is NULL or a live character handle.
        let (call, s) = unsafe {
            match self.pick(4) {
                0 => (
                    "dfn_character_set_temperature",
                    dfn_character_set_temperature(c, self.inp.float()),
                ),
                1 => (
                    "dfn_character_set_foot_lock",
                    dfn_character_set_foot_lock(c, self.inp.byte() as i32 - 1),
                ),
                2 => (
                    "dfn_character_set_max_ticks_per_advance",
                    dfn_character_set_max_ticks_per_advance(c, self.inp.max_ticks()),
                ),
                _ => (
                    "dfn_character_set_command_tracking",
                    dfn_character_set_command_tracking(c, self.inp.byte() as i32 - 1),
                ),
            }
        };
        ok(s, call);
    }

    fn control(&mut self) {
        let c = self.character();
        let which = self.pick(5);
        let ctl = self.control_arg();
        let name = self.inp.c_string();
        let (x, z, speed) = (self.inp.float(), self.inp.float(), self.inp.float());
        let null_ctl = self.inp.one_in(16);
        // SAFETY: `c` NULL or live; `ctl` valid for a read (or NULL); `name` NULL or
        // NUL-terminated.
        let (call, s) = unsafe {
            match which {
                0 => {
                    let p: *const dfn_control = if null_ctl { null() } else { &ctl };
                    ("dfn_character_set_control", dfn_character_set_control(c, p))
                }
                1 => (
                    "dfn_character_set_style_by_name",
                    dfn_character_set_style_by_name(c, c_ptr(&name)),
                ),
                2 => (
                    "dfn_character_steer_toward",
                    dfn_character_steer_toward(c, x, z, speed),
                ),
                3 => (
                    "dfn_character_steer_along",
                    dfn_character_steer_along(c, x, z, speed),
                ),
                _ => ("dfn_character_steer_off", dfn_character_steer_off(c)),
            }
        };
        ok(s, call);
    }

    fn snapshot(&mut self) {
        let c = self.character();
        let mut size = 0usize;
        if !c.is_null() {
            // SAFETY: `c` is a live character; `size` valid for a write.
            let s = unsafe { dfn_character_snapshot_size(c, &mut size) };
            ok(s, "dfn_character_snapshot_size");
        }
        let mut buf = OutBuf::new(&mut self.inp, size, 0u8);
        let mut written = OutArg::new(&mut self.inp, 0usize);
        // SAFETY: `c` NULL or live; `buf` NULL or valid for writes of `buf.len` bytes.
        let s = unsafe { dfn_character_snapshot(c, buf.ptr(), buf.len, written.ptr()) };
        let good = ok(s, "dfn_character_snapshot");
        if let (Some(v), Some(n)) = (buf.get(good, "snapshot"), written.get(good, "snapshot")) {
            assert_eq!(
                n, size,
                "dfn_character_snapshot wrote {n} bytes, size says {size}"
            );
            let i = self.pick(2);
            self.s.snapshots[i] = v[..n].to_vec();
        }
    }

    fn restore(&mut self) {
        let c = self.character();
        let i = self.pick(2);
        let snap = self.s.snapshots[i].clone();
        let mut bytes = self.patched(&snap);
        match self.inp.byte() % 8 {
            0 => bytes.truncate(bytes.len().saturating_sub(1)),
            1 => bytes.push(0),
            2 => bytes.clear(),
            _ => {}
        }
        let p = if self.inp.one_in(16) {
            null()
        } else {
            bytes.as_ptr()
        };
        // SAFETY: `c` NULL or live; `p` NULL or valid for reads of `bytes.len()` bytes.
        let s = unsafe { dfn_character_restore(c, p, bytes.len()) };
        if ok(s, "dfn_character_restore") {
            Self::check_pose(c);
            // SAFETY: `c` is live (the restore succeeded).
            ok(unsafe { dfn_character_tick(c) }, "dfn_character_tick");
            Self::check_pose(c);
        }
    }

    // --- rigs ---------------------------------------------------------------------------

    fn load_rig(&mut self) {
        let a = assets();
        let bytes = match self.pick(4) {
            0 => self.patched(&a.mannequin),
            1 => {
                let n = self.inp.byte() as usize;
                self.inp.take(n).to_vec()
            }
            _ => a.mannequin.clone(),
        };
        let m = self.model();
        let skin = if self.inp.bool() {
            None
        } else {
            self.inp.c_string()
        };
        let map = match self.inp.byte() % 8 {
            0 => Some(b"/nonexistent/dfn-bone-map.ron\0".to_vec()),
            1 => Some(
                concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/../assets/bone_maps/cesium_man.ron\0"
                )
                .as_bytes()
                .to_vec(),
            ),
            2 => Some(b"\xff\0".to_vec()),
            _ => None,
        };
        let mut out = OutArg::new(&mut self.inp, null_mut());
        let p = if self.inp.one_in(16) {
            null()
        } else {
            bytes.as_ptr()
        };
        // SAFETY: `p` NULL or valid for reads of `bytes.len()` bytes; `m` NULL or live; the
        // strings NULL or NUL-terminated; `out` NULL, misaligned in a large enough buffer, or
        // valid.
        let s =
            unsafe { dfn_rig_load_bytes(p, bytes.len(), m, c_ptr(&skin), c_ptr(&map), out.ptr()) };
        if let Some(r) = out.get(ok(s, "dfn_rig_load_bytes"), "dfn_rig_load_bytes") {
            let i = self.pick(2);
            self.s.clear_rig(i);
            self.s.rigs[i] = r;
        }
    }

    /// `dfn_rig_new` from the model's own skeleton (names, parents, rest pose), perturbed.
    fn rig_new(&mut self) {
        let m = self.model();
        let j = Self::model_joints(m);
        if j == 0 {
            // No skeleton to copy: a single joint named from the input, to a NULL model.
            let name = self.inp.c_string().unwrap_or_else(|| b"Hips\0".to_vec());
            let names = [name.as_ptr().cast::<c_char>()];
            let (parents, t, r) = ([-1i32], [0f32; 3], [0f32, 0.0, 0.0, 1.0]);
            let mut out = null_mut();
            // SAFETY: every array holds one joint's values; `out` valid for a write.
            let s = unsafe {
                dfn_rig_new(
                    1,
                    names.as_ptr(),
                    parents.as_ptr(),
                    t.as_ptr(),
                    r.as_ptr(),
                    null(),
                    null(),
                    null(),
                    m,
                    null(),
                    &mut out,
                )
            };
            ok(s, "dfn_rig_new");
            assert!(
                s != dfn_status::DFN_OK,
                "dfn_rig_new succeeded without a model"
            );
            return;
        }
        let mut names: Vec<Vec<u8>> = Vec::with_capacity(j);
        for k in 0..j {
            let mut buf = [0u8; 64];
            let mut n = 0;
            // SAFETY: `m` is live; `buf` valid for 64 bytes; `n` valid.
            let s = unsafe { dfn_model_joint_name(m, k, buf.as_mut_ptr().cast(), 64, &mut n) };
            ok(s, "dfn_model_joint_name");
            names.push(buf[..n.min(63)].iter().copied().chain([0]).collect());
        }
        let mut parents = vec![0i32; j];
        let mut rest = vec![T0; j];
        // SAFETY: `m` is live; the buffers hold `j` values each.
        unsafe {
            ok(
                dfn_model_joint_parents(m, parents.as_mut_ptr(), j),
                "dfn_model_joint_parents",
            );
            ok(
                dfn_model_rest_pose(m, rest.as_mut_ptr(), j),
                "dfn_model_rest_pose",
            );
        }
        let mut t: Vec<f32> = rest.iter().flat_map(|x| x.translation).collect();
        let mut r: Vec<f32> = rest.iter().flat_map(|x| x.rotation).collect();
        let mut sc = vec![1f32; 3 * j];
        let mut ibm: Vec<f32> = (0..j).flat_map(|_| IDENTITY16).collect();
        let mut po = ibm.clone();
        // Perturb: a few values of one array, a parent, a name.
        for _ in 0..self.inp.byte() % 4 {
            let at = self.inp.u32() as usize;
            let v = self.inp.float();
            let floats = match self.pick(7) {
                0 => &mut t,
                1 => &mut r,
                2 => &mut sc,
                3 => &mut ibm,
                4 => &mut po,
                5 => {
                    parents[at % j] = self.inp.byte() as i32 - 2;
                    continue;
                }
                _ => {
                    names[at % j] = self.inp.c_string().unwrap_or_else(|| b"\0".to_vec());
                    continue;
                }
            };
            let n = floats.len();
            floats[at % n] = v;
        }
        let name_ptrs: Vec<*const c_char> = names
            .iter()
            .enumerate()
            .map(|(k, n)| {
                if k == 5 && self.inp.one_in(32) {
                    null()
                } else {
                    n.as_ptr().cast()
                }
            })
            .collect();
        let opt = self.inp.byte();
        let sc_p = if opt & 1 != 0 { sc.as_ptr() } else { null() };
        let ibm_p = if opt & 2 != 0 { ibm.as_ptr() } else { null() };
        let po_p = if opt & 4 != 0 { po.as_ptr() } else { null() };
        // The count told is at most the arrays' length (fewer drops joints from the end).
        let n = match self.inp.byte() % 8 {
            0 => 0,
            1 => j / 2,
            2 => 1,
            _ => j,
        };
        let mut out = OutArg::new(&mut self.inp, null_mut());
        // SAFETY: every array holds `j >= n` joints' values; `m` live; `out` NULL, misaligned in
        // a large enough buffer, or valid.
        let s = unsafe {
            dfn_rig_new(
                n,
                name_ptrs.as_ptr(),
                parents.as_ptr(),
                t.as_ptr(),
                r.as_ptr(),
                sc_p,
                ibm_p,
                po_p,
                m,
                null(),
                out.ptr(),
            )
        };
        if let Some(rig) = out.get(ok(s, "dfn_rig_new"), "dfn_rig_new") {
            let i = self.pick(2);
            self.s.clear_rig(i);
            self.s.rigs[i] = rig;
        }
    }

    fn rig_query(&mut self) {
        let r = self.rig();
        let j = Self::rig_joints(r);
        let which = self.pick(7);
        let index = self.inp.index();
        let mut z = OutArg::new(&mut self.inp, 0usize);
        let mut f = OutArg::new(&mut self.inp, 0f32);
        match which {
            0 | 1 => {
                let mut buf = OutBuf::new(&mut self.inp, 32, 0 as c_char);
                let mut written = OutArg::new(&mut self.inp, 0usize);
                let (p, len) = (buf.ptr(), buf.len);
                // SAFETY: `r` NULL or live; `p` NULL or valid for `len` bytes; `written` NULL,
                // misaligned in a large enough buffer, or valid.
                let (call, s) = unsafe {
                    if which == 0 {
                        (
                            "dfn_rig_joint_name",
                            dfn_rig_joint_name(r, index, p, len, written.ptr()),
                        )
                    } else {
                        (
                            "dfn_rig_joint_bone",
                            dfn_rig_joint_bone(r, index, p, len, written.ptr()),
                        )
                    }
                };
                check_string(s, call, &buf, &written);
            }
            2 => {
                let mut buf = OutBuf::new(&mut self.inp, j, 0i32);
                // SAFETY: `r` NULL or live; `buf` NULL or valid for `buf.len` values.
                let s = unsafe { dfn_rig_joint_parents(r, buf.ptr(), buf.len) };
                if let Some(v) = buf.get(ok(s, "dfn_rig_joint_parents"), "dfn_rig_joint_parents") {
                    assert!(v.iter().take(j).all(|&p| p >= -1 && (p as i64) < j as i64));
                }
            }
            3 => {
                let mut buf = OutBuf::new(&mut self.inp, j, TRS0);
                // SAFETY: `r` NULL or live; `buf` NULL or valid for `buf.len` transforms.
                let s = unsafe { dfn_rig_rest_pose(r, buf.ptr(), buf.len) };
                if let Some(v) = buf.get(ok(s, "dfn_rig_rest_pose"), "dfn_rig_rest_pose") {
                    finite_trs("dfn_rig_rest_pose", v);
                }
            }
            4 => {
                // SAFETY: `r` NULL or live; `z` NULL, misaligned in a large enough buffer, or valid.
                let s = unsafe { dfn_rig_hips_joint(r, z.ptr()) };
                if let Some(h) = z.get(ok(s, "dfn_rig_hips_joint"), "dfn_rig_hips_joint") {
                    assert!(h < j, "hips joint {h} of {j}");
                }
            }
            5 => {
                // SAFETY: as above.
                let s = unsafe { dfn_rig_root_scale(r, f.ptr()) };
                if let Some(v) = f.get(ok(s, "dfn_rig_root_scale"), "dfn_rig_root_scale") {
                    assert!(v.is_finite() && v > 0.0, "root scale {v}");
                }
            }
            _ => {
                // SAFETY: as above.
                let s = unsafe { dfn_rig_skin(r, z.ptr()) };
                z.get(ok(s, "dfn_rig_skin"), "dfn_rig_skin");
            }
        }
    }

    fn scratch_new(&mut self) {
        let r = self.rig();
        let mut out = OutArg::new(&mut self.inp, null_mut());
        // SAFETY: `r` NULL or live; `out` NULL, misaligned in a large enough buffer, or valid.
        let s = unsafe { dfn_rig_scratch_new(r, out.ptr()) };
        if let Some(sc) = out.get(ok(s, "dfn_rig_scratch_new"), "dfn_rig_scratch_new") {
            let i = self.pick(3);
            self.s.clear_scratch(i);
            self.s.scratches[i] = sc;
        }
    }

    fn apply(&mut self) {
        let r = self.rig();
        let sc = self.scratch();
        let c = self.character();
        let j = Self::rig_joints(r);
        let alpha = self.inp.float();
        let mut local = OutBuf::new(&mut self.inp, j, TRS0);
        let mut skin = OutBuf::new(&mut self.inp, 16 * j, 0f32);
        // Capacity is in matrices: tell at most the whole matrices the buffer holds.
        let skin_cap = skin.len / 16;
        // SAFETY: the handles NULL or live (the scratch not in use elsewhere); `local` NULL or
        // valid for `local.len` transforms; `skin` NULL or valid for `16 * skin_cap` floats;
        // the buffers are distinct allocations.
        let s = unsafe {
            dfn_rig_apply(
                r,
                sc,
                c,
                alpha,
                local.ptr(),
                local.len,
                skin.ptr(),
                skin_cap,
            )
        };
        let good = ok(s, "dfn_rig_apply");
        if let Some(v) = local.get(good, "dfn_rig_apply") {
            finite_trs("dfn_rig_apply", v);
            if skin.place == Place::Valid {
                finite("dfn_rig_apply (skinning)", &skin.vec);
            }
        }
    }

    // --- crowds -------------------------------------------------------------------------

    fn crowd_new(&mut self) {
        let m = self.model();
        let cap = [0, 1, 2, 3, 4, 4097, usize::MAX][self.pick(7)];
        let mut out = OutArg::new(&mut self.inp, null_mut());
        // SAFETY: `m` NULL or live; `out` NULL, misaligned in a large enough buffer, or valid.
        let s = unsafe { dfn_crowd_new(m, cap, out.ptr()) };
        if let Some(cr) = out.get(ok(s, "dfn_crowd_new"), "dfn_crowd_new") {
            let i = self.pick(2);
            self.s.clear_crowd(i);
            self.s.crowds[i] = cr;
        }
    }

    fn crowd_run(&mut self) {
        let crowd = self.crowd();
        // Up to 5 characters from the slots: repeats and NULLs (empty slots) included.
        let n = self.pick(6);
        let chars: Vec<*mut dfn_character> = (0..n).map(|_| self.character()).collect();
        let list = if n == 0 && self.inp.bool() {
            null()
        } else {
            chars.as_ptr()
        };
        let dt = self.inp.double();
        let prios: Vec<f32> = (0..n).map(|_| self.inp.float()).collect();
        let prio_p = if self.inp.one_in(8) {
            null()
        } else {
            prios.as_ptr()
        };
        let budget = dfn_budget {
            ticks: self.inp.byte() as u32 % 12,
            rest_ticks: self.inp.byte() as u32 % 6,
            max_lag_ticks: self.inp.byte() as u32 % 4,
        };
        let mut ticks = OutArg::new(&mut self.inp, 0u64);
        let mut report = OutArg::new(&mut self.inp, dfn_budget_report::default());
        let mut clock = Countdown {
            left: [self.inp.byte() as u32 % 8, self.inp.byte() as u32 % 8, 0],
            at: 0,
        };
        // SAFETY: `crowd` NULL or live; `list` NULL (count 0) or `n` character handles, each
        // NULL or live and used by no other thread; `prio_p` NULL or `n` floats; the outputs
        // NULL, misaligned in a large enough buffer, or valid; `ticks_left` is safe to call
        // with `&mut clock`, which outlives the call, and does not call back into dfn.
        let (call, s) = unsafe {
            match self.pick(4) {
                0 => ("dfn_crowd_tick", dfn_crowd_tick(crowd, list, n)),
                1 => (
                    "dfn_crowd_advance",
                    dfn_crowd_advance(crowd, list, n, dt, ticks.ptr()),
                ),
                2 => (
                    "dfn_crowd_advance_within",
                    dfn_crowd_advance_within(crowd, list, n, prio_p, dt, &budget, report.ptr()),
                ),
                _ => {
                    let user = (&mut clock as *mut Countdown).cast::<c_void>();
                    (
                        "dfn_crowd_advance_until",
                        dfn_crowd_advance_until(
                            crowd,
                            list,
                            n,
                            prio_p,
                            dt,
                            &budget,
                            Some(ticks_left),
                            user,
                            report.ptr(),
                        ),
                    )
                }
            }
        };
        if ok(s, call) {
            for &c in &chars {
                if !c.is_null() {
                    Self::check_pose(c);
                }
            }
            if call == "dfn_crowd_advance" {
                ticks.get(true, call);
            } else if call != "dfn_crowd_tick" {
                let r = report.get(true, call).expect("report written");
                assert!(
                    r.ticks <= budget.ticks,
                    "{call}: ran {} of a budget of {}",
                    r.ticks,
                    budget.ticks
                );
                assert!(r.priority_ticks <= r.ticks, "{call}: {r:?}");
            }
        }
    }

    fn budget(&mut self) {
        let (secs, tick) = (self.inp.double(), self.inp.double());
        let b = dfn_budget_from_seconds(secs, tick);
        assert!(
            b.rest_ticks <= b.ticks,
            "dfn_budget_from_seconds({secs}, {tick}) = {b:?}"
        );
        let report = dfn_budget_report {
            ticks: self.inp.u32(),
            priority_ticks: self.inp.u32(),
            behind: self.inp.u32(),
            dropped_ticks: self.inp.u32(),
            cut: self.inp.u32(),
        };
        let rp: *const dfn_budget_report = if self.inp.one_in(8) { null() } else { &report };
        let bp: *const dfn_budget = if self.inp.one_in(8) { null() } else { &b };
        // SAFETY: both pointers NULL or valid for reads.
        let replay = unsafe { dfn_budget_replay(rp, bp) };
        assert!(
            replay.rest_ticks <= replay.ticks,
            "dfn_budget_replay gave {replay:?}"
        );
    }

    fn last_error_copy(&mut self) {
        let mut buf = OutBuf::new(&mut self.inp, DFN_ERROR_MESSAGE_MAX, 0 as c_char);
        let mut written = OutArg::new(&mut self.inp, 0usize);
        let (p, len) = (buf.ptr(), buf.len);
        // SAFETY: `p` NULL or valid for writes of `len` bytes; `written` NULL, misaligned in a
        // large enough buffer, or valid.
        let s = unsafe { dfn_last_error_message(p, len, written.ptr()) };
        check_string(s, "dfn_last_error_message", &buf, &written);
    }
}

const IDENTITY16: [f32; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

/// The string-copy rules of `dfn_last_error_message`: on success a NUL-terminated UTF-8
/// string of `*written` bytes; on `DFN_ERR_BUFFER_TOO_SMALL` a NUL-terminated prefix (when the
/// buffer is not empty) and `*written` = the size needed, more than the buffer.
fn check_string(s: dfn_status, call: &str, buf: &OutBuf<c_char>, written: &OutArg<usize>) {
    let good = ok(s, call);
    let bytes: Vec<u8> = buf.vec.iter().map(|&c| c as u8).collect();
    if let (Some(_), Some(n)) = (buf.get(good, call), written.get(good, call)) {
        assert!(n < buf.len, "{call}: wrote {n} bytes into {}", buf.len);
        assert_eq!(bytes[n], 0, "{call}: no NUL after {n} bytes");
        assert!(
            std::str::from_utf8(&bytes[..n]).is_ok(),
            "{call}: not UTF-8"
        );
    }
    if s == dfn_status::DFN_ERR_BUFFER_TOO_SMALL && written.place == Place::Valid {
        let needed = written.value;
        assert!(
            needed > buf.len,
            "{call}: needs {needed} but a {}-byte buffer was too small",
            buf.len
        );
        if buf.len > 0 && buf.place == Place::Valid {
            let end = bytes.iter().position(|&b| b == 0);
            assert!(end.is_some(), "{call}: cut string not NUL-terminated");
            assert!(
                std::str::from_utf8(&bytes[..end.unwrap_or(0)]).is_ok(),
                "{call}: cut inside a character"
            );
        }
    }
}

/// The game's clock for `dfn_crowd_advance_until`: tick counts to hand out, then 0.
struct Countdown {
    left: [u32; 3],
    at: usize,
}

unsafe extern "C" fn ticks_left(user: *mut c_void) -> u32 {
    // SAFETY: `user` is the `&mut Countdown` given to dfn_crowd_advance_until, alive during
    // the call, and nothing else touches it meanwhile.
    let c = unsafe { &mut *user.cast::<Countdown>() };
    let v = c.left.get(c.at).copied().unwrap_or(0);
    c.at += 1;
    v
}
