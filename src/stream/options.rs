//! [`CharacterOptions`]: everything a [`Character`](super::Character) is created with.

use super::character::DEFAULT_MAX_TICKS_PER_ADVANCE;
use super::control::Control;

/// Where a character's stream starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start<'a> {
    /// A seed state of the model by index (into
    /// [`Model::seed_state_names`](crate::Model::seed_state_names)).
    SeedState(usize),
    /// A seed state of the model by name.
    SeedStateName(&'a str),
    /// Primed from a prefix of motion on the model's canonical skeleton, as
    /// [`Character::prime`](super::Character::prime) takes it: `rotations` holds
    /// `frames * joint_count` local joint rotations `[x, y, z, w]` (frame-major; joint 0's is
    /// the hips' *world* rotation), `hips` the `frames` world hips positions (metres, Y up),
    /// frames at the model rate, at most [`MAX_PREFIX_FRAMES`].
    Prefix {
        /// `frames * joint_count` local rotations, frame-major.
        rotations: &'a [[f32; 4]],
        /// `frames` world hips positions.
        hips: &'a [[f32; 3]],
    },
}

impl Default for Start<'_> {
    /// The model's first seed state.
    fn default() -> Self {
        Start::SeedState(0)
    }
}

/// Most frames a priming prefix may hold ([`Character::prime`](super::Character::prime),
/// [`Start::Prefix`]): 65,536, over 36 minutes at 30 Hz. Priming runs the encoders once per
/// frame, so the cap bounds the time one call can take.
pub const MAX_PREFIX_FRAMES: usize = 1 << 16;

/// How a [`Character`](super::Character) starts and runs, given once to
/// [`Character::new`](super::Character::new). Plain fields; fill the ones you need and take the
/// rest from [`Default`]:
///
/// ```
/// # use std::sync::Arc;
/// # let model = Arc::new(dfn::fixture::tiny_model());
/// let options = dfn::CharacterOptions {
///     start: dfn::Start::SeedStateName("walk"),
///     rng_seed: 42,
///     temperature: 0.8,
///     ..Default::default()
/// };
/// let character = dfn::Character::new(model, &options)?;
/// # Ok::<(), dfn::Error>(())
/// ```
///
/// The default is the model's first seed state, RNG seed 0, temperature 1 (the model's own
/// [`sampling`](crate::Model::sampling)), foot lock on (for a model with foot contacts),
/// [`DEFAULT_MAX_TICKS_PER_ADVANCE`] ticks per [`advance`](super::Character::advance), no
/// control ([`Control::NONE`]) and command tracking on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CharacterOptions<'a> {
    /// Where the stream starts (default: seed state 0).
    pub start: Start<'a>,
    /// Seed of the character's random number generator (default 0). Same model, start, options
    /// and seed give the same stream, bit for bit.
    pub rng_seed: u64,
    /// Scale on the sampled noise, finite and within `0..=10` (default 1: the model's own
    /// scales, [`Model::sampling`](crate::Model::sampling); 0: its mean path). Can be changed
    /// later with [`Character::set_temperature`](super::Character::set_temperature).
    pub temperature: f32,
    /// Lock the feet to the ground (`docs/foot-lock.md`) when the model has foot-contact
    /// information ([`Manifest::contacts`](crate::model::Manifest)); a model without it streams
    /// unlocked either way (default `true`). Can be changed later with
    /// [`Character::set_foot_lock`](super::Character::set_foot_lock).
    pub foot_lock: bool,
    /// Most ticks one [`advance`](super::Character::advance) call runs, `1..=100000` (default
    /// [`DEFAULT_MAX_TICKS_PER_ADVANCE`]).
    pub max_ticks_per_advance: u32,
    /// The command from the first tick on (default: [`Control::NONE`]; see [`Control`] and
    /// `docs/control.md`), checked as [`Character::set_control`](super::Character::set_control)
    /// checks it: a model without control accepts only the default. Can be changed later with
    /// `set_control`, `set_style_by_name` and `set_steering`.
    pub control: Control,
    /// Command tracking (default `true`; `docs/control.md`): integral feedback that corrects
    /// the velocity and turn commands by what the root achieves, so a steady command is met
    /// where the model alone would fall short of it. `false` feeds the commands to the model as
    /// given. Can be changed later with
    /// [`Character::set_command_tracking`](super::Character::set_command_tracking).
    pub command_tracking: bool,
}

impl Default for CharacterOptions<'_> {
    fn default() -> Self {
        CharacterOptions {
            start: Start::default(),
            rng_seed: 0,
            temperature: 1.0,
            foot_lock: true,
            max_ticks_per_advance: DEFAULT_MAX_TICKS_PER_ADVANCE,
            control: Control::NONE,
            command_tracking: true,
        }
    }
}
