//! Biovision hierarchy (BVH) motion files: a reader that never panics and an exact writer.
//!
//! A BVH file has a `HIERARCHY` section (one `ROOT` joint with nested `JOINT`s and `End Site`s,
//! each with an `OFFSET` and, for joints, a `CHANNELS` list) followed by a `MOTION` section
//! (`Frames:`, `Frame Time:`, then one row of channel values per frame).
//!
//! * [`Bvh::parse`] / [`Bvh::load`] read a file. Any malformed input yields a [`BvhError`]
//!   carrying a [`BvhErrorKind`] and the 1-based line number; hostile headers are bounded by
//!   the caps [`MAX_DEPTH`], [`MAX_JOINTS`], [`MAX_FRAMES`], [`MAX_MOTION_VALUES`] and
//!   [`MAX_FILE_BYTES`], and allocation is driven by the data actually present, not by the
//!   declared sizes.
//! * The reader is whitespace tolerant (spaces, tabs, CRLF, blank lines, trailing spaces, a
//!   UTF-8 byte order mark); keywords and channel names are matched case-insensitively, joint
//!   names are any run of non-whitespace characters (e.g. `mixamorig:Hips`) and are kept
//!   verbatim. Motion values may be split across lines arbitrarily, but exactly
//!   `frames * channel_count()` finite values are required.
//! * [`Bvh`] implements [`Display`](std::fmt::Display), which writes the file (so
//!   `bvh.to_string()` is the writer). Floats are written with Rust's shortest round-trip
//!   formatting, so `Bvh::parse(&bvh.to_string())` gives back a `Bvh` bit-identical to `bvh`
//!   for any `Bvh` that came out of the reader (or that satisfies the same invariants).
//! * [`Bvh::local_rotation`] composes a joint's rotation channels in the listed order
//!   (intrinsic, degrees: `Zrotation Yrotation Xrotation` is `Rz * Ry * Rx`), and
//!   [`quat_to_euler_deg`] is its inverse, for writing generated poses.
//!
//! Only a single `ROOT` per file is supported; a second one is rejected with
//! [`BvhErrorKind::MultipleRoots`].

use std::collections::HashSet;
use std::fmt;
use std::io::Read;
use std::path::Path;

use glam::{DMat3, DQuat};

/// Deepest joint nesting accepted (the root has depth 1).
pub const MAX_DEPTH: usize = 256;
/// Largest number of joints (`ROOT` + `JOINT`s, not counting end sites) accepted.
pub const MAX_JOINTS: usize = 10_000;
/// Largest `Frames:` value accepted.
pub const MAX_FRAMES: usize = 100_000_000;
/// Largest `frames * channel_count()` accepted (2^27 values, 512 MiB of `f32`).
pub const MAX_MOTION_VALUES: usize = 1 << 27;
/// Largest file [`Bvh::load`] reads (1 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// Longest token excerpt stored in an error message (in bytes, cut at a char boundary).
const MAX_SNIPPET: usize = 48;

// ---------------------------------------------------------------------------------------------
// Channels
// ---------------------------------------------------------------------------------------------

/// One animated degree of freedom of a joint, as named in a `CHANNELS` line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along X (file units).
    Xposition,
    /// Translation along Y (file units).
    Yposition,
    /// Translation along Z (file units).
    Zposition,
    /// Rotation about X, degrees.
    Xrotation,
    /// Rotation about Y, degrees.
    Yrotation,
    /// Rotation about Z, degrees.
    Zrotation,
}

impl Channel {
    /// All six channels, positions first.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// The canonical BVH spelling (`"Xposition"`, ..., `"Zrotation"`).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Parses a channel name, ignoring ASCII case (`"Xrotation"`, `"XROTATION"`, ...).
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// True for the three translation channels.
    pub fn is_position(self) -> bool {
        matches!(
            self,
            Channel::Xposition | Channel::Yposition | Channel::Zposition
        )
    }

    /// True for the three rotation channels.
    pub fn is_rotation(self) -> bool {
        !self.is_position()
    }

