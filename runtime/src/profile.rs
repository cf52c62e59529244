//! The detector's profile: the nominal model of a policy's observations and commands that a blob
//! carries in its detector section (blob format 3+), its codec ([`encode`], [`Profile::parse`])
//! and the observation → component map it is read with. The detector that runs on it is
//! [`crate::detect`].
use crate::blob::{U16Table, f32_le, u16_le, u32_le};
use crate::error::BlobError;
use crate::fault::Fault;

/// Detector section version this runtime reads.
pub const DETECTOR_VERSION: u8 = 1;
/// Bytes of the section head.
pub const HEAD_BYTES: usize = 44;
/// Bytes per observation feature.
pub const FEATURE_BYTES: usize = 16;
/// Feature flag: the feature read exactly 0 on nominal episodes (left out of the occlusion check).
pub const FLAG_MAY_ZERO: u32 = 1;
/// Feature flag: the feature repeated its previous value exactly on nominal episodes (left out
/// of the stuck check).
pub const FLAG_MAY_REPEAT: u32 = 2;
/// A blob's nominal profile for detection, borrowed and validated ([`Profile::parse`]).
#[derive(Clone, Copy, Debug)]
pub struct Profile<'a> {
    bytes: &'a [u8],
    pub(crate) obs: usize,
    pub(crate) actions: usize,
    pub(crate) components: usize,
    /// The blob's observation → component map (its topology's `obs_component`).
    obs_component: U16Table<'a>,
}

/// Bytes of a section for `obs` features, `actions` actions and `components` components.
pub const fn section_len(obs: usize, actions: usize, components: usize) -> usize {
    HEAD_BYTES + FEATURE_BYTES * obs + 4 * (components + actions) + 4 * (obs + actions + 1) * obs
}

