//! The learner's fixed feature map: which signal goes to which RBF axis, and the normalized
//! features of observations and actions (paper eq. 18–21) built from [`crate::rbf`]'s
//! per-dimension factors.
//!
//! The critic's features are `φ(s,a) = φ_s ⊗ φ_a` ([`crate::critic`]); the actor's are `φ_s`
//! ([`crate::actor`]). State features take the binary signals first, then the continuous ones;
//! action features the continuous actions first, then the binary ones; within the product
//! grid the last dimension varies fastest.
//!
//! # Guarantees
//! Fixed at construction from the configured ranges and widths (only weights are learned,
//! paper section 4); [`Features::digest`] identifies them, so a snapshot learned with other
//! features is refused. For finite inputs every feature vector is finite, in `[0, 1]`, and
//! sums to 1 up to rounding. Nothing here allocates or panics.

use crate::actor::PolicyAt;
use crate::codec::crc32_update;
use crate::config::{Config, ConfigError, Range};
use crate::io::{Action, Observation};
use crate::rbf::{self, ContinuousAxis, ExpectedFactors, FactorTable};

/// The RBF axes of `SC` continuous state signals and `AC` continuous actions with `NC`
/// centers each, the binary factors, and the factor table they share.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Features<const SC: usize, const AC: usize, const NC: usize> {
    state_axes: [ContinuousAxis<NC>; SC],
    action_axes: [ContinuousAxis<NC>; AC],
    /// `[0, 1]` axis with the continuous width, for the `E_π[φ_a]` table.
    unit_axis: ContinuousAxis<NC>,
    action_ranges: [Range; AC],
    /// Normalized factors of a binary dimension, for the values false and true.
    binary: [[f32; 2]; 2],
    /// Normalized factors of a continuous dimension, tabulated (shared by all of them).
    factors: FactorTable<NC>,
    /// CRC-32 of every axis' `min`, `1/span` and `β`, then the binary `β`.
    digest: u32,
}

impl<const SC: usize, const AC: usize, const NC: usize> Features<SC, AC, NC> {
    /// The feature map of `config`: centers evenly spaced over each range, the configured
    /// widths (`β = 1/(2σ²)`, σ a fraction of the center spacing).
    ///
    /// # Errors
    /// [`ConfigError::StateRange`] or [`ConfigError::ActionRange`] for a range that is not
    /// finite with `min < max`.
    pub(crate) fn new(config: &Config<SC, AC>) -> Result<Self, ConfigError> {
        let h = &config.hyper;
        let spacing = 1.0 / (NC - 1) as f32;
        let sc = h.continuous_width * spacing;
        let beta_c = 1.0 / (2.0 * sc * sc);
        let beta_b = 1.0 / (2.0 * h.binary_width * h.binary_width);
        let unit_axis = ContinuousAxis::new(0.0, 1.0, beta_c);
        let mut state_axes = [unit_axis; SC];
        for (i, (ax, r)) in state_axes.iter_mut().zip(&config.state_ranges).enumerate() {
            let inv = r.inv_span().ok_or(ConfigError::StateRange { index: i })?;
            *ax = ContinuousAxis::new(r.min, inv, beta_c);
        }
        let mut action_axes = [unit_axis; AC];
        for (i, (ax, r)) in action_axes
            .iter_mut()
            .zip(&config.action_ranges)
            .enumerate()
        {
            let inv = r.inv_span().ok_or(ConfigError::ActionRange { index: i })?;
            *ax = ContinuousAxis::new(r.min, inv, beta_c);
        }
        let mut digest = 0;
        for ax in state_axes.iter().chain(action_axes.iter()) {
            for v in [ax.min, ax.inv_span, ax.beta] {
                digest = crc32_update(digest, &v.to_le_bytes());
            }
        }
        digest = crc32_update(digest, &beta_b.to_le_bytes());
        Ok(Self {
            state_axes,
            action_axes,
            unit_axis,
            action_ranges: config.action_ranges,
            binary: rbf::binary_factors(beta_b),
            factors: FactorTable::new(&unit_axis),
            digest,
        })
    }