    /// The axis the channel acts along or about: 0 = X, 1 = Y, 2 = Z.
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

// ---------------------------------------------------------------------------------------------
// Data types
// ---------------------------------------------------------------------------------------------

/// One `ROOT` or `JOINT` of the hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// The joint name exactly as written in the file (no whitespace, e.g. `mixamorig:Hips`).
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`] (always smaller than this joint's index);
    /// `None` for the root.
    pub parent: Option<usize>,
    /// `OFFSET`: the joint's position in its parent's frame (file units).
    pub offset: [f32; 3],
    /// `CHANNELS`: the animated channels, in file (= motion column) order; at most one of each.
    pub channels: Vec<Channel>,
    /// The `OFFSET` of this joint's `End Site`, if it has one.
    pub end_site: Option<[f32; 3]>,
}

/// A parsed BVH file: hierarchy plus motion.
///
/// Invariants of a `Bvh` returned by the reader: `joints[0]` is the only joint without a
/// parent, joints are in depth-first file order (parents before children), joint names are
/// unique and whitespace-free, every value is finite, `frame_time > 0`, and
/// `motion.len() == frames * channel_count()`. The accessors never panic even when a
/// hand-built `Bvh` breaks these invariants.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// All joints in depth-first file order (parents before children).
    pub joints: Vec<BvhJoint>,
    /// `Frame Time:` in seconds (finite, > 0).
    pub frame_time: f64,
    /// `Frames:`: the number of motion rows.
    pub frames: usize,
    /// Motion values, `frames` rows of [`channel_count`](Bvh::channel_count) values,
    /// row-major; within a row the columns follow the joints' channel lists in joint order.
    pub motion: Vec<f32>,
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// What went wrong while reading a BVH file.
#[derive(Debug)]
#[non_exhaustive]
pub enum BvhErrorKind {
    /// The file could not be opened or read.
    Io(std::io::Error),
    /// The file is larger than [`MAX_FILE_BYTES`].
    FileTooLarge {
        /// Size (at least) of the file in bytes.
        bytes: u64,
        /// The cap.
        limit: u64,
    },
    /// The file is not valid UTF-8.
    InvalidUtf8,
    /// The input ended while something was still expected.
    UnexpectedEof {
        /// What was expected.
        expected: &'static str,
    },
    /// A different token was expected.
    Expected {
        /// What was expected.
        expected: &'static str,
        /// The token found (possibly shortened).
        found: String,
    },
    /// A token that should be a number is not one.
    BadNumber {
        /// What the number is (e.g. `"OFFSET value"`, `"frame count"`).
        what: &'static str,
        /// The token found (possibly shortened).
        token: String,
    },
    /// A number is NaN, infinite, or overflows `f32`.
    NonFiniteValue {
        /// What the number is.
        what: &'static str,
        /// The token found (possibly shortened).
        token: String,
    },
    /// A `CHANNELS` entry is not one of the six channel names.
    UnknownChannel {
        /// The token found (possibly shortened).
        token: String,
    },
    /// A joint lists the same channel twice.
    DuplicateChannel {
        /// The joint.
        joint: String,
        /// The repeated channel.
        channel: Channel,
    },
    /// `CHANNELS n` with `n > 6`.
    TooManyJointChannels {
        /// The joint.
        joint: String,
        /// The declared count.
        declared: u64,
    },
    /// A joint has no `OFFSET`.
    MissingOffset {
        /// The joint.
        joint: String,
    },
    /// A joint has two `OFFSET`s, two `CHANNELS` lines or two `End Site`s.
    DuplicateStatement {
        /// The joint.
        joint: String,
        /// The repeated statement (`"OFFSET"`, `"CHANNELS"` or `"End Site"`).
        statement: &'static str,
    },
    /// Two joints share a name.
    DuplicateJointName {
        /// The name.
        name: String,
    },
    /// A second `ROOT` (multiple hierarchies are not supported).
    MultipleRoots,
    /// The hierarchy is not followed by a `MOTION` section.
    MissingMotion,
    /// Joints are nested deeper than [`MAX_DEPTH`].
    TooDeep {
        /// The cap.
        limit: usize,
    },
    /// More than [`MAX_JOINTS`] joints.
    TooManyJoints {
        /// The cap.
        limit: usize,
    },
    /// `Frames:` exceeds [`MAX_FRAMES`].
    TooManyFrames {
        /// The declared frame count.
        declared: u64,
        /// The cap.
        limit: usize,
    },
    /// `frames * channel_count()` exceeds [`MAX_MOTION_VALUES`].
    MotionTooLarge {
        /// The declared frame count.
        frames: usize,
        /// Channels per frame.
        channels: usize,
        /// The cap on their product.
        limit: usize,
    },
    /// `Frame Time:` is zero, negative, NaN or infinite.
    BadFrameTime {
        /// The value read.
        value: f64,
    },
    /// The motion rows are laid out one frame per line (as many non-empty lines as `Frames:`
    /// declares) but this line has the wrong number of values.
    FrameValueCount {
        /// 0-based frame (row) index.
        frame: usize,
        /// Expected values per row ([`Bvh::channel_count`]).
        expected: usize,
        /// Values found on the line.
        found: usize,
    },
    /// The motion section does not hold exactly `frames * channel_count()` values.
    FrameCountMismatch {
        /// `Frames:` as declared.
        declared_frames: usize,
        /// Values per frame.
        channels: usize,
        /// Values actually present.
        found_values: usize,
    },
}

impl fmt::Display for BvhErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use BvhErrorKind as K;
        match self {
            K::Io(e) => write!(f, "I/O error: {e}"),
            K::FileTooLarge { bytes, limit } => {
                write!(f, "file too large ({bytes} bytes, limit {limit})")
            }
            K::InvalidUtf8 => write!(f, "file is not valid UTF-8 text"),
            K::UnexpectedEof { expected } => {
                write!(f, "unexpected end of file, expected {expected}")
            }
            K::Expected { expected, found } => write!(f, "expected {expected}, found `{found}`"),
            K::BadNumber { what, token } => write!(f, "bad {what}: `{token}` is not a number"),
            K::NonFiniteValue { what, token } => {
                write!(f, "bad {what}: `{token}` is not a finite f32")
            }
            K::UnknownChannel { token } => write!(
                f,
                "unknown channel `{token}` (expected X/Y/Z followed by position or rotation)"
            ),
            K::DuplicateChannel { joint, channel } => {
                write!(f, "joint `{joint}` lists channel {channel} twice")
            }
            K::TooManyJointChannels { joint, declared } => {
                write!(
                    f,
                    "joint `{joint}` declares {declared} channels (at most 6)"
                )
            }
            K::MissingOffset { joint } => write!(f, "joint `{joint}` has no OFFSET"),
            K::DuplicateStatement { joint, statement } => {
                write!(f, "joint `{joint}` has more than one {statement}")
            }
            K::DuplicateJointName { name } => write!(f, "duplicate joint name `{name}`"),
            K::MultipleRoots => write!(
                f,
                "more than one ROOT: multiple hierarchies in one file are not supported"
            ),
            K::MissingMotion => write!(f, "missing MOTION section after the hierarchy"),
            K::TooDeep { limit } => write!(f, "joints nested deeper than {limit} levels"),
            K::TooManyJoints { limit } => write!(f, "more than {limit} joints"),
            K::TooManyFrames { declared, limit } => {
                write!(f, "Frames: {declared} exceeds the limit of {limit}")
            }
            K::MotionTooLarge {
                frames,
                channels,
                limit,
            } => write!(
                f,
                "{frames} frames x {channels} channels exceeds the limit of {limit} values"
            ),
            K::BadFrameTime { value } => {
                write!(f, "Frame Time must be finite and > 0, got {value}")
            }
            K::FrameValueCount {
                frame,
                expected,
                found,
            } => write!(
                f,
                "frame {frame} has {found} values, expected {expected} (one per channel)"
            ),
            K::FrameCountMismatch {
                declared_frames,
                channels,
                found_values,
            } => {
                let expected = declared_frames.saturating_mul(*channels);
                write!(
                    f,
                    "Frames: {declared_frames} with {channels} channels needs {expected} motion \
                     values, found {found_values}"
                )?;
                if *channels > 0 {
                    let (whole, rest) = (found_values / channels, found_values % channels);
                    write!(f, " ({whole} frames")?;
                    if rest > 0 {
                        write!(f, " + {rest} values")?;
                    }
                    write!(f, ")")?;
                }
                Ok(())
            }
        }
    }
}

/// Error from [`Bvh::parse`], [`Bvh::load`] or [`Bvh::save`]: a [`BvhErrorKind`] and where.
#[derive(Debug)]
pub struct BvhError {
    /// What went wrong.
    pub kind: BvhErrorKind,
    /// 1-based line number in the file; `None` for errors not tied to a line (I/O, file size).
    pub line: Option<usize>,
}

impl BvhError {
    fn at(line: usize, kind: BvhErrorKind) -> BvhError {
        BvhError {
            kind,
            line: Some(line.max(1)),
        }
    }
}

impl fmt::Display for BvhError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "BVH line {line}: {}", self.kind),
            None => write!(f, "BVH: {}", self.kind),
        }
    }
}

impl std::error::Error for BvhError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            BvhErrorKind::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl From<std::io::Error> for BvhError {
    fn from(e: std::io::Error) -> BvhError {
        BvhError {
            kind: BvhErrorKind::Io(e),
            line: None,
        }
    }
}

/// A token shortened for an error message.
fn snippet(s: &str) -> String {
    if s.len() <= MAX_SNIPPET {
        return s.to_owned();
    }
    let mut end = MAX_SNIPPET;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &s[..end])
}

// ---------------------------------------------------------------------------------------------
// Lexer
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy)]
struct Tok<'a> {
    s: &'a str,
    line: usize,
}

/// Splits the text into whitespace-separated tokens, tracking 1-based line numbers.
struct Lexer<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
    /// Line of the most recent token (where end-of-file errors are reported).
    last_line: usize,
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r' | 0x0b | 0x0c)
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Lexer<'a> {
        Lexer {
            text,
            pos: 0,
            line: 1,
            last_line: 1,
        }
    }

    fn next(&mut self) -> Option<Tok<'a>> {
        let bytes = self.text.as_bytes();
        while let Some(&b) = bytes.get(self.pos) {
            if b == b'\n' {
                self.line += 1;
            } else if !is_space(b) {
                break;
            }
            self.pos += 1;
        }
        let start = self.pos;
        while let Some(&b) = bytes.get(self.pos) {
            if is_space(b) {
                break;
            }
            self.pos += 1;
        }
        if start == self.pos {
            return None;
        }
        self.last_line = self.line;
        // Splitting at ASCII bytes always lands on char boundaries; `get` keeps this panic-free.
        let s = self.text.get(start..self.pos)?;
        Some(Tok { s, line: self.line })
    }

    fn eof(&self, expected: &'static str) -> BvhError {
        BvhError::at(self.last_line, BvhErrorKind::UnexpectedEof { expected })
    }

    /// The next token, or an end-of-file error naming `expected`.
    fn need(&mut self, expected: &'static str) -> Result<Tok<'a>, BvhError> {
        self.next().ok_or_else(|| self.eof(expected))
    }

    /// Consumes a token equal (ignoring ASCII case) to `word`.
    fn keyword(&mut self, word: &str, expected: &'static str) -> Result<Tok<'a>, BvhError> {
        let t = self.need(expected)?;
        if t.s.eq_ignore_ascii_case(word) {
            Ok(t)
        } else {
            Err(unexpected(t, expected))
        }
    }

    /// Reads `label: value` where the label is `words` (the last one without its colon) and
    /// the colon may be attached to the label, stand alone, or be attached to the value.
    fn labeled_value(
        &mut self,
        words: &[&str],
        expected: &'static str,
    ) -> Result<Tok<'a>, BvhError> {
        let Some((last, init)) = words.split_last() else {
            return Err(self.eof(expected));
        };
        for w in init {
            self.keyword(w, expected)?;
        }
        let t = self.need(expected)?;
        let n = last.len();
        let head_matches = t.s.get(..n).is_some_and(|h| h.eq_ignore_ascii_case(last));
        if !head_matches {
            return Err(unexpected(t, expected));
        }
        let rest = t.s.get(n..).unwrap_or("");
        let after_colon = if rest.is_empty() {
            // `Frames : 10` or `Frames :10`.
            let c = self.need(expected)?;
            match c.s.strip_prefix(':') {
                Some(r) => Tok { s: r, line: c.line },
                None => return Err(unexpected(c, expected)),
            }
        } else {
            match rest.strip_prefix(':') {
                Some(r) => Tok { s: r, line: t.line },
                None => return Err(unexpected(t, expected)),
            }
        };
        if after_colon.s.is_empty() {
            self.need(expected)
        } else {
            Ok(after_colon)
        }
    }
}

fn unexpected(t: Tok<'_>, expected: &'static str) -> BvhError {
    BvhError::at(
        t.line,
        BvhErrorKind::Expected {
            expected,
            found: snippet(t.s),
        },
    )
}

fn parse_f32(t: Tok<'_>, what: &'static str) -> Result<f32, BvhError> {
    match t.s.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(BvhError::at(
            t.line,
            BvhErrorKind::NonFiniteValue {
                what,
                token: snippet(t.s),
            },
        )),
        Err(_) => Err(BvhError::at(
            t.line,
            BvhErrorKind::BadNumber {
                what,
                token: snippet(t.s),
            },
        )),
    }
}

fn parse_u64(t: Tok<'_>, what: &'static str) -> Result<u64, BvhError> {
    t.s.parse::<u64>().map_err(|_| {
        BvhError::at(
            t.line,
            BvhErrorKind::BadNumber {
                what,
                token: snippet(t.s),
            },
        )
    })
}

fn parse_vec3(lx: &mut Lexer<'_>, what: &'static str) -> Result<[f32; 3], BvhError> {
    let mut v = [0.0f32; 3];
    for c in &mut v {
        *c = parse_f32(lx.need(what)?, what)?;
    }
    Ok(v)
}

// ---------------------------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------------------------

/// A joint whose `{ ... }` block is still open.
struct Open {
    joint: usize,
    has_offset: bool,
    has_channels: bool,
    /// A child `JOINT` or `End Site` has been seen (no more OFFSET / CHANNELS allowed).
    has_children: bool,
}

const JOINT_BODY: &str = "OFFSET, CHANNELS, JOINT, End Site or '}'";
const JOINT_TAIL: &str = "JOINT, End Site or '}' (OFFSET and CHANNELS must precede child joints)";

/// Reads `name {` after `ROOT` / `JOINT` (on `keyword_line`) and opens the joint.
fn open_joint<'a>(
    lx: &mut Lexer<'a>,
    joints: &mut Vec<BvhJoint>,
    names: &mut HashSet<&'a str>,
    stack: &mut Vec<Open>,
    keyword_line: usize,
) -> Result<(), BvhError> {
    let name = lx.need("joint name")?;
    if name.s == "{" || name.s == "}" {
        return Err(unexpected(name, "joint name"));
    }
    if stack.len() >= MAX_DEPTH {
        return Err(BvhError::at(
            keyword_line,
            BvhErrorKind::TooDeep { limit: MAX_DEPTH },
        ));
    }
    if joints.len() >= MAX_JOINTS {
        return Err(BvhError::at(
            keyword_line,
            BvhErrorKind::TooManyJoints { limit: MAX_JOINTS },
        ));
    }
    if !names.insert(name.s) {
        return Err(BvhError::at(
            name.line,
            BvhErrorKind::DuplicateJointName {
                name: snippet(name.s),
            },
        ));
    }
    lx.keyword("{", "'{'")?;
    let parent = stack.last().map(|o| o.joint);
    if let Some(p) = stack.last_mut() {
        p.has_children = true;
    }
    stack.push(Open {
        joint: joints.len(),
        has_offset: false,
        has_channels: false,
        has_children: false,
    });
    joints.push(BvhJoint {
        name: name.s.to_owned(),
        parent,
        offset: [0.0; 3],
        channels: Vec::new(),
        end_site: None,
    });
    Ok(())
}

fn parse_hierarchy(lx: &mut Lexer<'_>) -> Result<Vec<BvhJoint>, BvhError> {
    lx.keyword("HIERARCHY", "HIERARCHY")?;
    lx.keyword("ROOT", "ROOT")?;

    let mut joints: Vec<BvhJoint> = Vec::new();
    let mut names: HashSet<&str> = HashSet::new();
    let mut stack: Vec<Open> = Vec::new();

    let first_line = lx.last_line;
    open_joint(lx, &mut joints, &mut names, &mut stack, first_line)?;

    while let Some(top) = stack.last_mut() {
        let Some(joint) = joints.get_mut(top.joint) else {
            break; // unreachable: `top.joint` always indexes `joints`
        };
        let t = lx.need("'}' closing a joint")?;
        let word = t.s;
        let before_children = |top: &Open| {
            if top.has_children {
                Err(unexpected(t, JOINT_TAIL))
            } else {
                Ok(())
            }
        };
        let duplicate = |statement: &'static str| {
            BvhError::at(
                t.line,
                BvhErrorKind::DuplicateStatement {
                    joint: snippet(&joint.name),
                    statement,
                },
            )
        };
        if word.eq_ignore_ascii_case("OFFSET") {
            before_children(top)?;
            if top.has_offset {
                return Err(duplicate("OFFSET"));
            }
            joint.offset = parse_vec3(lx, "OFFSET value")?;
            top.has_offset = true;
        } else if word.eq_ignore_ascii_case("CHANNELS") {
            before_children(top)?;
            if top.has_channels {
                return Err(duplicate("CHANNELS"));
            }
            let n_tok = lx.need("channel count")?;
            let n = parse_u64(n_tok, "channel count")?;
            if n > 6 {
                return Err(BvhError::at(
                    n_tok.line,
                    BvhErrorKind::TooManyJointChannels {
                        joint: snippet(&joint.name),
                        declared: n,
                    },
                ));
            }
            let mut channels = Vec::with_capacity(6);
            for _ in 0..n {
                let c = lx.need("channel name")?;
                let Some(ch) = Channel::from_name(c.s) else {
                    return Err(BvhError::at(
                        c.line,
                        BvhErrorKind::UnknownChannel {
                            token: snippet(c.s),
                        },
                    ));
                };
                if channels.contains(&ch) {
                    return Err(BvhError::at(
                        c.line,
                        BvhErrorKind::DuplicateChannel {
                            joint: snippet(&joint.name),
                            channel: ch,
                        },
                    ));
                }
                channels.push(ch);
            }
            joint.channels = channels;
            top.has_channels = true;
        } else if word.eq_ignore_ascii_case("End") {
            lx.keyword("Site", "'Site' after 'End'")?;
            if joint.end_site.is_some() {
                return Err(duplicate("End Site"));
            }
            top.has_children = true;
            lx.keyword("{", "'{'")?;
            lx.keyword("OFFSET", "OFFSET in End Site")?;
            joint.end_site = Some(parse_vec3(lx, "OFFSET value")?);
            lx.keyword("}", "'}' closing End Site")?;
        } else if word.eq_ignore_ascii_case("JOINT") {
            open_joint(lx, &mut joints, &mut names, &mut stack, t.line)?;
        } else if word == "}" {
            if !top.has_offset {
                return Err(BvhError::at(
                    t.line,
                    BvhErrorKind::MissingOffset {
                        joint: snippet(&joint.name),
                    },
                ));
            }
            stack.pop();
        } else {
            let expected = if top.has_children {
                JOINT_TAIL
            } else {
                JOINT_BODY
            };
            return Err(unexpected(t, expected));
        }
    }
    Ok(joints)
}

/// Reads the motion values after `Frame Time:`; `expected = frames * channels`.
fn parse_motion(
    lx: &mut Lexer<'_>,
    frames: usize,
    channels: usize,
    expected: usize,
) -> Result<Vec<f32>, BvhError> {
    // Allocate for what the text can actually hold (every value takes at least two bytes
    // including its separator), never just for what the header claims.
    let remaining = lx.text.len().saturating_sub(lx.pos);
    let mut motion = Vec::with_capacity(expected.min(remaining / 2 + 1));
    let mut found = 0usize;
    let mut first_extra_line: Option<usize> = None;
    // Line-structure bookkeeping, for a precise error when one frame line is short or long.
    let mut cur_line = 0usize;
    let mut cur_count = 0usize;
    let mut lines = 0usize;
    let mut first_bad: Option<(usize, usize, usize)> = None; // (line, frame, count)
    let mut end_line = |cur_line: usize, cur_count: usize, lines: &mut usize| {
        if cur_count > 0 {
            if cur_count != channels && first_bad.is_none() {
                first_bad = Some((cur_line, *lines, cur_count));
            }
            *lines += 1;
        }
    };
    while let Some(t) = lx.next() {
        if t.line != cur_line {
            end_line(cur_line, cur_count, &mut lines);
            cur_line = t.line;
            cur_count = 0;
        }
        let v = parse_f32(t, "motion value")?;
        cur_count += 1;
        found += 1;
        if found <= expected {
            motion.push(v);
        } else if first_extra_line.is_none() {
            first_extra_line = Some(t.line);
        }
    }
    end_line(cur_line, cur_count, &mut lines);
    if found == expected {
        return Ok(motion);
    }
    if lines == frames
        && let Some((line, frame, count)) = first_bad
    {
        return Err(BvhError::at(
            line,
            BvhErrorKind::FrameValueCount {
                frame,
                expected: channels,
                found: count,
            },
        ));
    }
    Err(BvhError::at(
        first_extra_line.unwrap_or(lx.last_line),
        BvhErrorKind::FrameCountMismatch {
            declared_frames: frames,
            channels,
            found_values: found,
        },
    ))
}

fn parse_text(text: &str) -> Result<Bvh, BvhError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lx = Lexer::new(text);
    let joints = parse_hierarchy(&mut lx)?;

    match lx.next() {
        None => return Err(BvhError::at(lx.last_line, BvhErrorKind::MissingMotion)),
        Some(t) if t.s.eq_ignore_ascii_case("MOTION") => {}
        Some(t) if t.s.eq_ignore_ascii_case("ROOT") => {
            return Err(BvhError::at(t.line, BvhErrorKind::MultipleRoots));
        }
        Some(t) => return Err(unexpected(t, "MOTION")),
    }

    let frames_tok = lx.labeled_value(&["Frames"], "'Frames:' and the frame count")?;
    let declared = parse_u64(frames_tok, "frame count")?;
    let frames = match usize::try_from(declared) {
        Ok(f) if f <= MAX_FRAMES => f,
        _ => {
            return Err(BvhError::at(
                frames_tok.line,
                BvhErrorKind::TooManyFrames {
                    declared,
                    limit: MAX_FRAMES,
                },
            ));
        }
    };

    let ft_tok = lx.labeled_value(&["Frame", "Time"], "'Frame Time:' and the frame time")?;
    let frame_time = match ft_tok.s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => v,
        Ok(value) => {
            return Err(BvhError::at(
                ft_tok.line,
                BvhErrorKind::BadFrameTime { value },
            ));
        }
        Err(_) => {
            return Err(BvhError::at(
                ft_tok.line,
                BvhErrorKind::BadNumber {
                    what: "frame time",
                    token: snippet(ft_tok.s),
                },
            ));
        }
    };

    let channels: usize = joints.iter().map(|j| j.channels.len()).sum();
    let expected = match frames.checked_mul(channels) {
        Some(n) if n <= MAX_MOTION_VALUES => n,
        _ => {
            return Err(BvhError::at(
                frames_tok.line,
                BvhErrorKind::MotionTooLarge {
                    frames,
                    channels,
                    limit: MAX_MOTION_VALUES,
                },
            ));
        }
    };
    let motion = parse_motion(&mut lx, frames, channels, expected)?;
    Ok(Bvh {
        joints,
        frame_time,
        frames,
        motion,
    })
}

// ---------------------------------------------------------------------------------------------
// Bvh API
// ---------------------------------------------------------------------------------------------

fn axis_quat(axis: usize, radians: f64) -> DQuat {
    match axis {
        0 => DQuat::from_rotation_x(radians),
        1 => DQuat::from_rotation_y(radians),
        _ => DQuat::from_rotation_z(radians),
    }
}

impl Bvh {
    /// Parses BVH text. Never panics; any malformed input gives a [`BvhError`].
    pub fn parse(text: &str) -> Result<Bvh, BvhError> {
        parse_text(text)
    }

    /// Reads and parses a BVH file (at most [`MAX_FILE_BYTES`]). I/O failures are reported as
    /// [`BvhErrorKind::Io`], non-UTF-8 content as [`BvhErrorKind::InvalidUtf8`].
    pub fn load(path: &Path) -> Result<Bvh, BvhError> {
        let file = std::fs::File::open(path)?;
        let mut bytes = Vec::new();
        file.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes)?;
        let len = bytes.len() as u64;
        if len > MAX_FILE_BYTES {
            return Err(BvhError {
                kind: BvhErrorKind::FileTooLarge {
                    bytes: len,
                    limit: MAX_FILE_BYTES,
                },
                line: None,
            });
        }
        match std::str::from_utf8(&bytes) {
            Ok(text) => Bvh::parse(text),
            Err(e) => {
                let valid = bytes.get(..e.valid_up_to()).unwrap_or(&[]);
                let line = 1 + valid.iter().filter(|&&b| b == b'\n').count();
                Err(BvhError::at(line, BvhErrorKind::InvalidUtf8))
            }
        }
    }

    /// Writes the file (the [`Display`](fmt::Display) output) to `path`.
    pub fn save(&self, path: &Path) -> Result<(), BvhError> {
        std::fs::write(path, self.to_string())?;
        Ok(())
    }

    /// Motion values per frame: the total number of channels over all joints.
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// The first motion column of `joint` (its channels occupy the next
    /// `joints[joint].channels.len()` columns). For an out-of-range joint this is
    /// [`channel_count`](Bvh::channel_count).
    pub fn channel_offset(&self, joint: usize) -> usize {
        self.joints
            .iter()
            .take(joint)
            .map(|j| j.channels.len())
            .sum()
    }

    /// Index of the joint named `name` (exact, case-sensitive match).
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The motion row of `frame` (`channel_count()` values), or `None` when out of range.
    pub fn frame(&self, frame: usize) -> Option<&[f32]> {
        if frame >= self.frames {
            return None;
        }
        let cc = self.channel_count();
        let start = frame.checked_mul(cc)?;
        self.motion.get(start..start.checked_add(cc)?)
    }

    /// The values of `joint`'s channels at `frame`, paired with their channels; empty when
    /// either index is out of range.
    fn joint_values(&self, frame: usize, joint: usize) -> impl Iterator<Item = (Channel, f32)> {
        let channels = self.joints.get(joint).map_or(&[][..], |j| &j.channels[..]);
        let start = self.channel_offset(joint);
        let row = self
            .frame(frame)
            .and_then(|r| r.get(start..start.saturating_add(channels.len())))
            .unwrap_or(&[]);
        channels.iter().copied().zip(row.iter().copied())
    }

    /// Local rotation of `joint` at `frame` as a unit quaternion `[x, y, z, w]`, composing the
    /// rotation channels in the order they are listed: for `Zrotation Yrotation Xrotation`,
    /// `R = Rz * Ry * Rx` (intrinsic, the standard BVH convention), angles in degrees.
    /// Identity when the joint has no rotation channels or `frame` / `joint` is out of range.
    pub fn local_rotation(&self, frame: usize, joint: usize) -> [f32; 4] {
        let mut q = DQuat::IDENTITY;
        for (ch, v) in self.joint_values(frame, joint) {
            if ch.is_rotation() {
                q *= axis_quat(ch.axis(), f64::from(v).to_radians());
            }
        }
        let len = q.length();
        if !(len.is_finite() && len > 0.0) {
            return [0.0, 0.0, 0.0, 1.0]; // only reachable with non-finite hand-built motion
        }
        let q = q / len;
        [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
    }

    /// Local translation of `joint` at `frame`: the `OFFSET`, with each component that has a
    /// position channel replaced by that channel's value (standard for the root). The plain
    /// offset when `frame` is out of range; zero when `joint` is.
    pub fn local_translation(&self, frame: usize, joint: usize) -> [f32; 3] {
        let Some(j) = self.joints.get(joint) else {
            return [0.0; 3];
        };
        let mut t = j.offset;
        for (ch, v) in self.joint_values(frame, joint) {
            if ch.is_position()
                && let Some(c) = t.get_mut(ch.axis())
            {
                *c = v;
            }
        }
        t
    }

    /// Frames per second (`1 / frame_time`).
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Duration in seconds: `frames * frame_time`.
    pub fn duration(&self) -> f64 {
        self.frames as f64 * self.frame_time
    }
}

impl std::str::FromStr for Bvh {
    type Err = BvhError;

    fn from_str(s: &str) -> Result<Bvh, BvhError> {
        Bvh::parse(s)
    }
}

// ---------------------------------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------------------------------

fn indent(f: &mut fmt::Formatter<'_>, depth: usize) -> fmt::Result {
    for _ in 0..depth {
        f.write_str("\t")?;
    }
    Ok(())
}

fn write_vec3(f: &mut fmt::Formatter<'_>, v: [f32; 3]) -> fmt::Result {
    write!(f, "{} {} {}", v[0], v[1], v[2])
}

/// Closes the innermost open joint block (writing its end site first).
fn close_joint(f: &mut fmt::Formatter<'_>, bvh: &Bvh, stack: &mut Vec<usize>) -> fmt::Result {
    let Some(idx) = stack.pop() else {
        return Ok(());
    };
    let depth = stack.len();
    if let Some(end) = bvh.joints.get(idx).and_then(|j| j.end_site) {
        indent(f, depth + 1)?;
        f.write_str("End Site\n")?;
        indent(f, depth + 1)?;
        f.write_str("{\n")?;
        indent(f, depth + 2)?;
        f.write_str("OFFSET ")?;
        write_vec3(f, end)?;
        f.write_str("\n")?;
        indent(f, depth + 1)?;
        f.write_str("}\n")?;
    }
    indent(f, depth)?;
    f.write_str("}\n")
}

/// Writes the BVH file. Floats use shortest round-trip formatting, so parsing the output
/// reproduces the `Bvh` exactly. Joints are written in vector order, nested according to their
/// parents; the output only parses back when the `Bvh` satisfies the reader's invariants
/// (finite values, whitespace-free unique names, depth-first order, `frame_time > 0`, ...).
impl fmt::Display for Bvh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("HIERARCHY\n")?;
        let mut stack: Vec<usize> = Vec::new();
        for (idx, joint) in self.joints.iter().enumerate() {
            match joint.parent {
                Some(p) if stack.contains(&p) => {
                    while stack.last() != Some(&p) {
                        close_joint(f, self, &mut stack)?;
                    }
                }
                _ => {
                    while !stack.is_empty() {
                        close_joint(f, self, &mut stack)?;
                    }
                }
            }
            let depth = stack.len();
            indent(f, depth)?;
            f.write_str(if depth == 0 { "ROOT " } else { "JOINT " })?;
            f.write_str(&joint.name)?;
            f.write_str("\n")?;
            indent(f, depth)?;
            f.write_str("{\n")?;
            indent(f, depth + 1)?;
            f.write_str("OFFSET ")?;
            write_vec3(f, joint.offset)?;
            f.write_str("\n")?;
            indent(f, depth + 1)?;
            write!(f, "CHANNELS {}", joint.channels.len())?;
            for c in &joint.channels {
                write!(f, " {c}")?;
            }
            f.write_str("\n")?;
            stack.push(idx);
        }
        while !stack.is_empty() {
            close_joint(f, self, &mut stack)?;
        }
        f.write_str("MOTION\n")?;
        writeln!(f, "Frames: {}", self.frames)?;
        writeln!(f, "Frame Time: {}", self.frame_time)?;
        let cc = self.channel_count();
        if cc > 0 {
            for row in self.motion.chunks(cc).take(self.frames) {
                for (i, v) in row.iter().enumerate() {
                    if i > 0 {
                        f.write_str(" ")?;
                    }
                    write!(f, "{v}")?;
                }
                f.write_str("\n")?;
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Euler decomposition
// ---------------------------------------------------------------------------------------------

/// The axes of a rotation order, if it is a permutation of the three rotation channels.
fn rotation_axes(order: [Channel; 3]) -> Option<[usize; 3]> {
    let [a, b, c] = order;
    if !(a.is_rotation() && b.is_rotation() && c.is_rotation()) {
        return None;
    }
    let axes = [a.axis(), b.axis(), c.axis()];
    if axes[0] == axes[1] || axes[1] == axes[2] || axes[0] == axes[2] {
        return None;
    }
    Some(axes)
}

/// Euler angles in degrees, one per channel of `order`, that reproduce the quaternion `q`
/// (`[x, y, z, w]`, normalised internally) under [`Bvh::local_rotation`]'s convention:
/// `R = R(order[0], a[0]) * R(order[1], a[1]) * R(order[2], a[2])`. This is what to write to a
/// joint whose `CHANNELS` list these three rotations in this order.
///
/// Works for all six orders (XYZ, XZY, YXZ, YZX, ZXY, ZYX). The first and last angles are in
/// `(-180, 180]`, the middle one in `[-90, 90]`; at gimbal lock (middle angle ±90°) the split
/// between the first and last angle is arbitrary but the composed rotation is still exact and
/// no NaN is produced. Returns `[0, 0, 0]` when `order` is not a permutation of the three
/// rotation channels or `q` is zero or not finite.
pub fn quat_to_euler_deg(q: [f32; 4], order: [Channel; 3]) -> [f32; 3] {
    let Some([i, j, k]) = rotation_axes(order) else {
        return [0.0; 3];
    };
    let q = DQuat::from_xyzw(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    );
    let len = q.length();
    if !(len.is_finite() && len > 0.0) {
        return [0.0; 3];
    }
    let q = q / len;
    let m = DMat3::from_quat(q);
    // r(row, col) of the rotation matrix (glam matrices are column-major).
    let r = |row: usize, col: usize| m.col(col)[row];
    // +1 for the cyclic orders XYZ, YZX, ZXY; -1 for the others.
    let s = if j == (i + 1) % 3 { 1.0 } else { -1.0 };

    let sb = (s * r(i, k)).clamp(-1.0, 1.0);
    let cb = r(i, i).hypot(r(i, j));
    let beta = sb.atan2(cb);
    let alpha = if cb > 1e-9 {
        (-s * r(j, k)).atan2(r(k, k))
    } else {
        // Gimbal lock: only alpha ± gamma is determined; put it all into alpha.
        (s * r(k, j)).atan2(r(j, j))
    };
    // The last angle from the residual rotation, so the three always compose back to `q`.
    let rest = (axis_quat(i, alpha) * axis_quat(j, beta)).conjugate() * q;
    let rk = match k {
        0 => rest.x,
        1 => rest.y,
        _ => rest.z,
    };
    let mut gamma = 2.0 * rk.atan2(rest.w);
    if gamma > std::f64::consts::PI {
        gamma -= std::f64::consts::TAU;
    } else if gamma <= -std::f64::consts::PI {
        gamma += std::f64::consts::TAU;
    }
    [
        alpha.to_degrees() as f32,
        beta.to_degrees() as f32,
        gamma.to_degrees() as f32,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    const SMALL: &str = "HIERARCHY
ROOT mixamorig:Hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
  JOINT LeftLeg
  {
    OFFSET 3 -1 0.5
    CHANNELS 3 Xrotation Yrotation Zrotation
    JOINT LeftFoot
    {
      OFFSET 0 -8 0
      CHANNELS 0
      End Site
      {
        OFFSET 0 0 2
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
10 90 -5 30 0 0 0 0 45 0 90 0
11 91 -4 0 45 0 10 20 30 -10 -20 -30
";

    /// SplitMix64: a tiny deterministic generator for the randomized tests.
    struct Rng(u64);

    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n.max(1) as u64) as usize
        }
        fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let u = self.unit().max(1e-300);
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.unit()).cos()
        }
        fn quat(&mut self) -> [f32; 4] {
            loop {
                let v = [self.normal(), self.normal(), self.normal(), self.normal()];
                let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                if n > 1e-6 {
                    return v.map(|x| (x / n) as f32);
                }
            }
        }
    }

    fn parse_err(text: &str) -> BvhError {
        match Bvh::parse(text) {
            Ok(b) => panic!("expected an error, parsed {b:?} from:\n{text}"),
            Err(e) => e,
        }
    }

    /// One root joint `A` with the given `CHANNELS` tail and the given motion section tail.
    /// Lines: 7 = MOTION, 8 = Frames, 9 = Frame Time, 10.. = rows.
    fn one_joint(channels: &str, motion: &str) -> String {
        format!("HIERARCHY\nROOT A\n{{\nOFFSET 0 0 0\nCHANNELS {channels}\n}}\nMOTION\n{motion}")
    }

    fn quat_close(a: [f32; 4], b: Quat, tol: f32) -> bool {
        let a = Quat::from_array(a);
        a.dot(b).abs() > 1.0 - tol || (a - b).length() < tol || (a + b).length() < tol
    }

    fn bits_equal(a: &Bvh, b: &Bvh) -> bool {
        let v3 =
            |x: &[f32; 3], y: &[f32; 3]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
        a == b
            && a.frame_time.to_bits() == b.frame_time.to_bits()
            && a.motion
                .iter()
                .zip(&b.motion)
                .all(|(p, q)| p.to_bits() == q.to_bits())
            && a.joints.iter().zip(&b.joints).all(|(p, q)| {
                v3(&p.offset, &q.offset)
                    && match (&p.end_site, &q.end_site) {
                        (Some(x), Some(y)) => v3(x, y),
                        (None, None) => true,
                        _ => false,
                    }
            })
    }

    #[test]
    fn parses_small_file() {
        let b = Bvh::parse(SMALL).unwrap();
        let names: Vec<&str> = b.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["mixamorig:Hips", "Spine", "LeftLeg", "LeftFoot"]);
        let parents: Vec<Option<usize>> = b.joints.iter().map(|j| j.parent).collect();
        assert_eq!(parents, [None, Some(0), Some(0), Some(2)]);
        assert_eq!(b.joints[0].offset, [1.0, 2.0, 3.0]);
        assert_eq!(b.joints[2].offset, [3.0, -1.0, 0.5]);
        assert_eq!(b.joints[0].end_site, None);
        assert_eq!(b.joints[1].end_site, Some([0.0, 5.0, 0.0]));
        assert_eq!(b.joints[3].end_site, Some([0.0, 0.0, 2.0]));
        use Channel::*;
        assert_eq!(
            b.joints[0].channels,
            [
                Xposition, Yposition, Zposition, Zrotation, Yrotation, Xrotation
            ]
        );
        assert_eq!(b.joints[1].channels, [Zrotation, Xrotation, Yrotation]);
        assert!(b.joints[3].channels.is_empty());
        assert_eq!(b.frames, 2);
        assert_eq!(b.frame_time, 0.0333333);
        assert!((b.fps() - 30.00003).abs() < 1e-4);
        assert!((b.duration() - 0.0666666).abs() < 1e-12);
        assert_eq!(b.channel_count(), 12);
        assert_eq!(b.motion.len(), 24);
        assert_eq!(b.motion[12], 11.0);
        assert_eq!(b.motion[23], -30.0);
        assert_eq!(
            (0..5).map(|j| b.channel_offset(j)).collect::<Vec<_>>(),
            [0, 6, 9, 12, 12]
        );
        assert_eq!(b.joint_index("mixamorig:Hips"), Some(0));
        assert_eq!(b.joint_index("LeftFoot"), Some(3));
        assert_eq!(b.joint_index("leftfoot"), None);
        assert_eq!(b.frame(1).unwrap().len(), 12);
        assert_eq!(b.frame(2), None);

        // Translations: position channels replace the offset; others keep the offset.
        assert_eq!(b.local_translation(0, 0), [10.0, 90.0, -5.0]);
        assert_eq!(b.local_translation(1, 0), [11.0, 91.0, -4.0]);
        assert_eq!(b.local_translation(1, 1), [0.0, 10.0, 0.0]);
        assert_eq!(b.local_translation(5, 0), [1.0, 2.0, 3.0]);
        assert_eq!(b.local_translation(0, 99), [0.0; 3]);

        // Rotations compose in listed order, degrees.
        let d = |x: f32| x.to_radians();
        let root0 = Quat::from_rotation_z(d(30.0));
        assert!(quat_close(b.local_rotation(0, 0), root0, 1e-6));
        let root1 = Quat::from_rotation_y(d(45.0));
        assert!(quat_close(b.local_rotation(1, 0), root1, 1e-6));
        let spine1 = Quat::from_rotation_z(d(10.0))
            * Quat::from_rotation_x(d(20.0))
            * Quat::from_rotation_y(d(30.0));
        assert!(quat_close(b.local_rotation(1, 1), spine1, 1e-6));
        let leg1 = Quat::from_rotation_x(d(-10.0))
            * Quat::from_rotation_y(d(-20.0))
            * Quat::from_rotation_z(d(-30.0));
        assert!(quat_close(b.local_rotation(1, 2), leg1, 1e-6));
        let leg0 = Quat::from_rotation_y(d(90.0));
        assert!(quat_close(b.local_rotation(0, 2), leg0, 1e-6));
        assert_eq!(b.local_rotation(0, 3), [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(b.local_rotation(7, 1), [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(b.local_rotation(0, 70), [0.0, 0.0, 0.0, 1.0]);
        // Unit length.
        let q = Quat::from_array(b.local_rotation(1, 1));
        assert!((q.length() - 1.0).abs() < 1e-6);

        // FromStr.
        assert_eq!(SMALL.parse::<Bvh>().unwrap(), b);
    }

    #[test]
    fn tolerates_whitespace_case_and_layout() {
        let reference = Bvh::parse(SMALL).unwrap();
        // CRLF, tabs, trailing spaces, blank lines, a BOM.
        let mut crlf = String::from("\u{feff}\r\n\r\n");
        for line in SMALL.lines() {
            crlf.push_str(&line.replace("  ", "\t"));
            crlf.push_str(" \t \r\n\r\n");
        }
        assert_eq!(Bvh::parse(&crlf).unwrap(), reference);

        // Values split arbitrarily across lines, brace on the name line, keyword case, colons.
        let odd = SMALL
            .replace("ROOT mixamorig:Hips\n{", "root mixamorig:Hips {")
            .replace("End Site", "end site")
            .replace("Frames: 2", "FRAMES : 2")
            .replace("Frame Time: 0.0333333", "Frame Time:0.0333333")
            .replace("Xrotation", "XROTATION")
            .replace(
                "10 90 -5 30 0 0 0 0 45 0 90 0\n11 91 -4 0 45 0 10 20 30 -10 -20 -30\n",
                "10 90\n\n -5 30 0 0 0 0 45 0 90 0 11 91 -4\n0\n45\n0\t10 20 30 -10 -20 -30",
            );
        assert_eq!(Bvh::parse(&odd).unwrap(), reference);

        // `Frames:10` form.
        let attached = SMALL.replace("Frames: 2", "Frames:2");
        assert_eq!(Bvh::parse(&attached).unwrap(), reference);
    }

    #[test]
    fn round_trip_small() {
        let b = Bvh::parse(SMALL).unwrap();
        let text = b.to_string();
        let again = Bvh::parse(&text).unwrap();
        assert!(bits_equal(&b, &again), "{text}");
        // Writing is a fixed point after one round.
        assert_eq!(again.to_string(), text);
    }

    /// A random but valid `Bvh`: random tree, channel sets, and arbitrary finite f32 bit
    /// patterns (including -0.0, subnormals and extremes).
    fn random_bvh(rng: &mut Rng) -> Bvh {
        let random_f32 = |rng: &mut Rng| loop {
            let v = match rng.below(4) {
                0 => f32::from_bits(rng.next_u64() as u32),
                1 => (rng.normal() * 100.0) as f32,
                2 => [0.0, -0.0, f32::MIN_POSITIVE, f32::MAX, f32::MIN, 1e-45][rng.below(6)],
                _ => rng.below(360) as f32 - 180.0,
            };
            if v.is_finite() {
                break v;
            }
        };
        let n = 1 + rng.below(12);
        let mut joints: Vec<BvhJoint> = Vec::new();
        for i in 0..n {
            // Parent: any joint on the path from the root to the previous joint keeps
            // depth-first order; choosing any earlier joint is equivalent to that here because
            // the writer nests by parent, so pick among ancestors of i-1 (or i-1 itself).
            let parent = if i == 0 {
                None
            } else {
                let mut chain = vec![i - 1];
                while let Some(p) = joints[*chain.last().unwrap()].parent {
                    chain.push(p);
                }
                Some(chain[rng.below(chain.len())])
            };
            let mut pool = Channel::ALL.to_vec();
            let mut channels = Vec::new();
            for _ in 0..rng.below(7) {
                channels.push(pool.remove(rng.below(pool.len())));
            }
            let offset = [random_f32(rng), random_f32(rng), random_f32(rng)];
            let end_site =
                (rng.below(2) == 0).then(|| [random_f32(rng), random_f32(rng), random_f32(rng)]);
            joints.push(BvhJoint {
                name: format!("j{i}:{}", rng.below(1000)),
                parent,
                offset,
                channels,
                end_site,
            });
        }
        let frames = rng.below(5);
        let cc: usize = joints.iter().map(|j| j.channels.len()).sum();
        let motion = (0..frames * cc).map(|_| random_f32(rng)).collect();
        let frame_time = loop {
            let t = f64::from_bits(rng.next_u64()).abs();
            if rng.below(2) == 0 {
                break 1.0 / (1 + rng.below(240)) as f64;
            }
            if t.is_finite() && t > 0.0 {
                break t;
            }
        };
        Bvh {
            joints,
            frame_time,
            frames,
            motion,
        }
    }

    #[test]
    fn round_trip_random_is_bit_exact() {
        let mut rng = Rng(7);
        for _ in 0..300 {
            let b = random_bvh(&mut rng);
            let text = b.to_string();
            let again = Bvh::parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert!(bits_equal(&b, &again), "{text}");
        }
    }

    #[test]
    fn truncation_at_every_byte_never_panics() {
        let last_value = SMALL.trim_end().rfind(' ').unwrap() + 1;
        for end in 0..=SMALL.len() {
            let r = Bvh::parse(&SMALL[..end]);
            if end <= last_value {
                let e = r.expect_err("a truncated file must not parse");
                assert!(e.line.is_some_and(|l| l >= 1));
                assert!(!e.to_string().is_empty());
            }
        }
        assert!(Bvh::parse(SMALL).is_ok());
    }

    #[test]
    fn random_mutations_never_panic_and_round_trip_when_accepted() {
        const PIECES: &[&str] = &[
            " ",
            "\n",
            "\r\n",
            "\t",
            "{",
            "}",
            "0",
            "1",
            "-",
            ".",
            "e",
            "9",
            "ROOT A",
            "JOINT B",
            "End Site",
            "OFFSET",
            "CHANNELS",
            "3",
            "7",
            "MOTION",
            "Frames:",
            "Frame Time:",
            "nan",
            "inf",
            "Xrotation",
            "Qrotation",
            "\u{e9}",
            "\u{1f600}",
            "\0",
            ":",
            "1e39",
            "-0",
            "HIERARCHY",
        ];
        let mut rng = Rng(42);
        let mut accepted = 0;
        for _ in 0..4000 {
            let mut text: Vec<u8> = SMALL.as_bytes().to_vec();
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(text.len() + 1);
                match rng.below(5) {
                    0 if at < text.len() => {
                        text.remove(at);
                    }
                    1 => {
                        let p = PIECES[rng.below(PIECES.len())].as_bytes();
                        text.splice(at..at, p.iter().copied());
                    }
                    2 if at < text.len() => text[at] = rng.next_u64() as u8,
                    3 => {
                        let len = rng.below(40).min(text.len() - at.min(text.len()));
                        let chunk: Vec<u8> = text[at..at + len].to_vec();
                        let to = rng.below(text.len() + 1);
                        text.splice(to..to, chunk);
                    }
                    _ => text.truncate(at),
                }
            }
            let text = String::from_utf8_lossy(&text);
            if let Ok(b) = Bvh::parse(&text) {
                accepted += 1;
                let again = Bvh::parse(&b.to_string()).expect("writer output must parse");
                assert!(bits_equal(&b, &again));
            }
        }
        assert!(accepted > 20, "only {accepted} mutants parsed");
        // Pure noise.
        for len in 0..300 {
            let bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
            let _ = Bvh::parse(&String::from_utf8_lossy(&bytes));
            let ascii: String = (0..len)
                .map(|_| char::from(b" \n{}0123456789.-eROOTJOINTMOFFSETCHANNELS:"[rng.below(42)]))
                .collect();
            let _ = Bvh::parse(&ascii);
            let _ = Bvh::parse(&format!("HIERARCHY\nROOT A\n{{ {ascii}"));
        }
    }

    #[test]
    fn every_error_kind() {
        use BvhErrorKind as K;
        let line = |e: &BvhError| e.line.unwrap();

        let e = parse_err("");
        assert!(matches!(e.kind, K::UnexpectedEof { .. }), "{e}");
        let e = parse_err("HIERARCHY\nROOT A\n{\nOFFSET 0 0");
        assert!(
            matches!(e.kind, K::UnexpectedEof { .. }) && line(&e) == 4,
            "{e}"
        );
        let e = parse_err("HIERARCH\n");
        assert!(matches!(e.kind, K::Expected { .. }) && line(&e) == 1, "{e}");
        let e = parse_err("HIERARCHY\nROOT {\n");
        assert!(matches!(e.kind, K::Expected { .. }) && line(&e) == 2, "{e}");
        let e = parse_err("HIERARCHY\nROOT A\n{\nROTATE 1 2 3\n}");
        assert!(
            matches!(&e.kind, K::Expected { found, .. } if found == "ROTATE"),
            "{e}"
        );
        // OFFSET after a child joint.
        let e = parse_err(
            "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nJOINT B\n{\nOFFSET 0 0 0\n}\nOFFSET 1 1 1\n}",
        );
        assert!(matches!(e.kind, K::Expected { .. }) && line(&e) == 9, "{e}");

        let e = parse_err(&one_joint("0", "").replace("OFFSET 0 0 0", "OFFSET 0 x 0"));
        assert!(matches!(&e.kind, K::BadNumber { token, .. } if token == "x") && line(&e) == 4);
        for bad in ["nan", "inf", "-infinity", "1e39"] {
            let e = parse_err(
                &one_joint("0", "").replace("OFFSET 0 0 0", &format!("OFFSET 0 {bad} 0")),
            );
            assert!(
                matches!(e.kind, K::NonFiniteValue { .. }) && line(&e) == 4,
                "{e}"
            );
        }
        let e = parse_err(&one_joint("3 Xrotation Yrotation Wrotation", ""));
        assert!(
            matches!(&e.kind, K::UnknownChannel { token } if token == "Wrotation"),
            "{e}"
        );
        let e = parse_err(&one_joint("2 Xrotation xROTATION", ""));
        assert!(
            matches!(&e.kind, K::DuplicateChannel { channel: Channel::Xrotation, joint } if joint == "A")
                && line(&e) == 5,
            "{e}"
        );
        let e = parse_err(&one_joint("7 Xrotation", ""));
        assert!(
            matches!(e.kind, K::TooManyJointChannels { declared: 7, .. }),
            "{e}"
        );
        let e = parse_err(&one_joint("-1", ""));
        assert!(matches!(e.kind, K::BadNumber { .. }), "{e}");
        let e = parse_err(&one_joint("3 Xrotation Yrotation", ""));
        assert!(matches!(e.kind, K::UnknownChannel { .. }), "{e}"); // `}` is not a channel

        let e =
            parse_err("HIERARCHY\nROOT A\n{\nCHANNELS 0\n}\nMOTION\nFrames: 0\nFrame Time: 1\n");
        assert!(matches!(&e.kind, K::MissingOffset { joint } if joint == "A") && line(&e) == 5);
        let e = parse_err(&one_joint("0", "").replace("OFFSET 0 0 0", "OFFSET 0 0 0 OFFSET 1 1 1"));
        assert!(
            matches!(
                e.kind,
                K::DuplicateStatement {
                    statement: "OFFSET",
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&one_joint("0 CHANNELS 0", ""));
        assert!(
            matches!(
                e.kind,
                K::DuplicateStatement {
                    statement: "CHANNELS",
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&one_joint(
            "0\nEnd Site { OFFSET 0 0 0 }\nEnd Site { OFFSET 0 0 0 }",
            "",
        ));
        assert!(
            matches!(
                e.kind,
                K::DuplicateStatement {
                    statement: "End Site",
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&one_joint("0\nEnd Site { OFFSET 0 0 0 CHANNELS 0 }", ""));
        assert!(matches!(e.kind, K::Expected { .. }), "{e}");
        let e = parse_err(&one_joint("0\nEnd Sight { OFFSET 0 0 0 }", ""));
        assert!(matches!(e.kind, K::Expected { .. }), "{e}");
        let e = parse_err(&one_joint("0\nJOINT A { OFFSET 0 0 0 }", ""));
        assert!(matches!(&e.kind, K::DuplicateJointName { name } if name == "A") && line(&e) == 6);

        let e = parse_err(&format!(
            "{}ROOT B\n{{\nOFFSET 0 0 0\n}}\nMOTION\n",
            one_joint("0", "").trim_end_matches("MOTION\n")
        ));
        assert!(matches!(e.kind, K::MultipleRoots) && line(&e) == 7, "{e}");
        let e = parse_err(&one_joint("0", "").replace("MOTION\n", "\n\n"));
        assert!(matches!(e.kind, K::MissingMotion), "{e}");
        let e = parse_err(&one_joint("0", "").replace("MOTION\n", "MOTON\n"));
        assert!(matches!(e.kind, K::Expected { .. }) && line(&e) == 7, "{e}");

        // Motion header.
        let e = parse_err(&one_joint("1 Xrotation", "Frame: 1\nFrame Time: 1\n0\n"));
        assert!(matches!(e.kind, K::Expected { .. }) && line(&e) == 8, "{e}");
        let e = parse_err(&one_joint("1 Xrotation", "Frames: 1.5\nFrame Time: 1\n0\n"));
        assert!(
            matches!(
                e.kind,
                K::BadNumber {
                    what: "frame count",
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&one_joint("1 Xrotation", "Frames: -1\nFrame Time: 1\n0\n"));
        assert!(matches!(e.kind, K::BadNumber { .. }), "{e}");
        let e = parse_err(&one_joint(
            "1 Xrotation",
            "Frames: 99999999999999999999\nFrame Time: 1\n",
        ));
        assert!(matches!(e.kind, K::BadNumber { .. }), "{e}");
        let e = parse_err(&one_joint(
            "1 Xrotation",
            "Frames: 18446744073709551615\nFrame Time: 1\n",
        ));
        assert!(
            matches!(e.kind, K::TooManyFrames { .. }) && line(&e) == 8,
            "{e}"
        );
        let e = parse_err(&one_joint("0", "Frames: 100000001\nFrame Time: 1\n"));
        assert!(matches!(e.kind, K::TooManyFrames { .. }), "{e}");
        // A hostile header: 6 channels x 100M frames is refused before allocating anything.
        let e = parse_err(&one_joint(
            "6 Xposition Yposition Zposition Xrotation Yrotation Zrotation",
            "Frames: 100000000\nFrame Time: 1\n0 0 0 0 0 0\n",
        ));
        assert!(matches!(e.kind, K::MotionTooLarge { channels: 6, .. }) && line(&e) == 8);
        // Declared large but within the cap: allocation follows the data, then a mismatch.
        let e = parse_err(&one_joint(
            "6 Xposition Yposition Zposition Xrotation Yrotation Zrotation",
            "Frames: 20000000\nFrame Time: 1\n0 0 0 0 0 0\n",
        ));
        assert!(
            matches!(
                e.kind,
                K::FrameCountMismatch {
                    found_values: 6,
                    ..
                }
            ),
            "{e}"
        );
        for (ft, what) in [
            ("0", "zero"),
            ("-0.1", "neg"),
            ("inf", "inf"),
            ("NaN", "nan"),
            ("1e999", "ovf"),
        ] {
            let e = parse_err(&one_joint("0", &format!("Frames: 0\nFrame Time: {ft}\n")));
            assert!(
                matches!(e.kind, K::BadFrameTime { .. }) && line(&e) == 9,
                "{what}: {e}"
            );
        }
        let e = parse_err(&one_joint("0", "Frames: 0\nFrame Time: fast\n"));
        assert!(
            matches!(
                e.kind,
                K::BadNumber {
                    what: "frame time",
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&one_joint("0", "Frames: 0\nFrame Time:\n"));
        assert!(matches!(e.kind, K::UnexpectedEof { .. }), "{e}");

        // Motion values.
        let motion = |rows: &str| {
            one_joint(
                "2 Xrotation Yrotation",
                &format!("Frames: 3\nFrame Time: 0.5\n{rows}"),
            )
        };
        assert!(Bvh::parse(&motion("1 2\n3 4\n5 6\n")).is_ok());
        let e = parse_err(&motion("1 2\n3 nan\n5 6\n"));
        assert!(
            matches!(
                e.kind,
                K::NonFiniteValue {
                    what: "motion value",
                    ..
                }
            ) && line(&e) == 11
        );
        let e = parse_err(&motion("1 2\n3 4\n5 1.2.3\n"));
        assert!(
            matches!(
                e.kind,
                K::BadNumber {
                    what: "motion value",
                    ..
                }
            ) && line(&e) == 12
        );
        let e = parse_err(&motion("1 2\n3\n5 6\n"));
        assert!(
            matches!(
                e.kind,
                K::FrameValueCount {
                    frame: 1,
                    expected: 2,
                    found: 1
                }
            ) && line(&e) == 11,
            "{e}"
        );
        let e = parse_err(&motion("1 2\n3 4 7\n5 6\n"));
        assert!(
            matches!(
                e.kind,
                K::FrameValueCount {
                    frame: 1,
                    found: 3,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&motion("1 2\n3 4\n5 6\n7 8\n"));
        assert!(
            matches!(
                e.kind,
                K::FrameCountMismatch {
                    declared_frames: 3,
                    channels: 2,
                    found_values: 8
                }
            ) && line(&e) == 13,
            "{e}"
        );
        let e = parse_err(&motion("1 2\n3 4\n"));
        assert!(
            matches!(
                e.kind,
                K::FrameCountMismatch {
                    found_values: 4,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&motion(""));
        assert!(
            matches!(
                e.kind,
                K::FrameCountMismatch {
                    found_values: 0,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&motion("1 2 3\n4 5\n"));
        assert!(
            matches!(
                e.kind,
                K::FrameCountMismatch {
                    found_values: 5,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_err(&motion("1 2\n3 4\n5 6\nMOTION\n"));
        assert!(
            matches!(e.kind, K::BadNumber { .. }) && line(&e) == 13,
            "{e}"
        );

        // Nesting and joint caps.
        let nested = |depth: usize| {
            let mut s = String::from("HIERARCHY\nROOT J0 { OFFSET 0 0 0\n");
            for d in 1..depth {
                s.push_str(&format!("JOINT J{d} {{ OFFSET 0 0 0\n"));
            }
            s.push_str(&"}\n".repeat(depth));
            s.push_str("MOTION\nFrames: 0\nFrame Time: 1\n");
            s
        };
        let deep = Bvh::parse(&nested(MAX_DEPTH)).unwrap();
        assert_eq!(deep.joints.len(), MAX_DEPTH);
        assert_eq!(deep.joints[MAX_DEPTH - 1].parent, Some(MAX_DEPTH - 2));
        let e = parse_err(&nested(MAX_DEPTH + 1));
        assert!(matches!(e.kind, K::TooDeep { limit: MAX_DEPTH }) && line(&e) == MAX_DEPTH + 2);
        let e = parse_err(&nested(100_000));
        assert!(matches!(e.kind, K::TooDeep { .. }), "{e}");
        let flat = |n: usize| {
            let mut s = String::from("HIERARCHY\nROOT J0 { OFFSET 0 0 0\n");
            for j in 1..n {
                s.push_str(&format!("JOINT J{j} {{ OFFSET 0 0 0 }}\n"));
            }
            s.push_str("}\nMOTION\nFrames: 0\nFrame Time: 1\n");
            s
        };
        assert_eq!(
            Bvh::parse(&flat(MAX_JOINTS)).unwrap().joints.len(),
            MAX_JOINTS
        );
        let e = parse_err(&flat(MAX_JOINTS + 1));
        assert!(
            matches!(e.kind, K::TooManyJoints { limit: MAX_JOINTS }) && line(&e) == MAX_JOINTS + 2
        );

        // Display mentions the line.
        let e = parse_err(&motion("1 2\n3\n5 6\n"));
        assert!(e.to_string().starts_with("BVH line 11: "), "{e}");
        assert!(std::error::Error::source(&e).is_none());
    }

    #[test]
    fn zero_channel_files() {
        let text = one_joint("0", "Frames: 5\nFrame Time: 0.01\n\n\n");
        let b = Bvh::parse(&text).unwrap();
        assert_eq!((b.frames, b.channel_count(), b.motion.len()), (5, 0, 0));
        assert_eq!(b.frame(4), Some(&[][..]));
        assert_eq!(Bvh::parse(&b.to_string()).unwrap(), b);
        let e = parse_err(&one_joint("0", "Frames: 5\nFrame Time: 0.01\n1\n"));
        assert!(
            matches!(e.kind, BvhErrorKind::FrameCountMismatch { .. }),
            "{e}"
        );
        // A joint without a CHANNELS line has no channels.
        let b =
            Bvh::parse("HIERARCHY ROOT A { OFFSET 0 0 0 } MOTION Frames: 0 Frame Time: 1").unwrap();
        assert!(b.joints[0].channels.is_empty());
    }

    #[test]
    fn load_and_save() {
        let dir = std::env::temp_dir().join(format!("dfn_bvh_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let b = Bvh::parse(SMALL).unwrap();
        let path = dir.join("small.bvh");
        b.save(&path).unwrap();
        assert!(bits_equal(&Bvh::load(&path).unwrap(), &b));

        let missing = Bvh::load(&dir.join("missing.bvh")).unwrap_err();
        assert!(matches!(missing.kind, BvhErrorKind::Io(_)) && missing.line.is_none());
        assert!(std::error::Error::source(&missing).is_some());
        assert!(
            missing.to_string().starts_with("BVH: I/O error"),
            "{missing}"
        );

        let bad = dir.join("bad.bvh");
        std::fs::write(&bad, b"HIERARCHY\nROOT A\n{\xff\xfe\n").unwrap();
        let e = Bvh::load(&bad).unwrap_err();
        assert!(
            matches!(e.kind, BvhErrorKind::InvalidUtf8) && e.line == Some(3),
            "{e}"
        );

        let e = Bvh::load(&dir).unwrap_err(); // a directory
        assert!(matches!(e.kind, BvhErrorKind::Io(_)), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn accessors_and_writer_never_panic_on_inconsistent_data() {
        let mut b = Bvh::parse(SMALL).unwrap();
        b.motion.truncate(15); // shorter than frames * channels
        b.motion[3] = f32::NAN; // non-finite values in a hand-built Bvh
        b.joints[3].parent = Some(42); // dangling parent
        b.joints.push(BvhJoint {
            name: "Loose".into(),
            parent: None,
            offset: [0.0; 3],
            channels: vec![Channel::Zrotation],
            end_site: None,
        });
        for f in 0..4 {
            for j in 0..7 {
                let q = b.local_rotation(f, j);
                assert!(q.iter().all(|x| x.is_finite()));
                let _ = b.local_translation(f, j);
                let _ = b.channel_offset(j);
            }
            let _ = b.frame(f);
        }
        assert_eq!(b.frame(1), None);
        assert_eq!(b.local_rotation(1, 2), [0.0, 0.0, 0.0, 1.0]);
        let text = b.to_string();
        assert!(Bvh::parse(&text).is_err());
        b.frames = usize::MAX;
        let _ = b.to_string();
        let _ = b.duration();
        let empty = Bvh {
            joints: Vec::new(),
            frame_time: 0.0,
            frames: usize::MAX,
            motion: Vec::new(),
        };
        assert!(Bvh::parse(&empty.to_string()).is_err());
        assert_eq!(empty.local_rotation(0, 0), [0.0, 0.0, 0.0, 1.0]);
    }

    const ORDERS: [[Channel; 3]; 6] = {
        use Channel::{Xrotation as X, Yrotation as Y, Zrotation as Z};
        [
            [X, Y, Z],
            [X, Z, Y],
            [Y, X, Z],
            [Y, Z, X],
            [Z, X, Y],
            [Z, Y, X],
        ]
    };

    /// `local_rotation` of a one-joint file whose channels are `order` with `angles`.
    fn compose(order: [Channel; 3], angles: [f32; 3]) -> [f32; 4] {
        let b = Bvh {
            joints: vec![BvhJoint {
                name: "J".into(),
                parent: None,
                offset: [0.0; 3],
                channels: order.to_vec(),
                end_site: None,
            }],
            frame_time: 1.0,
            frames: 1,
            motion: angles.to_vec(),
        };
        b.local_rotation(0, 0)
    }

    fn assert_reproduces(q: [f32; 4], order: [Channel; 3]) {
        let e = quat_to_euler_deg(q, order);
        assert!(e.iter().all(|a| a.is_finite()), "{q:?} {order:?} -> {e:?}");
        assert!((-90.0..=90.0).contains(&e[1]), "{e:?}");
        assert!(e[0].abs() <= 180.0 && e[2].abs() <= 180.0, "{e:?}");
        let back = Quat::from_array(compose(order, e));
        let q = Quat::from_array(q).normalize();
        let err = (back - q).length().min((back + q).length());
        assert!(
            err < 1e-4,
            "{q:?} {order:?} -> {e:?} -> {back:?} (err {err})"
        );
    }

    #[test]
    fn euler_round_trip_random() {
        let mut rng = Rng(2024);
        for order in ORDERS {
            for _ in 0..1000 {
                assert_reproduces(rng.quat(), order);
            }
        }
    }

    #[test]
    fn euler_recovers_angles_away_from_gimbal_lock() {
        let mut rng = Rng(5);
        for order in ORDERS {
            for _ in 0..200 {
                let angles = [
                    (rng.unit() * 340.0 - 170.0) as f32,
                    (rng.unit() * 170.0 - 85.0) as f32,
                    (rng.unit() * 340.0 - 170.0) as f32,
                ];
                let e = quat_to_euler_deg(compose(order, angles), order);
                for (a, b) in angles.iter().zip(e) {
                    assert!((a - b).abs() < 2e-3, "{order:?} {angles:?} -> {e:?}");
                }
            }
        }
    }

    #[test]
    fn euler_gimbal_lock() {
        let mut rng = Rng(9);
        for order in ORDERS {
            for middle in [90.0f32, -90.0, 89.9999, -89.9999, 89.99, 90.0001, 0.0] {
                for _ in 0..50 {
                    let a = (rng.unit() * 360.0 - 180.0) as f32;
                    let c = (rng.unit() * 360.0 - 180.0) as f32;
                    assert_reproduces(compose(order, [a, middle, c]), order);
                }
            }
            // Exact axis-aligned quarter turns, including the middle axis.
            let h = std::f32::consts::FRAC_1_SQRT_2;
            for q in [
                [h, 0.0, 0.0, h],
                [0.0, h, 0.0, h],
                [0.0, 0.0, h, h],
                [0.0, -h, 0.0, h],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, -1.0],
                [0.5, 0.5, 0.5, 0.5],
                [0.5, -0.5, 0.5, 0.5],
            ] {
                assert_reproduces(q, order);
            }
        }
    }

    #[test]
    fn euler_degenerate_inputs() {
        use Channel::*;
        // Not normalised: scaled quaternions give the same angles.
        let q = [0.1f32, 0.2, 0.3, 0.9];
        let n = Quat::from_array(q).normalize().to_array();
        let scaled = q.map(|x| x * 7.0);
        let a = quat_to_euler_deg(n, [Zrotation, Yrotation, Xrotation]);
        let b = quat_to_euler_deg(scaled, [Zrotation, Yrotation, Xrotation]);
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-4);
        }
        assert_eq!(
            quat_to_euler_deg([0.0; 4], [Zrotation, Yrotation, Xrotation]),
            [0.0; 3]
        );
        assert_eq!(
            quat_to_euler_deg([f32::NAN, 0.0, 0.0, 1.0], [Zrotation, Yrotation, Xrotation]),
            [0.0; 3]
        );
        assert_eq!(
            quat_to_euler_deg(
                [f32::INFINITY, 0.0, 0.0, 1.0],
                [Zrotation, Yrotation, Xrotation]
            ),
            [0.0; 3]
        );
        assert_eq!(
            quat_to_euler_deg(n, [Zrotation, Zrotation, Xrotation]),
            [0.0; 3]
        );
        assert_eq!(
            quat_to_euler_deg(n, [Xposition, Yrotation, Xrotation]),
            [0.0; 3]
        );
        assert_eq!(
            quat_to_euler_deg([0.0, 0.0, 0.0, 1.0], [Xrotation, Yrotation, Zrotation]),
            [0.0; 3]
        );
    }

    #[test]
    fn channel_names() {
        for c in Channel::ALL {
            assert_eq!(Channel::from_name(c.name()), Some(c));
            assert_eq!(Channel::from_name(&c.name().to_uppercase()), Some(c));
            assert_eq!(c.to_string(), c.name());
            assert_ne!(c.is_position(), c.is_rotation());
        }
        assert_eq!(Channel::from_name("Wrotation"), None);
        assert_eq!(Channel::Yrotation.axis(), 1);
    }

    #[test]
    fn error_snippets_are_bounded() {
        let long = "x".repeat(10_000);
        let e = parse_err(&long);
        assert!(e.to_string().len() < 200, "{e}");
        let long_utf8 = "\u{e9}".repeat(5_000);
        let e = parse_err(&long_utf8);
        assert!(e.to_string().len() < 200, "{e}");
    }
}