impl<'a> Profile<'a> {
    /// Validates a section against the blob's dimensions: version, sizes, every parameter
    /// finite and in range. Nothing panics, whatever the bytes.
    /// `obs_component` is the blob's observation → component map, which the detector groups
    /// features by.
    pub fn parse(bytes: &'a [u8], obs: usize, actions: usize, components: usize, obs_component: U16Table<'a>) -> Result<Self, BlobError> {
        if obs_component.len() != obs || obs_component.iter().any(|c| c >= components) {
            return Err(BlobError::bad("detector observation map"));
        }
        if bytes.len() < HEAD_BYTES {
            return Err(BlobError::Malformed { field: "detector" });
        }
        if bytes[0] != DETECTOR_VERSION || bytes[1] != 0 {
            return Err(BlobError::BadValue { what: "detector version", value: bytes[0].into() });
        }
        let dims = [usize::from(u16_le(bytes, 2)), usize::from(u16_le(bytes, 4)), usize::from(u16_le(bytes, 6))];
        if dims != [obs, actions, components] {
            return Err(BlobError::bad("detector dimensions"));
        }
        if bytes.len() != section_len(obs, actions, components) {
            return Err(BlobError::Malformed { field: "detector length" });
        }
        let p = Profile { bytes, obs, actions, components, obs_component };
        let positive = |x: f32| x.is_finite() && x > 0.0;
        p.params().check().map_err(BlobError::bad)?;
        if p.episodes() == 0 {
            return Err(BlobError::bad("detector confirm or episodes"));
        }
        for i in 0..obs {
            let ok = p.level(i).is_finite() && p.spread(i).is_finite() && p.spread(i) >= 0.0 && positive(p.sigma(i));
            if !ok || p.flags(i) & !(FLAG_MAY_ZERO | FLAG_MAY_REPEAT) != 0 {
                return Err(BlobError::bad("detector feature"));
            }
        }
        if !(0..components + actions).all(|h| positive(p.threshold_at(h))) {
            return Err(BlobError::bad("detector threshold"));
        }
        let model = HEAD_BYTES + FEATURE_BYTES * obs + 4 * (components + actions);
        if (0..(obs + actions + 1) * obs).any(|k| !f32_le(bytes, model + 4 * k).is_finite()) {
            return Err(BlobError::bad("detector predictor"));
        }
        Ok(p)
    }
    /// The section's bytes (what the writer copies into a rewritten blob).
    #[inline]
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }
    /// Component of observation feature `i` (`None` out of range).
    #[inline(always)]
    pub fn component_of(&self, i: usize) -> Option<usize> {
        (i < self.obs).then(|| self.obs_component.get(i))
    }
    /// Observation features.
    #[inline]
    pub fn obs(&self) -> usize {
        self.obs
    }
    /// Its parameters.
    #[inline]
    pub fn params(&self) -> DetectorParams {
        DetectorParams {
            kappa: self.kappa(),
            kappa_isolation: self.kappa_isolation(),
            cap: self.cap(),
            confirm: self.confirm(),
            bias_ratio: self.bias_ratio(),
            changed_share: self.changed_share(),
            memory: self.memory(),
            adapt: self.adapt(),
        }
    }
    /// Penalty per dimension of a hypothesis.
    #[inline]
    pub(crate) fn kappa(&self) -> f32 {
        f32_le(self.bytes, 8)
    }
    /// Penalty per dimension of the isolation statistics.
    #[inline]
    pub(crate) fn kappa_isolation(&self) -> f32 {
        f32_le(self.bytes, 40)
    }
    /// Cap of one feature's squared normalised residual per step.
    #[inline]
    pub(crate) fn cap(&self) -> f32 {
        f32_le(self.bytes, 12)
    }
    /// Steps an exact signature must last.
    #[inline]
    pub(crate) fn confirm(&self) -> u16 {
        u16_le(self.bytes, 16)
    }
    /// Nominal episodes behind the profile.
    #[inline]
    pub fn episodes(&self) -> u16 {
        u16_le(self.bytes, 18)
    }
    /// Their first seed.
    #[inline]
    pub fn seed(&self) -> u32 {
        u32_le(self.bytes, 20)
    }
    /// Sign consistency at or above which a sensor fault is called biased.
    #[inline]
    pub(crate) fn bias_ratio(&self) -> f32 {
        f32_le(self.bytes, 24)
    }
    /// Below this share of the excess energy explained by the suspect, "conditions changed"
    /// (0: never).
    #[inline]
    pub(crate) fn changed_share(&self) -> f32 {
        f32_le(self.bytes, 28)
    }
    /// Decay per step of the isolation statistics.
    #[inline]
    pub(crate) fn memory(&self) -> f32 {
        f32_le(self.bytes, 32)
    }
    /// Decay per step of the residuals' adapted level and scale (0: no adaptation).
    #[inline]
    pub(crate) fn adapt(&self) -> f32 {
        f32_le(self.bytes, 36)
    }
    #[inline]
    fn feature(&self, i: usize, k: usize) -> u32 {
        u32_le(self.bytes, HEAD_BYTES + FEATURE_BYTES * i + 4 * k)
    }
    /// Feature `i`'s nominal level (mean).
    #[inline]
    pub fn level(&self, i: usize) -> f32 {
        f32::from_bits(self.feature(i, 0))
    }
    /// Feature `i`'s nominal spread (standard deviation): the unit of noisy and biased sensors.
    #[inline]
    pub fn spread(&self, i: usize) -> f32 {
        f32::from_bits(self.feature(i, 1))
    }
    /// Feature `i`'s nominal one-step residual scale.
    #[inline]
    pub fn sigma(&self, i: usize) -> f32 {
        f32::from_bits(self.feature(i, 2))
    }
    /// Feature `i`'s flags ([`FLAG_MAY_ZERO`], [`FLAG_MAY_REPEAT`]).
    #[inline]
    pub fn flags(&self, i: usize) -> u32 {
        self.feature(i, 3)
    }
    #[inline]
    fn threshold_at(&self, h: usize) -> f32 {
        f32_le(self.bytes, HEAD_BYTES + FEATURE_BYTES * self.obs + 4 * h)
    }
    /// The alarm threshold of `fault`'s hypothesis (0 for an index out of range).
    #[inline]
    pub fn threshold(&self, fault: Fault) -> f32 {
        match fault {
            Fault::Sensor(c) if c < self.components => self.threshold_at(c),
            Fault::Actuator(a) if a < self.actions => self.threshold_at(self.components + a),
            _ => 0.0,
        }
    }
    /// Predictor weight of input `k` (features, actions, then the constant) on feature `i`.
    #[inline]
    pub fn weight(&self, k: usize, i: usize) -> f32 {
        let model = HEAD_BYTES + FEATURE_BYTES * self.obs + 4 * (self.components + self.actions);
        f32_le(self.bytes, model + 4 * (k * self.obs + i))
    }
}

