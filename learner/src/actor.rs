//! The hybrid actor (paper eq. 23–24) and its update (eq. 12–16, 22).
//!
//! # Policy
//! All policy features are the state grid `φ_s ∈ ℝ^FA` ([`crate::rbf`]). The action dimensions
//! are drawn independently, as the paper does (`A = A_d × A_c`):
//! - each binary action `d` by Gibbs sampling over its two values (eq. 23) with preferences
//!   `h_{d,k} = θ_{d,k}ᵀ φ_s`: `π(k|s) = e^{h_k} / (e^{h_0} + e^{h_1})`;
//! - each continuous action `c` from `N(μ_c, σ²)` with `μ_c = θ_cᵀ φ_s` (eq. 24 with
//!   `Σ = σ² I`), in units normalized to the action's range (`[0, 1]`), and the sample clamped
//!   to the range; optionally the mean is held inside the range (see the deviations).
//!
//! # Score `ψ = ∇_θ log π(a|s)` (`Actor::score_coefficients`)
//! `ψ` has the form `coef ⊗ φ_s` with `coef_{d,k} = 1[a_d = k] − π(k|s)` and
//! `coef_c = (a_c − μ_c) / σ²`; it is checked against finite differences in the tests.
//!
//! # Updates
//! - [`ActorUpdate::PolicyGradient`] (eq. 12, 16): `θ ← θ + α_θ Â ψ̃` with an advantage
//!   estimate `Â` (eq. 13, see [`crate::Advantage`]). `ψ̃` equals `ψ` except that the Gaussian
//!   block is multiplied by `σ²`, i.e. it uses `(a − μ) φ_s`. That is the natural gradient for
//!   the mean of a Gaussian (its Fisher information is `1/σ²`) and keeps the step size from
//!   growing as `1/σ²` when exploration decays.
//! - [`ActorUpdate::NaturalCompatible`] (eq. 22, natural actor-critic with compatible
//!   features, Bhatnagar et al. 2009 alg. 3): an advantage model `Â ≈ wᵀψ` over the compatible
//!   features `ψ` is fitted by normalized LMS, `w ← w + α_w (Â − wᵀψ) ψ / (1 + ψᵀψ)`, and the
//!   policy follows `θ ← θ + α_θ w`. The paper writes eq. 22 with the critic's `ω`; that is only
//!   the natural gradient when the critic's features are the compatible ones, and the RBF
//!   critic's are not, hence the separate `w` of the actor's size. The normalization
//!   `1 + ψᵀψ` (NLMS) is our addition: it makes the fit stable for any σ.
//!
//! # Deviations and guarantees
//! - Continuous means start at mid-range (θ_c = ½; because `Σ φ_s = 1` this puts μ = ½), not at
//!   zero as in the paper's step 1, which with normalized features would put every continuous
//!   action at its range minimum and half of the first samples on the clamp.
//! - Clamping makes the executed distribution a Gaussian with point masses at the bounds; the
//!   score of the unclamped Gaussian is used for the clamped action (standard practice).
//! - With [`crate::HyperParameters::mean_in_range`] (and always for a [`crate::Credit::Cycle`]
//!   action) the mean is held inside the range: `μ` is `θᵀφ_s` clamped to `[0, 1]`, and a
//!   policy-gradient step that would move `θᵀφ_s` further outside the range at the updated
//!   state is dropped (a projected gradient). Without it a mean that has left the range
//!   explores only its clamped bound (every sample is the bound), the score `(a − μ)` is the
//!   same for every sample and the actor can no longer find an optimum that moves back
//!   inside, as after a plant drift.
//! - A continuous action that did not take effect in its period (the caller says so: e.g. a
//!   pump's priming time, latched only when a cycle starts) contributes nothing to the actor's
//!   step: its sample carried no information about the reward.
//! - The learner calls the updates only with a finite advantage; every parameter is clamped to
//!   `±WEIGHT_LIMIT`, so parameters and means stay finite. Nothing panics or allocates.

use crate::codec::{Reader, Writer};
use crate::critic::{WEIGHT_LIMIT, clamp_weight};
use crate::math;
use crate::rbf::clamp01;
use rand::Rng;

