//! The user-facing frozen model: a validated model file plus its resolved networks.

use super::net::Networks;
use crate::model::{
    ControlSpec, Dims, FootContacts, MAX_FEET, Manifest, ModelError, ModelFile, Sampling,
};

/// Most styles a controllable model may have.
pub const MAX_STYLES: usize = 64;
use crate::skeleton::Skeleton;

/// A frozen DFN: immutable after loading, `Send + Sync`, shared by any number of characters
/// (wrap it in an `Arc`).
#[derive(Clone, Debug)]
pub struct Model {
    pub(super) file: ModelFile,
    pub(super) net: Networks,
    fingerprint: u64,
    seeds: Vec<usize>,
}

impl Model {
    /// Load and fully validate a `.dfn` file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let bytes =
            std::fs::read(path).map_err(|e| ModelError::Io(format!("{}: {e}", path.display())))?;
        Self::from_bytes(&bytes)
    }

    /// Parse and fully validate a model held in memory: container (magic, version, sizes,
    /// checksum, manifest, tensor table, finite values), dims, skeleton, every network's shapes,
    /// normalisation statistics and seed states. Never panics.
    pub fn from_bytes(bytes: &[u8]) -> Result<Model, ModelError> {
        let file = ModelFile::from_bytes(bytes)?;
        let fingerprint = crate::model::checksum(bytes);
        Self::from_file(file, fingerprint)
    }

    fn from_file(file: ModelFile, fingerprint: u64) -> Result<Model, ModelError> {
        let m = &file.manifest;
        let net = Networks::resolve(&file)?;
        let d = m.dims;
        m.skeleton
            .validate()
            .map_err(|e| ModelError::Skeleton(e.0))?;
        if m.skeleton.len() != d.joints {
            return Err(ModelError::Skeleton(format!(
                "skeleton has {} joints, dims say {}",
                m.skeleton.len(),
                d.joints
            )));
        }
        let fj = m.facing;
        let idx = [
            fj.left_hip,
            fj.right_hip,
            fj.left_shoulder,
            fj.right_shoulder,
        ];
        if idx.iter().any(|&i| i >= d.joints) || fj.left_hip == fj.right_hip {
            return Err(ModelError::Invalid(format!(
                "facing joints {idx:?} are out of range or degenerate"
            )));
        }
        if let Some(c) = &m.contacts {
            check_contacts(c, &m.skeleton)?;
        }
        check_control(m.control.as_ref(), d.control)?;
        if let Some(s) = m.sampling
            && !s.is_valid()
        {
            return Err(ModelError::Invalid(format!(
                "sampling {s:?}: both scales must be finite and within 0..={}",
                Sampling::MAX
            )));
        }
        if !(m.rate_hz.is_finite() && (1.0..=1000.0).contains(&m.rate_hz)) {
            return Err(ModelError::Invalid(format!(
                "rate_hz {} is outside 1..=1000",
                m.rate_hz
            )));
        }
        if !(m.leaky_slope.is_finite() && (0.0..1.0).contains(&m.leaky_slope)) {
            return Err(ModelError::Invalid(format!(
                "leaky_slope {} is outside [0, 1)",
                m.leaky_slope
            )));
        }
        let [lo, hi] = m.log_sigma_clamp;
        if !(lo.is_finite() && hi.is_finite() && -20.0 <= lo && lo < hi && hi <= 10.0) {
            return Err(ModelError::Invalid(format!(
                "log_sigma_clamp [{lo}, {hi}] must satisfy -20 <= min < max <= 10"
            )));
        }
        let mut seeds = Vec::with_capacity(m.seed_states.len());
        for (i, s) in m.seed_states.iter().enumerate() {
            if s.name.is_empty() || m.seed_states[..i].iter().any(|o| o.name == s.name) {
                return Err(ModelError::Invalid(format!(
                    "seed state name {:?} is empty or used twice",
                    s.name
                )));
            }
            seeds.push(super::net::expect(&file, &s.tensor, &[d.h_layers, d.h])?);
        }
        Ok(Model {
            file,
            net,
            fingerprint,
            seeds,
        })
    }

    /// The model's control (styles and their ranges), `None` for a model without control.
    pub fn control(&self) -> Option<&ControlSpec> {
        self.file.manifest.control.as_ref()
    }

    /// Number of styles (0 for a model without control).
    pub fn style_count(&self) -> usize {
        self.control().map_or(0, |c| c.styles.len())
    }

    /// Index of the style called `name`.
    pub fn style_index(&self, name: &str) -> Option<usize> {
        self.control()?.styles.iter().position(|s| s.name == name)
    }

    /// Name of style `index`.
    pub fn style_name(&self, index: usize) -> Option<&str> {
        Some(self.control()?.styles.get(index)?.name.as_str())
    }

    /// The noise scales of the two latents at temperature 1 (the manifest's `sampling`, or
    /// [`Sampling::PRIOR`] when the file states none).
    pub fn sampling(&self) -> Sampling {
        self.file.manifest.sampling.unwrap_or_default()
    }

    /// The noise scales at temperature 1 of a character that is not directed (no velocity or
    /// turn command: [`ControlSpec::free_sampling`](crate::model::ControlSpec)); the same as
    /// [`sampling`](Self::sampling) when the file states none or takes no control.
    pub fn free_sampling(&self) -> Sampling {
        self.control()
            .and_then(|c| c.free_sampling)
            .unwrap_or_else(|| self.sampling())
    }

    /// A copy of this model sampling with `sampling` instead (same networks and seed states; a
    /// different model: its file bytes, hence its [`fingerprint`](Self::fingerprint), change,
    /// so snapshots of one do not restore into the other). Fails with [`ModelError::Invalid`]
    /// for scales that are not finite or not within `0..=`[`Sampling::MAX`].
    pub fn with_sampling(&self, sampling: Sampling) -> Result<Model, ModelError> {
        let mut m = self.file.manifest.clone();
        m.sampling = Some(sampling);
        Self::from_bytes(&self.file.to_bytes_with(&m))
    }

    /// A copy of this model whose undirected characters sample with `sampling`
    /// ([`free_sampling`](Self::free_sampling); `None`: as directed ones). Errors for a model
    /// without control or scales out of range.
    pub fn with_free_sampling(&self, sampling: Option<Sampling>) -> Result<Model, ModelError> {
        let mut m = self.file.manifest.clone();
        let Some(c) = m.control.as_mut() else {
            return Err(ModelError::Invalid(
                "free sampling needs a model with control".into(),
            ));
        };
        c.free_sampling = sampling;
        Self::from_bytes(&self.file.to_bytes_with(&m))
    }

    /// A copy of this model with another style guidance
    /// ([`ControlSpec::style_guidance`](crate::model::ControlSpec), `0..=10`). Errors for a
    /// model without control or a value out of range.
    pub fn with_style_guidance(&self, g: f32) -> Result<Model, ModelError> {
        let mut m = self.file.manifest.clone();
        let Some(c) = m.control.as_mut() else {
            return Err(ModelError::Invalid(
                "style guidance needs a model with control".into(),
            ));
        };
        c.style_guidance = g;
        Self::from_bytes(&self.file.to_bytes_with(&m))
    }

    /// The manifest (dims, skeleton, provenance, tensor table...).
    pub fn manifest(&self) -> &Manifest {
        &self.file.manifest
    }

    /// Architecture dimensions.
    pub fn dims(&self) -> &Dims {
        &self.file.manifest.dims
    }

    /// The canonical skeleton the model animates.
    pub fn skeleton(&self) -> &Skeleton {
        &self.file.manifest.skeleton
    }

    /// Number of joints of the canonical skeleton.
    pub fn joint_count(&self) -> usize {
        self.file.manifest.dims.joints
    }

    /// Ticks per second.
    pub fn rate_hz(&self) -> f32 {
        self.file.manifest.rate_hz
    }

    /// Names of the seed states, in file order (their index is the seed-state index).
    pub fn seed_state_names(&self) -> impl ExactSizeIterator<Item = &str> {
        self.file
            .manifest
            .seed_states
            .iter()
            .map(|s| s.name.as_str())
    }

    /// Number of seed states.
    pub fn seed_state_count(&self) -> usize {
        self.seeds.len()
    }

    /// Index of the seed state called `name`.
    pub fn seed_state_index(&self, name: &str) -> Option<usize> {
        self.file
            .manifest
            .seed_states
            .iter()
            .position(|s| s.name == name)
    }

    /// The GRU state of seed state `index` (`h_layers * h` values, layer-major).
    pub fn seed_state(&self, index: usize) -> Option<&[f32]> {
        let off = *self.seeds.get(index)?;
        let n = self.dims().h_layers * self.dims().h;
        self.file.data.get(off..off + n)
    }

    /// Total number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.file.parameter_count()
    }

    /// FLOPs of one generation tick (dense layers and GRU).
    pub fn flops_per_tick(&self) -> u64 {
        self.net.flops_per_tick()
    }

    /// A checksum identifying this exact model file (used to match snapshots to models).
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// The resolved networks (feature `internals`).
    #[cfg(feature = "internals")]
    pub fn networks(&self) -> &Networks {
        &self.net
    }

    /// All parameters, the tensor blob (feature `internals`).
    #[cfg(feature = "internals")]
    pub fn params(&self) -> &[f32] {
        &self.file.data
    }

    /// The underlying container (feature `internals`).
    #[cfg(feature = "internals")]
    pub fn file(&self) -> &ModelFile {
        &self.file
    }
}

