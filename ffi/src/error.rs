//! Status codes, the thread-local last-error message and the guard every export runs under.
//!
//! The message lives in a fixed per-thread buffer written through a small `fmt::Write`
//! adapter, so recording an error allocates nothing: error paths on the per-tick surface stay
//! allocation-free like the success paths.

use std::cell::RefCell;
use std::fmt::{self, Write as _};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Result of every fallible `dfn_*` call. `DFN_OK` is 0; every other value is an error, and the
/// call that returned it has recorded a message for `dfn_last_error_message` on the calling
/// thread. The type is a `uint32_t` in C, so its size does not depend on the compiler's enum
/// sizing; new codes may be added in later versions (treat unknown non-zero values as errors).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[allow(non_camel_case_types)]
pub enum dfn_status {
    /// Success.
    DFN_OK = 0,
    /// A required pointer argument is NULL.
    DFN_ERR_NULL = 1,
    /// An argument is out of its documented range (NaN or negative `dt`, a temperature outside
    /// `0..=10`, an index out of range, a misaligned pointer, a string that is not UTF-8...).
    DFN_ERR_INVALID_ARG = 2,
    /// A caller buffer is too small. For the string-copy functions `*written` then holds the
    /// buffer size needed (including the NUL).
    DFN_ERR_BUFFER_TOO_SMALL = 3,
    /// A model, rig or bone map file could not be read.
    DFN_ERR_IO = 4,
    /// Model bytes are invalid: truncated, corrupted (checksum, verified before the header is
    /// interpreted: a damaged header is reported as corruption), wrong magic, inconsistent
    /// layout, shapes or values; or a glTF rig or bone map is invalid or unusable.
    DFN_ERR_FORMAT = 5,
    /// No seed state with that index or name.
    DFN_ERR_UNKNOWN_SEED_STATE = 6,
    /// Caller data holds NaN, infinity or a zero-length quaternion.
    DFN_ERR_NON_FINITE = 7,
    /// Snapshot bytes were rejected (wrong length, magic, model, checksum or values); the
    /// character is unchanged.
    DFN_ERR_SNAPSHOT = 8,
    /// A bug in dfn: a Rust panic was caught at the C boundary. Only free the handles involved.
    DFN_ERR_PANIC = 9,
    /// The model file is intact (its checksum matches) but was written for a format version
    /// this library does not read.
    DFN_ERR_UNSUPPORTED_VERSION = 10,
    /// A rig cannot be driven: it lacks required humanoid bones (a quadruped, a prop, or
    /// unknown names: pass a bone map). The message lists the missing bones, then the joints.
    DFN_ERR_NOT_HUMANOID = 11,
}

/// Size in bytes, including the terminating NUL, of a buffer that holds any last-error message
/// in full. A longer message is cut when it is recorded, at a UTF-8 character boundary, and
/// ends with `...` (it is then exactly or nearly this size minus one).
pub const DFN_ERROR_MESSAGE_MAX: usize = 512;

const CAP: usize = DFN_ERROR_MESSAGE_MAX - 1;

const ELLIPSIS: &[u8] = b"...";

/// A message in a fixed buffer. Text past the capacity is dropped: the message is cut at a
/// character boundary so that `...` fits after it, and everything written later is ignored,
/// so the text is always a prefix of the full one followed by `...`.
pub(crate) struct Message {
    buf: [u8; CAP],
    /// Length of the text, without the `...` of a truncated message.
    len: usize,
    /// The text was cut; `buf[len..len + 3]` holds `...`.
    truncated: bool,
}

impl Message {
    const EMPTY: Message = Message {
        buf: [0; CAP],
        len: 0,
        truncated: false,
    };

    fn clear(&mut self) {
        self.len = 0;
        self.truncated = false;
    }

    /// The recorded bytes (valid UTF-8: only whole characters are stored), ending with `...`
    /// when the message was cut.
    pub(crate) fn bytes(&self) -> &[u8] {
        let end = if self.truncated {
            self.len + ELLIPSIS.len()
        } else {
            self.len
        };
        &self.buf[..end]
    }