/// How the actor follows the critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActorUpdate {
    /// Vanilla policy gradient with the advantage estimate (eq. 12–16).
    PolicyGradient,
    /// Natural actor-critic with compatible features, `θ ← θ + α w` (eq. 22).
    NaturalCompatible,
}

/// Policy parameters: one weight vector over `φ_s` per continuous action and per value of each
/// binary action. The same shape holds the compatible-feature weights `w` of eq. 22.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Params<const FA: usize, const AC: usize, const AD: usize> {
    pub(crate) c: [[f32; FA]; AC],
    pub(crate) d: [[[f32; FA]; 2]; AD],
}

impl<const FA: usize, const AC: usize, const AD: usize> Params<FA, AC, AD> {
    /// Number of parameters, `FA · (AC + 2·AD)`.
    pub(crate) const LEN: usize = FA * (AC + 2 * AD);

    pub(crate) const fn filled(c: f32) -> Self {
        Self {
            c: [[c; FA]; AC],
            d: [[[0.0; FA]; 2]; AD],
        }
    }

    /// Continuous rows, then per binary action the rows of false and true.
    fn save(&self, w: &mut Writer<'_>) {
        for row in &self.c {
            w.f32s(row);
        }
        for pair in &self.d {
            w.f32s(&pair[0]);
            w.f32s(&pair[1]);
        }
    }

    /// Reads what [`Self::save`] wrote.
    fn load(&mut self, r: &mut Reader<'_>) {
        for row in &mut self.c {
            r.f32s(row);
        }
        for pair in &mut self.d {
            r.f32s(&mut pair[0]);
            r.f32s(&mut pair[1]);
        }
    }
}

/// Coefficients of `ψ = coef ⊗ φ_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Coefficients<const AC: usize, const AD: usize> {
    pub(crate) c: [f32; AC],
    /// `[coef for value false, coef for value true]`.
    pub(crate) d: [[f32; 2]; AD],
}

/// What the policy is at one state (cached with a decision until it is learned from).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PolicyAt<const AC: usize, const AD: usize> {
    /// Gaussian means, normalized units.
    pub(crate) mu: [f32; AC],
    /// `π(true | s)` per binary action.
    pub(crate) p_true: [f32; AD],
    /// Exploration σ at decision time, normalized units.
    pub(crate) sigma: f32,
}

impl<const AC: usize, const AD: usize> PolicyAt<AC, AD> {
    /// Draws an action: continuous ones normalized, `clamp(μ + σZ, 0, 1)` with `Z` from the
    /// polar method two at a time (eq. 24), then each binary one true with `π(true|s)`
    /// (eq. 23).
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> ([f32; AC], [bool; AD]) {
        let mut u = [0.0f32; AC];
        let mut i = 0;
        while i < AC {
            let (z0, z1) = math::standard_normal_pair(rng);
            u[i] = clamp01(self.mu[i] + self.sigma * z0);
            if i + 1 < AC {
                u[i + 1] = clamp01(self.mu[i + 1] + self.sigma * z1);
            }
            i += 2;
        }
        let mut binary = [false; AD];
        for (b, &p) in binary.iter_mut().zip(&self.p_true) {
            *b = math::uniform(rng) < p;
        }
        (u, binary)
    }
}

/// The actor: policy parameters θ and compatible weights w.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Actor<const FA: usize, const AC: usize, const AD: usize> {
    pub(crate) theta: Params<FA, AC, AD>,
    pub(crate) w: Params<FA, AC, AD>,
}

impl<const FA: usize, const AC: usize, const AD: usize> Actor<FA, AC, AD> {
    /// Number of `f32`s in a snapshot: θ, then w.
    pub(crate) const SNAPSHOT_F32S: usize = 2 * Params::<FA, AC, AD>::LEN;

    pub(crate) const fn new() -> Self {
        Self {
            theta: Params::filled(0.5),
            w: Params::filled(0.0),
        }
    }