/// The parameters of the detector a profile carries beside its fitted statistics, with their
/// one range check ([`DetectorParams::check`]). Serialized with its figures widened to f64,
/// as every product writes them.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DetectorParams {
    /// Penalty per dimension of a hypothesis (κ).
    #[serde(with = "wide")]
    pub kappa: f32,
    /// Penalty per dimension of the isolation statistics (κᵢ).
    #[serde(with = "wide")]
    pub kappa_isolation: f32,
    /// Cap of one feature's squared normalised residual per step.
    #[serde(with = "wide")]
    pub cap: f32,
    /// Steps an exact signature (all zeros, all repeated) must last.
    pub confirm: u16,
    /// Sign consistency at or above which a sensor fault is called biased.
    #[serde(with = "wide")]
    pub bias_ratio: f32,
    /// Below this share of the excess energy explained by the suspect, "conditions changed"
    /// (0: never).
    #[serde(with = "wide")]
    pub changed_share: f32,
    /// Decay per step of the isolation statistics (λ).
    #[serde(with = "wide")]
    pub memory: f32,
    /// Decay per step of the residuals' adapted level and scale (0: no adaptation).
    #[serde(with = "wide")]
    pub adapt: f32,
}

/// One of the detector's parameters as a front end names, shows and sets it
/// ([`DetectorParams::PARAMS`]).
#[derive(Clone, Copy)]
pub struct Param {
    /// The field's name (its key in the products' JSON).
    pub name: &'static str,
    /// Its flag (`--kappa-isolation`: the name in kebab-case).
    pub flag: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// Its value in a parameter set (for showing it, e.g. a default).
    pub get: fn(&DetectorParams) -> f64,
    /// Sets it from its text (a number of the field's type); false when the text is not one.
    /// The ranges are [`DetectorParams::check`]'s.
    pub set: fn(&mut DetectorParams, &str) -> bool,
}

impl core::fmt::Debug for Param {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name)
    }
}

/// The [`Param`] of field `$field` of [`DetectorParams`], flagged `--$flag`.
macro_rules! param {
    ($field:ident, $flag:literal, $doc:literal) => {
        Param { name: stringify!($field), flag: $flag, doc: $doc, get: |p| p.$field as f64, set: |p, t| parse(t, &mut p.$field) }
    };
}

/// Parses `text` into `field`; false (and `field` unchanged) when it is not a value of its type.
fn parse<T: core::str::FromStr>(text: &str, field: &mut T) -> bool {
    text.parse().map(|v| *field = v).is_ok()
}

impl DetectorParams {
    /// What `gnrel detect` and `gnrel calibrate --detector` fit with unless told otherwise
    /// (docs/detect.md).
    pub const DEFAULT: DetectorParams = DetectorParams {
        kappa: 2.0,
        kappa_isolation: 2.5,
        cap: 25.0,
        confirm: 2,
        bias_ratio: 0.25,
        changed_share: 0.0,
        memory: 0.9,
        adapt: 0.999,
    };

    /// `Ok` when every parameter is in its range: κ, κᵢ and the cap finite and > 0, confirm
    /// ≥ 1, the bias ratio in (0, 1), the changed share in \[0, 1), the memory in (0, 1), the
    /// adaptation in \[0, 1); else what is out of range.
    /// Every parameter as a front end names and sets it (the CLI's `--kappa`, … flags are made
    /// from this list), in field order.
    pub const PARAMS: [Param; 8] = [
        param!(kappa, "kappa", "Penalty per dimension of a hypothesis (κ)"),
        param!(kappa_isolation, "kappa-isolation", "Penalty per dimension of the isolation statistics (κᵢ)"),
        param!(cap, "cap", "Cap of one feature's squared normalised residual per step"),
        param!(confirm, "confirm", "Steps an exact signature (all zeros, all repeated) must last"),
        param!(bias_ratio, "bias-ratio", "Sign consistency at or above which a sensor fault is called biased"),
        param!(
            changed_share,
            "changed-share",
            "Share of the residual's excess energy below which the verdict is \"conditions changed\" (0: never)"
        ),
        param!(memory, "memory", "Decay per step of the isolation statistics (λ)"),
        param!(adapt, "adapt", "Decay per step of each feature's adapted residual level and scale (0: no adaptation)"),
    ];