    /// Identifies the features (ranges and widths) for snapshots.
    pub(crate) fn digest(&self) -> u32 {
        self.digest
    }

    /// `[0, 1]` axis with the continuous width.
    pub(crate) fn unit_axis(&self) -> &ContinuousAxis<NC> {
        &self.unit_axis
    }

    /// Normalized state features `φ_s` (eq. 21) of `obs`, `FA = 2^SB · NC^SC` of them.
    pub(crate) fn state<const SB: usize, const FA: usize>(
        &self,
        obs: &Observation<SB, SC>,
    ) -> [f32; FA] {
        let mut ps = [0.0f32; FA];
        ps[0] = 1.0;
        let mut len = 1;
        for &b in &obs.binary {
            len = rbf::expand(&mut ps, len, &self.binary[b as usize]);
        }
        for (ax, &x) in self.state_axes.iter().zip(&obs.continuous) {
            len = rbf::expand(&mut ps, len, &self.factors.at(ax.normalize(x)));
        }
        ps
    }

    /// Normalized action features `φ_a` of continuous actions `u` (normalized to `[0, 1]`)
    /// and binary actions `binary`, `FX = NC^AC · 2^AD` of them.
    pub(crate) fn action<const AD: usize, const FX: usize>(
        &self,
        u: &[f32; AC],
        binary: &[bool; AD],
    ) -> [f32; FX] {
        let mut pa = [0.0f32; FX];
        pa[0] = 1.0;
        let mut len = 1;
        for &ui in u {
            len = rbf::expand(&mut pa, len, &self.factors.at(ui));
        }
        for &b in binary {
            len = rbf::expand(&mut pa, len, &self.binary[b as usize]);
        }
        pa
    }

    /// `E_π[φ_a] = ⊗_d E_π[φ_{a_d}]` at a state with policy `pol`: exact for binary actions,
    /// from the Gauss–Hermite table `expected` for the Gaussian ones (eq. 15; see
    /// [`crate::agent`]).
    pub(crate) fn expected_action<const AD: usize, const FX: usize>(
        &self,
        expected: &ExpectedFactors<NC>,
        pol: &PolicyAt<AC, AD>,
    ) -> [f32; FX] {
        let mut pa = [0.0f32; FX];
        pa[0] = 1.0;
        let mut len = 1;
        for &m in &pol.mu {
            len = rbf::expand(&mut pa, len, &expected.at(m));
        }
        for &p in &pol.p_true {
            let [f0, f1] = self.binary;
            let f = [(1.0 - p) * f0[0] + p * f1[0], (1.0 - p) * f0[1] + p * f1[1]];
            len = rbf::expand(&mut pa, len, &f);
        }
        pa
    }

    /// The continuous actions of `action` normalized to `[0, 1]` (clamped).
    pub(crate) fn normalize_action<const AD: usize>(&self, action: &Action<AC, AD>) -> [f32; AC] {
        let mut u = [0.0f32; AC];
        for ((ui, ax), &x) in u.iter_mut().zip(&self.action_axes).zip(&action.continuous) {
            *ui = ax.normalize(x);
        }
        u
    }

    /// Continuous action `k`'s value `x` normalized to `[0, 1]` (clamped); `None` past `AC`.
    pub(crate) fn normalize(&self, k: usize, x: f32) -> Option<f32> {
        self.action_axes.get(k).map(|ax| ax.normalize(x))
    }

    /// Normalized value `u` of continuous action `i` in the action's unit.
    pub(crate) fn denormalize(&self, i: usize, u: f32) -> f32 {
        match self.action_ranges.get(i) {
            Some(r) => r.min + (r.max - r.min) * u,
            None => u,
        }
    }
}