    /// Writes θ, then w ([`crate::snapshot`]).
    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        self.theta.save(w);
        self.w.save(w);
    }

    /// Reads what [`Self::save`] wrote.
    pub(crate) fn load(&mut self, r: &mut Reader<'_>) {
        self.theta.load(r);
        self.w.load(r);
    }

    /// Means and binary probabilities at state features `ps`.
    /// `in_range[k]` holds the mean of continuous action `k` inside its range.
    pub(crate) fn policy(
        &self,
        ps: &[f32; FA],
        sigma: f32,
        in_range: &[bool; AC],
    ) -> PolicyAt<AC, AD> {
        let mut mu = crate::critic::dots(ps, self.theta.c.each_ref());
        for (m, &held) in mu.iter_mut().zip(in_range) {
            if held {
                *m = clamp01(*m);
            }
        }
        let mut p_true = [0.0f32; AD];
        for (p, th) in p_true.iter_mut().zip(&self.theta.d) {
            let [h0, h1] = crate::critic::dots(ps, th.each_ref());
            *p = sigmoid(h1 - h0);
        }
        PolicyAt { mu, p_true, sigma }
    }

    /// A cycle-level step ([`crate::cycle`]) on continuous action `k` at latched state
    /// features `ps`: `θ_k ← θ_k + step · (ρ·1 + (1 − ρ) φ_s/‖φ_s‖²)` with `ρ = spread`,
    /// which moves `θ_kᵀφ_s` by `step` (the features sum to 1) and the mean at every other
    /// state by at least `ρ · step`; dropped when it would push that mean further out of
    /// `[0, 1]` (as with `mean_in_range`).
    pub(crate) fn cycle_step(&mut self, k: usize, ps: &[f32; FA], step: f32, spread: f32) {
        let Some(theta) = self.theta.c.get_mut(k) else {
            return;
        };
        let raw = crate::critic::dot(theta, ps);
        let pp = crate::critic::dot(ps, ps);
        let outward = (raw >= 1.0 && step > 0.0) || (raw <= 0.0 && step < 0.0);
        if !outward && pp > 0.0 {
            let shared = spread * step;
            let g = (1.0 - spread) * step / pp;
            for (t, &p) in theta.iter_mut().zip(ps) {
                *t = clamp_weight(*t + shared + g * p);
            }
        }
    }

    /// Coefficients of the exact score `∇_θ log π(a|s)` for the normalized applied action.
    pub(crate) fn score_coefficients(
        pol: &PolicyAt<AC, AD>,
        applied_u: &[f32; AC],
        applied_b: &[bool; AD],
    ) -> Coefficients<AC, AD> {
        let inv_var = 1.0 / (pol.sigma * pol.sigma);
        let mut c = [0.0f32; AC];
        for ((k, &a), &m) in c.iter_mut().zip(applied_u).zip(&pol.mu) {
            *k = (a - m) * inv_var;
        }
        let mut d = [[0.0f32; 2]; AD];
        for ((k, &b), &p) in d.iter_mut().zip(applied_b).zip(&pol.p_true) {
            let y = if b { 1.0 } else { 0.0 };
            *k = [p - y, y - p];
        }
        Coefficients { c, d }
    }

    /// One actor step with advantage estimate `adv` (finite, checked by the caller);
    /// continuous dimensions whose `took_effect` is false are left out of it.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn update(
        &mut self,
        ps: &[f32; FA],
        pol: &PolicyAt<AC, AD>,
        applied_u: &[f32; AC],
        applied_b: &[bool; AD],
        took_effect: &[bool; AC],
        adv: f32,
        mode: ActorUpdate,
        in_range: &[bool; AC],
        alpha_theta: f32,
        alpha_w: f32,
    ) {
        let mut coef = Self::score_coefficients(pol, applied_u, applied_b);
        for (k, &effect) in coef.c.iter_mut().zip(took_effect) {
            if !effect {
                *k = 0.0;
            }
        }
        match mode {
            ActorUpdate::PolicyGradient => {
                let var = pol.sigma * pol.sigma;
                let g = alpha_theta * adv;
                // A backstop: with σ ≥ MIN_SIGMA and a finite advantage every step is finite.
                let finite = coef.c.iter().all(|k| (g * k * var).is_finite())
                    && coef.d.iter().flatten().all(|k| (g * k).is_finite());
                if !finite {
                    return;
                }
                for ((th, &k), &held) in self.theta.c.iter_mut().zip(&coef.c).zip(in_range) {
                    // Projection: φ_s ≥ 0, so the step moves this state's θᵀφ_s by the sign
                    // of `g·k`; a step further out of [0, 1] is dropped.
                    let step = g * k * var;
                    if held {
                        let raw = crate::critic::dot(th, ps);
                        if (raw >= 1.0 && step > 0.0) || (raw <= 0.0 && step < 0.0) {
                            continue;
                        }
                    }
                    axpy(th, step, ps);
                }
                for (th, k) in self.theta.d.iter_mut().zip(&coef.d) {
                    axpy(&mut th[0], g * k[0], ps);
                    axpy(&mut th[1], g * k[1], ps);
                }
            }
            ActorUpdate::NaturalCompatible => {
                // wᵀψ and ψᵀψ from the rank-one form ψ = coef ⊗ φ_s.
                let mut pred = 0.0;
                let mut coef2 = 0.0;
                for (w, &k) in self.w.c.iter().zip(&coef.c) {
                    pred += k * crate::critic::dot(w, ps);
                    coef2 += k * k;
                }
                for (w, k) in self.w.d.iter().zip(&coef.d) {
                    pred +=
                        k[0] * crate::critic::dot(&w[0], ps) + k[1] * crate::critic::dot(&w[1], ps);
                    coef2 += k[0] * k[0] + k[1] * k[1];
                }
                let norm = 1.0 + coef2 * crate::critic::dot(ps, ps);
                let g = alpha_w * (adv - pred) / norm;
                if !g.is_finite() {
                    return;
                }
                for (w, &k) in self.w.c.iter_mut().zip(&coef.c) {
                    axpy(w, g * k, ps);
                }
                for (w, k) in self.w.d.iter_mut().zip(&coef.d) {
                    axpy(&mut w[0], g * k[0], ps);
                    axpy(&mut w[1], g * k[1], ps);
                }
                for (th, w) in self.theta.c.iter_mut().zip(&self.w.c) {
                    axpy(th, alpha_theta, w);
                }
                for (th, w) in self.theta.d.iter_mut().zip(&self.w.d) {
                    axpy(&mut th[0], alpha_theta, &w[0]);
                    axpy(&mut th[1], alpha_theta, &w[1]);
                }
            }
        }
    }
}