    /// The range checks of every parameter.
    pub fn check(&self) -> Result<(), &'static str> {
        let positive = |x: f32| x.is_finite() && x > 0.0;
        if !positive(self.kappa) || !positive(self.cap) || !positive(self.kappa_isolation) {
            return Err("detector kappa or cap");
        }
        if self.confirm == 0 {
            return Err("detector confirm or episodes");
        }
        if !(self.bias_ratio > 0.0 && self.bias_ratio < 1.0) {
            return Err("detector bias ratio");
        }
        if !((0.0..1.0).contains(&self.changed_share) && self.memory > 0.0 && self.memory < 1.0) {
            return Err("detector changed share or memory");
        }
        if !(self.adapt >= 0.0 && self.adapt < 1.0) {
            return Err("detector adaptation");
        }
        Ok(())
    }
}

/// An f32 written and read as an f64 (what the products hold).
mod wide {
    pub(super) fn serialize<S: serde::Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(f64::from(*x))
    }
    pub(super) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        let x: f64 = serde::Deserialize::deserialize(d)?;
        Ok(x as f32)
    }
}

/// What a writer puts into a detector section ([`encode`]).
#[derive(Clone, Copy, Debug)]
pub struct ProfileSpec<'s> {
    /// The parameters.
    pub params: DetectorParams,
    /// Nominal episodes behind the profile.
    pub episodes: u16,
    /// Their first seed.
    pub seed: u32,
    /// Per feature: level.
    pub level: &'s [f32],
    /// Per feature: spread.
    pub spread: &'s [f32],
    /// Per feature: residual scale.
    pub sigma: &'s [f32],
    /// Per feature: flags.
    pub flags: &'s [u32],
    /// Thresholds: components, then actions.
    pub thresholds: &'s [f32],
    /// Predictor, `(O + A + 1) × O` row-major.
    pub model: &'s [f32],
    /// Actions `A`.
    pub actions: usize,
}

/// Bytes [`encode`] writes for `spec`.
pub fn encoded_len(spec: &ProfileSpec<'_>) -> usize {
    let obs = spec.level.len();
    section_len(obs, spec.actions, spec.thresholds.len().saturating_sub(spec.actions))
}

/// Writes `spec` as a detector section into `out`; `None` when the lengths disagree, a count
/// exceeds `u16` or `out` is too short. The result is validated by [`Profile::parse`] only when
/// read.
pub fn encode(spec: &ProfileSpec<'_>, out: &mut [u8]) -> Option<usize> {
    let obs = spec.level.len();
    let components = spec.thresholds.len().checked_sub(spec.actions)?;
    let same = [spec.spread.len(), spec.sigma.len(), spec.flags.len()].iter().all(|&n| n == obs);
    if !same || spec.model.len() != (obs + spec.actions + 1) * obs {
        return None;
    }
    let n = encoded_len(spec);
    let out = out.get_mut(..n)?;
    let u16_of = |v: usize| u16::try_from(v).ok();
    out.fill(0);
    out[0] = DETECTOR_VERSION;
    out[2..4].copy_from_slice(&u16_of(obs)?.to_le_bytes());
    out[4..6].copy_from_slice(&u16_of(spec.actions)?.to_le_bytes());
    out[6..8].copy_from_slice(&u16_of(components)?.to_le_bytes());
    let k = &spec.params;
    out[8..12].copy_from_slice(&k.kappa.to_le_bytes());
    out[12..16].copy_from_slice(&k.cap.to_le_bytes());
    out[16..18].copy_from_slice(&k.confirm.to_le_bytes());
    out[18..20].copy_from_slice(&spec.episodes.to_le_bytes());
    out[20..24].copy_from_slice(&spec.seed.to_le_bytes());
    out[24..28].copy_from_slice(&k.bias_ratio.to_le_bytes());
    out[28..32].copy_from_slice(&k.changed_share.to_le_bytes());
    out[32..36].copy_from_slice(&k.memory.to_le_bytes());
    out[36..40].copy_from_slice(&k.adapt.to_le_bytes());
    out[40..44].copy_from_slice(&k.kappa_isolation.to_le_bytes());
    let mut at = HEAD_BYTES;
    for i in 0..obs {
        for v in [spec.level[i].to_bits(), spec.spread[i].to_bits(), spec.sigma[i].to_bits(), spec.flags[i]] {
            out[at..at + 4].copy_from_slice(&v.to_le_bytes());
            at += 4;
        }
    }
    for v in spec.thresholds.iter().chain(spec.model) {
        out[at..at + 4].copy_from_slice(&v.to_le_bytes());
        at += 4;
    }
    Some(at)
}