    /// Cut the text to at most `CAP - 3` bytes at a character boundary and add `...`.
    fn truncate(&mut self) {
        let keep = floor_boundary(&self.buf[..self.len], CAP - ELLIPSIS.len());
        self.len = keep;
        self.buf[keep..keep + ELLIPSIS.len()].copy_from_slice(ELLIPSIS);
        self.truncated = true;
    }

    /// Insert the concatenation of `parts` in front of the message, cutting the end of the
    /// message where it no longer fits.
    fn prepend(&mut self, parts: &[&str]) {
        let p: usize = parts.iter().map(|s| s.len()).sum();
        if p + ELLIPSIS.len() > CAP {
            self.clear();
            for s in parts {
                let _ = self.write_str(s);
            }
            return;
        }
        let room = if self.truncated || p + self.len > CAP {
            CAP - ELLIPSIS.len() - p
        } else {
            CAP - p
        };
        let keep = floor_boundary(&self.buf[..self.len], room);
        let cut = self.truncated || keep < self.len;
        self.buf.copy_within(..keep, p);
        let mut at = 0;
        for s in parts {
            self.buf[at..at + s.len()].copy_from_slice(s.as_bytes());
            at += s.len();
        }
        self.len = p + keep;
        if cut {
            self.buf[self.len..self.len + ELLIPSIS.len()].copy_from_slice(ELLIPSIS);
            self.truncated = true;
        }
    }
}

/// Largest `n <= max` that does not split a UTF-8 character of `s` (which is valid UTF-8).
fn floor_boundary(s: &[u8], max: usize) -> usize {
    if max >= s.len() {
        return s.len();
    }
    let mut n = max;
    // Continuation bytes are 0b10xx_xxxx.
    while n > 0 && (s[n] & 0xC0) == 0x80 {
        n -= 1;
    }
    n
}

impl fmt::Write for Message {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        if self.truncated {
            return Ok(());
        }
        let room = CAP - self.len;
        if s.len() <= room {
            self.buf[self.len..self.len + s.len()].copy_from_slice(s.as_bytes());
            self.len += s.len();
            return Ok(());
        }
        // Does not fit: keep what fits before the `...`.
        let n = floor_boundary(s.as_bytes(), room.saturating_sub(ELLIPSIS.len()));
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        self.truncate();
        Ok(())
    }
}

thread_local! {
    // Const-initialised and without a destructor: no lazy allocation on first use by a thread.
    static LAST_ERROR: RefCell<Message> = const { RefCell::new(Message::EMPTY) };
}

/// Run `f` on this thread's last-error message (does nothing while the thread is exiting).
pub(crate) fn with_message<R>(f: impl FnOnce(&mut Message) -> R) -> Option<R> {
    LAST_ERROR
        .try_with(|m| m.try_borrow_mut().ok().map(|mut m| f(&mut m)))
        .ok()
        .flatten()
}

/// Replace this thread's last-error message.
pub(crate) fn record(args: fmt::Arguments<'_>) {
    with_message(|m| {
        m.clear();
        let _ = m.write_fmt(args);
    });
}

/// An error whose message is already recorded; carries the status to return.
#[derive(Debug)]
pub(crate) struct Failure(pub(crate) dfn_status);

/// Record a message and make the failure.
pub(crate) fn fail(status: dfn_status, args: fmt::Arguments<'_>) -> Failure {
    record(args);
    Failure(status)
}

/// The status of a runtime error.
pub(crate) fn status_of(e: &dfn_rt::Error) -> dfn_status {
    use dfn_rt::Error as E;
    match e {
        E::Model(m) => model_status(m),
        E::InvalidArgument(_) => dfn_status::DFN_ERR_INVALID_ARG,
        E::BufferTooSmall { .. } => dfn_status::DFN_ERR_BUFFER_TOO_SMALL,
        E::UnknownSeedState => dfn_status::DFN_ERR_UNKNOWN_SEED_STATE,
        E::NonFinite { .. } => dfn_status::DFN_ERR_NON_FINITE,
        E::PrefixTooLong { .. } => dfn_status::DFN_ERR_INVALID_ARG,
        E::Snapshot(_) | E::SnapshotLength { .. } => dfn_status::DFN_ERR_SNAPSHOT,
    }
}

