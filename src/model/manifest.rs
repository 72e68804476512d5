//! The RON manifest stored in a model file.

use crate::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

/// Architecture dimensions (see `docs/model-format.md` and the DFN model description).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Joints of the canonical skeleton (J).
    pub joints: usize,
    /// Frame feature size; must be `3 * joints + 4`.
    pub feature: usize,
    /// Pose part of the latent pose feature z.
    pub z_pose: usize,
    /// Velocity part of z.
    pub z_vel: usize,
    /// Future summary m.
    pub m: usize,
    /// Hidden size of the dynamics GRU (h).
    pub h: usize,
    /// Layers of the dynamics GRU.
    pub h_layers: usize,
    /// Current latent s.
    pub s: usize,
    /// Future latent f.
    pub f: usize,
    /// Trajectory horizon H in frames (the encoder reads H + 1 latent frames).
    pub horizon: usize,
    /// Length of the control vector c that the future prior and posterior take
    /// (`docs/control.md`): `styles + 6`, or 0 for a model without control (absent in older
    /// files).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub control: usize,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

impl Dims {
    /// Size of z (pose + velocity codes).
    pub fn z(&self) -> usize {
        self.z_pose + self.z_vel
    }
}

/// How a tensor's values are stored in the blob.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Dtype {
    /// IEEE-754 binary32, little-endian: 4 bytes a value.
    #[default]
    F32,
    /// bfloat16 (the upper 16 bits of a binary32), little-endian: 2 bytes a value, two values
    /// a 4-byte blob word (the first in the low half). Widening to f32 is exact. Only linear
    /// weight matrices may be stored so (format version 2).
    Bf16,
    /// Signed 8-bit integers with one f32 scale per row (format version 3): the tensor's
    /// words are first its `rows` scales (f32, finite, >= 0), then its values, one byte each,
    /// four a word (the first in the lowest byte); value `[r][i]` stands for
    /// `scale[r] * q[r][i]`. A row is every dimension but the last (a `[out, in]` weight
    /// matrix has `out` rows). Only linear weight matrices may be stored so.
    I8,
}

impl Dtype {
    /// Blob words (4 bytes each) that a tensor of this type and `shape` occupies (saturating:
    /// a shape whose size overflows gives `usize::MAX`).
    pub fn words(self, shape: &[usize]) -> usize {
        let numel = shape.iter().fold(1usize, |a, &d| a.saturating_mul(d));
        match self {
            Dtype::F32 => numel,
            Dtype::Bf16 => numel.div_ceil(2),
            Dtype::I8 => rows(shape).saturating_add(numel.div_ceil(4)),
        }
    }

    /// Short lower-case name (`"f32"`, `"bf16"`, `"int8"`).
    pub fn name(self) -> &'static str {
        match self {
            Dtype::F32 => "f32",
            Dtype::Bf16 => "bf16",
            Dtype::I8 => "int8",
        }
    }

    /// The oldest format version that can hold a tensor of this type.
    pub fn min_version(self) -> u32 {
        match self {
            Dtype::F32 => 1,
            Dtype::Bf16 => 2,
            Dtype::I8 => 3,
        }
    }
}

/// Rows of a tensor of `shape` in the sense of [`Dtype::I8`]: the product of every dimension
/// but the last (1 for a vector or a scalar; saturating).
pub fn rows(shape: &[usize]) -> usize {
    match shape.split_last() {
        Some((_, lead)) => lead.iter().fold(1usize, |a, &d| a.saturating_mul(d)),
        None => 1,
    }
}

fn is_f32(d: &Dtype) -> bool {
    *d == Dtype::F32
}

/// One tensor in the blob.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TensorEntry {
    /// Unique name, e.g. `prior_f.0.weight`.
    pub name: String,
    /// Shape, row-major; a linear weight is `[out, in]`.
    pub shape: Vec<usize>,
    /// Offset from the start of the blob, in 4-byte words (one f32, two bf16 or four int8
    /// values; a multiple of 16: 64 bytes).
    pub offset: usize,
    /// How the values are stored (absent in the manifest: f32).
    #[serde(default, skip_serializing_if = "is_f32")]
    pub dtype: Dtype,
}