/// `y ← clamp(y + a·x)`.
#[inline]
fn axpy<const N: usize>(y: &mut [f32; N], a: f32, x: &[f32; N]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi = clamp_weight(*yi + a * xi);
    }
}

/// `1 / (1 + e^{-x})`, total: saturates to 0 or 1 instead of overflowing.
#[inline]
pub(crate) fn sigmoid(x: f32) -> f32 {
    // e^{±80} is finite in f32 (e^88 is the limit); beyond that the result is 0 or 1 anyway.
    let x = x.clamp(-80.0, 80.0);
    1.0 / (1.0 + math::exp(-x))
}

/// `log π(a|s)` of the (unclamped) policy in normalized action units.
pub(crate) fn log_policy<const AC: usize, const AD: usize>(
    pol: &PolicyAt<AC, AD>,
    applied_u: &[f32; AC],
    applied_b: &[bool; AD],
) -> f32 {
    const HALF_LN_2PI: f32 = 0.918_938_5;
    let mut lp = 0.0;
    for (&a, &m) in applied_u.iter().zip(&pol.mu) {
        let z = (a - m) / pol.sigma;
        lp += -0.5 * z * z - math::ln(pol.sigma) - HALF_LN_2PI;
    }
    for (&b, &p) in applied_b.iter().zip(&pol.p_true) {
        lp += math::ln(if b { p } else { 1.0 - p });
    }
    lp
}

const _: () = assert!(WEIGHT_LIMIT > 0.0);