/// The status of a model-loading error.
pub(crate) fn model_status(e: &dfn_rt::model::ModelError) -> dfn_status {
    use dfn_rt::model::ModelError as M;
    match e {
        M::Io(_) => dfn_status::DFN_ERR_IO,
        M::UnsupportedVersion { .. } => dfn_status::DFN_ERR_UNSUPPORTED_VERSION,
        _ => dfn_status::DFN_ERR_FORMAT,
    }
}

impl From<dfn_rt::Error> for Failure {
    fn from(e: dfn_rt::Error) -> Self {
        fail(status_of(&e), format_args!("{e}"))
    }
}

impl From<dfn_rt::model::ModelError> for Failure {
    fn from(e: dfn_rt::model::ModelError) -> Self {
        fail(model_status(&e), format_args!("{e}"))
    }
}

/// The body of every export: runs `f` under `catch_unwind`, turns its failure into a status
/// and prefixes the recorded message with the function's name. Allocation-free unless `f`
/// panics.
pub(crate) fn guard(name: &'static str, f: impl FnOnce() -> Result<(), Failure>) -> dfn_status {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => dfn_status::DFN_OK,
        Ok(Err(Failure(status))) => {
            with_message(|m| m.prepend(&[name, ": "]));
            status
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .copied()
                .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
                .unwrap_or("(no message)");
            record(format_args!(
                "{name}: panic (a bug in dfn; free this handle): {what}"
            ));
            dfn_status::DFN_ERR_PANIC
        }
    }
}