impl TensorEntry {
    /// Number of values (the product of the shape; saturating).
    pub fn numel(&self) -> usize {
        self.shape.iter().fold(1usize, |a, &d| a.saturating_mul(d))
    }

    /// Blob words the values occupy (with int8, their scales too).
    pub fn words(&self) -> usize {
        self.dtype.words(&self.shape)
    }
}

/// A named starting state: the dynamics GRU state after priming on a training clip.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeedStateEntry {
    /// Name used to select it (e.g. `walk`).
    pub name: String,
    /// Motion class it was primed on.
    pub class: String,
    /// Tensor holding the state, shape `[h_layers, h]`.
    pub tensor: String,
    /// Where it came from (clip and frames), for humans.
    pub source: String,
}

/// Joints whose positions define the facing direction (Holden et al. 2016): forward is
/// `cross(across, up)` with `across = (left_hip - right_hip) + (left_shoulder - right_shoulder)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FacingJoints {
    /// Left hip (upper leg) joint index.
    pub left_hip: usize,
    /// Right hip joint index.
    pub right_hip: usize,
    /// Left shoulder (upper arm) joint index.
    pub left_shoulder: usize,
    /// Right shoulder joint index.
    pub right_shoulder: usize,
}

/// One leg's joints and the foot's ground heights, for foot locking (see
/// [`Character::set_foot_lock`](crate::Character::set_foot_lock)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FootContact {
    /// Upper leg (hip joint) index.
    pub upper: usize,
    /// Lower leg (knee joint) index; its parent is `upper`.
    pub lower: usize,
    /// Foot (ankle joint) index; its parent is `lower`.
    pub ankle: usize,
    /// Toe joint index; its parent is `ankle`.
    pub toe: usize,
    /// Height (m) of the ankle joint when the foot stands on the ground.
    pub ankle_ground: f32,
    /// Height (m) of the toe joint when it touches the ground.
    pub toe_ground: f32,
}

/// Most feet a model's [`FootContacts`] may name.
pub const MAX_FEET: usize = 4;

/// Foot-contact information of a model: which joints are the legs and where the ground is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FootContacts {
    /// The legs (usually left and right).
    pub feet: Vec<FootContact>,
    /// A foot joint within this height (m) of its ground height is in contact.
    pub threshold: f32,
}

impl FootContacts {
    /// Both legs of the canonical skeleton ([`canonical::LEGS`](crate::skeleton::canonical::LEGS)),
    /// with each ankle's and toe's ground height given by `ground(joint index)`.
    pub fn canonical(ground: impl Fn(usize) -> f32, threshold: f32) -> FootContacts {
        FootContacts {
            feet: crate::skeleton::canonical::LEGS
                .iter()
                .map(|&(upper, lower, ankle, toe)| FootContact {
                    upper,
                    lower,
                    ankle,
                    toe,
                    ankle_ground: ground(ankle),
                    toe_ground: ground(toe),
                })
                .collect(),
            threshold,
        }
    }
}

/// The model's sampling: the scale of the standard-normal noise of each latent at temperature
/// 1 ([`Character::set_temperature`](crate::Character::set_temperature) multiplies
/// both). The DFN samples a future latent f and a current latent s per tick; 1 and 1 is the
/// plain prior (the paper's sampling). A trained model states the scales it was evaluated
/// with (the bundled model: f at 0.8, s at its prior mean, see `docs/models.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    /// Noise scale of the future latent f (the plan: the source of diversity).
    pub future: f32,
    /// Noise scale of the current latent s (per-tick detail: sampled noise here is frame to
    /// frame jitter).
    pub current: f32,
}

impl Sampling {
    /// The plain prior: both latents at scale 1.
    pub const PRIOR: Sampling = Sampling {
        future: 1.0,
        current: 1.0,
    };

    /// Largest scale a model file may state.
    pub const MAX: f32 = 10.0;

    /// Whether both scales are finite and within `0..=`[`MAX`](Self::MAX).
    pub fn is_valid(&self) -> bool {
        [self.future, self.current]
            .iter()
            .all(|v| v.is_finite() && (0.0..=Self::MAX).contains(v))
    }
}