/// A control spec must match `dims.control` and state finite, ordered ranges and positive
/// scales; style names are unique and non-empty.
fn check_control(c: Option<&ControlSpec>, len: usize) -> Result<(), ModelError> {
    let Some(c) = c else {
        return if len == 0 {
            Ok(())
        } else {
            Err(ModelError::Invalid(format!(
                "dims.control = {len} but the manifest has no control"
            )))
        };
    };
    if c.len() != len {
        return Err(ModelError::Invalid(format!(
            "dims.control = {len} but the control has {} styles (needs {} + 6)",
            c.styles.len(),
            c.styles.len()
        )));
    }
    if c.styles.is_empty() || c.styles.len() > MAX_STYLES {
        return Err(ModelError::Invalid(format!(
            "control has {} styles, expected 1..={MAX_STYLES}",
            c.styles.len()
        )));
    }
    let positive = |v: f32| v.is_finite() && v > 0.0 && v < 1e3;
    if !positive(c.velocity_scale) || !positive(c.turn_scale) {
        return Err(ModelError::Invalid(format!(
            "control scales velocity {} / turn {} must be finite and in (0, 1000)",
            c.velocity_scale, c.turn_scale
        )));
    }
    if !(0.0..=10.0).contains(&c.style_guidance) {
        return Err(ModelError::Invalid(format!(
            "control style guidance {} is outside [0, 10]",
            c.style_guidance
        )));
    }
    if let Some(s) = c.free_sampling
        && !s.is_valid()
    {
        return Err(ModelError::Invalid(format!(
            "control free sampling {s:?}: both scales must be finite and within 0..={}",
            Sampling::MAX
        )));
    }
    if !(0.0..=1.0).contains(&c.dropout) {
        return Err(ModelError::Invalid(format!(
            "control dropout {} is outside [0, 1]",
            c.dropout
        )));
    }
    for (i, st) in c.styles.iter().enumerate() {
        if st.name.is_empty() || c.styles[..i].iter().any(|o| o.name == st.name) {
            return Err(ModelError::Invalid(format!(
                "control style {i} name {:?} is empty or used twice",
                st.name
            )));
        }
        let ordered = |r: [f32; 2], bound: f32| {
            r.iter().all(|v| v.is_finite() && v.abs() <= bound) && r[0] <= r[1]
        };
        if !ordered(st.speed, 20.0) || st.speed[0] < 0.0 || !ordered(st.turn, 20.0) {
            return Err(ModelError::Invalid(format!(
                "control style {:?}: speed {:?} / turn {:?} must be finite ordered ranges \
                 (speed >= 0, both within +-20)",
                st.name, st.speed, st.turn
            )));
        }
        if !(st.minutes.is_finite() && st.minutes >= 0.0) {
            return Err(ModelError::Invalid(format!(
                "control style {:?}: minutes {} must be finite and >= 0",
                st.name, st.minutes
            )));
        }
    }
    Ok(())
}