/// Copy `s` into the caller's C buffer under the string-copy rules of the header:
/// with room for `s` and a NUL, copy both and return the length of `s`; otherwise copy the
/// longest prefix that fits (cut at a UTF-8 boundary, NUL-terminated when `len > 0`) and return
/// `Err(needed)`, the buffer size needed including the NUL.
///
/// # Safety
/// `buf` must be valid for writes of `len` bytes.
pub(crate) unsafe fn copy_c_string(s: &[u8], buf: *mut u8, len: usize) -> Result<usize, usize> {
    let fits = s.len() < len;
    let n = if fits {
        s.len()
    } else {
        floor_boundary(s, len.saturating_sub(1))
    };
    if len > 0 {
        // SAFETY: the caller guarantees `buf` is writable for `len` bytes, and `n + 1 <= len`;
        // `s` is a Rust slice, which cannot overlap the caller's buffer we only write to.
        unsafe {
            std::ptr::copy_nonoverlapping(s.as_ptr(), buf, n);
            buf.add(n).write(0);
        }
    }
    if fits { Ok(s.len()) } else { Err(s.len() + 1) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text() -> String {
        with_message(|m| String::from_utf8(m.bytes().to_vec()).unwrap()).unwrap()
    }

    /// The text of a cut message without its `...`.
    fn cut(t: &str) -> &str {
        t.strip_suffix("...")
            .unwrap_or_else(|| panic!("{t:?} should end with ..."))
    }

    #[test]
    fn messages_are_cut_at_char_boundaries_with_an_ellipsis() {
        let long = "é".repeat(400); // 800 bytes
        record(format_args!("{long}"));
        let t = text();
        assert!(t.len() <= CAP && t.len() >= CAP - 1, "{}", t.len());
        assert!(long.starts_with(cut(&t)));
        // Nothing is appended after a cut.
        record(format_args!("{long}{}", "abc"));
        assert!(!cut(&text()).ends_with("abc"));
        // Cut inside a later piece, and in the middle of a multi-byte character.
        for pad in 0..4 {
            let head = "x".repeat(CAP - 5 - pad);
            record(format_args!("{head}{}", "日本語"));
            let t = text();
            assert!(t.len() <= CAP, "{}", t.len());
            let c = cut(&t);
            assert!(format!("{head}日本語").starts_with(c), "{pad}: {t:?}");
            assert!(c.len() >= CAP - 3 - 2, "{pad}: only {} bytes kept", c.len());
        }
        // A message of exactly CAP bytes is whole; one more byte cuts it.
        let exact = "y".repeat(CAP);
        record(format_args!("{exact}"));
        assert_eq!(text(), exact);
        record(format_args!("{exact}z"));
        assert_eq!(text(), format!("{}...", "y".repeat(CAP - 3)));
        // Pieces that fill the buffer exactly, then one more.
        record(format_args!("{}{}{}", "a".repeat(CAP - 1), "b", "c"));
        assert_eq!(text(), format!("{}...", "a".repeat(CAP - 3)));
        // Short messages are untouched.
        record(format_args!("all {} well", "is"));
        assert_eq!(text(), "all is well");
    }

    #[test]
    fn prepend_keeps_a_prefix() {
        record(format_args!("short"));
        with_message(|m| m.prepend(&["fn", ": "]));
        assert_eq!(text(), "fn: short");
        // A message that no longer fits after the prefix is cut and marked.
        let long = "x".repeat(600);
        record(format_args!("{long}"));
        with_message(|m| m.prepend(&["fn", ": "]));
        let t = text();
        assert_eq!(t.len(), CAP);
        assert!(t.starts_with("fn: xxx"));
        assert!(cut(&t).ends_with('x'));
        // A message that fits before but not after the prefix.
        let fits = "w".repeat(CAP - 1);
        record(format_args!("{fits}"));
        assert_eq!(text(), fits);
        with_message(|m| m.prepend(&["fn", ": "]));
        let t = text();
        assert_eq!(t, format!("fn: {}...", "w".repeat(CAP - 7)));
        // Exactly fitting with the prefix: whole.
        record(format_args!("{}", "v".repeat(CAP - 4)));
        with_message(|m| m.prepend(&["fn", ": "]));
        assert_eq!(text(), format!("fn: {}", "v".repeat(CAP - 4)));
        // Multi-byte characters at the cut.
        record(format_args!("{}", "é".repeat(300)));
        with_message(|m| m.prepend(&["f", ": "]));
        let t = text();
        assert!(t.starts_with("f: é") && t.len() <= CAP, "{}", t.len());
        assert!(cut(&t).ends_with('é'));
    }

    #[test]
    fn guard_turns_a_panic_into_a_status() {
        let s = guard("dfn_test", || panic!("boom"));
        assert_eq!(s, dfn_status::DFN_ERR_PANIC);
        let t = text();
        assert!(t.starts_with("dfn_test: panic"), "{t}");
        assert!(t.ends_with("boom"), "{t}");
        let s = guard("dfn_test", || {
            Err(fail(dfn_status::DFN_ERR_NULL, format_args!("x")))
        });
        assert_eq!(s, dfn_status::DFN_ERR_NULL);
        assert_eq!(text(), "dfn_test: x");
    }

    #[test]
    fn copy_rules() {
        let mut b = [0xAAu8; 8];
        // SAFETY: b is 8 writable bytes.
        unsafe {
            assert_eq!(copy_c_string(b"abc", b.as_mut_ptr(), 8), Ok(3));
            assert_eq!(&b[..4], b"abc\0");
            assert_eq!(copy_c_string(b"abcdefgh", b.as_mut_ptr(), 8), Err(9));
            assert_eq!(&b, b"abcdefg\0");
            assert_eq!(copy_c_string("aé".as_bytes(), b.as_mut_ptr(), 3), Err(4));
            assert_eq!(&b[..2], b"a\0");
            assert_eq!(copy_c_string(b"", b.as_mut_ptr(), 1), Ok(0));
            assert_eq!(b[0], 0);
            assert_eq!(copy_c_string(b"a", b.as_mut_ptr(), 0), Err(2));
        }
    }
}