impl Default for Sampling {
    fn default() -> Self {
        Self::PRIOR
    }
}

/// One style of a controllable model (a class of its training data) and what the data
/// supports for it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StyleInfo {
    /// Name (e.g. `walk`).
    pub name: String,
    /// Speed range `[lo, hi]` in m/s: the 2nd and 98th percentiles of the data's mean root
    /// speed over windows of the horizon or longer (`docs/control.md`); commands above `hi`
    /// are scaled down to it.
    pub speed: [f32; 2],
    /// Turn-rate range `[lo, hi]` in rad/s (signed, + = left; the same percentiles of the same
    /// windows): commands are clamped to it.
    pub turn: [f32; 2],
    /// Minutes of training data of this style.
    pub minutes: f32,
}

/// How control enters a controllable model (`docs/control.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlSpec {
    /// The styles, in one-hot order.
    pub styles: Vec<StyleInfo>,
    /// Velocities enter the control vector divided by this (m/s).
    pub velocity_scale: f32,
    /// Turn rates enter the control vector divided by this (rad/s).
    pub turn_scale: f32,
    /// Probability with which each control group was dropped in training (information).
    pub dropout: f32,
    /// Style guidance `g` (`docs/control.md`, classifier-free guidance on the style): when a
    /// style is given, the future prior's mean becomes `mu(h, c) + g (mu(h, c) - mu(h, c'))`,
    /// with `c'` the same control vector without its style group (a case the training dropout
    /// covers). 0 (the default, also when absent): off. Within `0..=10`; chosen by evaluating
    /// the trained model (`dfn eval --style-guidance`).
    #[serde(default, skip_serializing_if = "is_zero_f32")]
    pub style_guidance: f32,
    /// Noise scales of a character that is not directed: no velocity or turn command reaches
    /// its control vector (no locomotion command, no steering; a style alone is free motion of
    /// that style). Absent: [`Manifest::sampling`] in every case. A directed character samples
    /// with [`Manifest::sampling`] (`docs/control.md`, "Sampling by mode").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_sampling: Option<Sampling>,
}

fn is_zero_f32(v: &f32) -> bool {
    *v == 0.0
}

impl ControlSpec {
    /// Length of the control vector: the style one-hot and flag, velocity (2) and flag, turn
    /// and flag.
    pub fn len(&self) -> usize {
        self.styles.len() + 6
    }

    /// Whether there are no styles (a control vector still has its 6 locomotion entries).
    pub fn is_empty(&self) -> bool {
        self.styles.is_empty()
    }
}

/// How the model was made.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// Exact command that produced the file.
    pub command: String,
    /// Training data (clip list or description).
    pub data: Vec<String>,
    /// Date (ISO 8601).
    pub date: String,
    /// Free-form notes (e.g. "test fixture, random weights").
    pub notes: String,
}

/// Everything in a model file besides the tensor values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Human-readable model name.
    pub name: String,
    /// Model rate: ticks per second.
    pub rate_hz: f32,
    /// Architecture dimensions.
    pub dims: Dims,
    /// LeakyReLU slope of every MLP hidden layer.
    pub leaky_slope: f32,
    /// Clamp applied to every predicted log standard deviation: `[min, max]`.
    pub log_sigma_clamp: [f32; 2],
    /// The canonical skeleton.
    pub skeleton: Skeleton,
    /// Joints defining the facing direction.
    pub facing: FacingJoints,
    /// Named seed states.
    pub seed_states: Vec<SeedStateEntry>,
    /// Foot-contact information (absent in older files: foot locking is then unavailable).
    #[serde(default)]
    pub contacts: Option<FootContacts>,
    /// Sampling scales at temperature 1 (absent: [`Sampling::PRIOR`]).
    #[serde(default)]
    pub sampling: Option<Sampling>,
    /// Control: styles and ranges (absent: the model takes no control; `dims.control` is 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<ControlSpec>,
    /// Provenance.
    pub provenance: Provenance,
    /// Tensor table (filled in by the writer).
    pub tensors: Vec<TensorEntry>,
}