/// Foot contacts must name leg chains of the skeleton (`upper -> lower -> ankle -> toe`, each
/// the parent of the next) with finite ground heights and a threshold in `(0, 0.5]`.
fn check_contacts(c: &FootContacts, skel: &Skeleton) -> Result<(), ModelError> {
    if !(c.threshold.is_finite() && c.threshold > 0.0 && c.threshold <= 0.5) {
        return Err(ModelError::Invalid(format!(
            "contacts.threshold {} is outside (0, 0.5]",
            c.threshold
        )));
    }
    if c.feet.len() > MAX_FEET {
        return Err(ModelError::Invalid(format!(
            "contacts name {} feet, at most {MAX_FEET} are supported",
            c.feet.len()
        )));
    }
    let parent = |j: usize| skel.parents.get(j).copied().unwrap_or(-1);
    for (i, f) in c.feet.iter().enumerate() {
        let chain = [f.upper, f.lower, f.ankle, f.toe];
        let linked = chain.iter().all(|&j| j > 0 && j < skel.len())
            && parent(f.lower) == f.upper as i32
            && parent(f.ankle) == f.lower as i32
            && parent(f.toe) == f.ankle as i32;
        if !linked {
            return Err(ModelError::Invalid(format!(
                "contacts.feet[{i}] {chain:?} is not a chain upper -> lower -> ankle -> toe \
                 of non-root joints"
            )));
        }
        let h = [f.ankle_ground, f.toe_ground];
        if h.iter().any(|v| !(v.is_finite() && v.abs() <= 2.0)) {
            return Err(ModelError::Invalid(format!(
                "contacts.feet[{i}] ground heights {h:?} must be finite and within +-2 m"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_is_send_sync() {
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<Model>();
    }
}
