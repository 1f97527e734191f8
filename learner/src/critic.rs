//! The critic: `Q(s,a) = ωᵀφ(s,a)` (eq. 17, 20) learned by SARSA(λ) with eligibility traces.
//!
//! # Layout and cost
//! `φ(s,a)` is the product grid of the state features `φ_s ∈ ℝ^FA` and the action features
//! `φ_a ∈ ℝ^FX` (see [`crate::rbf`]), so the weights are stored as a matrix `ω[i][j]`, `i` over
//! state grid points and `j` over action grid points, and `Q = φ_sᵀ ω φ_a`. The feature vector
//! of `FA·FX` entries is never materialized: `Critic::project` forms `u = ωᵀφ_s` (one
//! multiply-add per weight, lane-independent so the compiler vectorizes it) and `Q = u·φ_a`.
//! One SARSA(λ) step therefore touches every weight twice (projection, then trace+weight
//! update) and is exact: no feature is skipped or truncated. Traces are stored scaled
//! (`Critic::update`) so their decay is one scalar multiplication; every ~66 steps (at
//! γλ = 0.81) the scale is folded back into them, one extra multiplication per trace.
//!
//! # The update (Sutton & Barto, linear SARSA(λ); paper section 3, step 4)
//! ```text
//! δ = r + γ Q(s', a') − Q(s, a)            (Q(s',a') := 0 at a terminal state)
//! e ← γλ e + φ(s,a)                        accumulating traces
//! e ← max(γλ e, φ(s,a))                    replacing traces (the usual generalization of
//!                                          "set to 1" to non-binary features)
//! ω ← ω + α δ e
//! ```
//! # Guarantees
//! `Critic::update` is only called with a finite `αδ` (the learner checks), and keeps every
//! weight within `±WEIGHT_LIMIT`, so weights are finite by construction (a projection step as
//! in projected stochastic approximation; the limit is far beyond any value a sane reward
//! scale reaches). It tracks sound upper bounds on `max|ω|` and `max e` and runs the clamping
//! loop only when the bound says a weight could cross the limit, so the common step has no
//! per-weight clamp. Traces stay in `[0, 1/(1−γλ)]`. Nothing panics or allocates.

use crate::codec::{Reader, Writer};

/// Bound on every weight (critic, actor, compatible weights).
pub const WEIGHT_LIMIT: f32 = 1.0e9;

/// Eligibility trace kind (paper: SARSA(λ), section 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Traces {
    /// `e ← γλ e + φ`.
    Accumulating,
    /// `e ← max(γλ e, φ)`.
    Replacing,
}

/// Traces are kept scaled by `1/scale` so that the decay `e ← γλ e` costs one scalar
/// multiplication instead of a pass over all traces; folded back when `scale` gets small.
const RENORMALIZE_BELOW: f32 = 1.0 / 1_048_576.0;

/// Critic weights and traces for `FA` state and `FX` action grid points.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Critic<const FA: usize, const FX: usize> {
    pub(crate) w: [[f32; FX]; FA],
    /// Scaled traces `ê`; the traces are `e = scale · ê`.
    pub(crate) e_hat: [[f32; FX]; FA],
    /// Trace scale, in `(2⁻²⁰, 1]`.
    scale: f32,
    /// Upper bound on `max |ω|` (sound, possibly loose).
    w_bound: f32,
    /// Upper bound on `max e`.
    e_bound: f32,
}

impl<const FA: usize, const FX: usize> Critic<FA, FX> {
    /// Zero weights and traces (paper section 4, step 1).
    pub(crate) const fn new() -> Self {
        Self {
            w: [[0.0; FX]; FA],
            e_hat: [[0.0; FX]; FA],
            scale: 1.0,
            w_bound: 0.0,
            e_bound: 0.0,
        }
    }

    /// Clears all traces (episode boundary, or a broken chain of transitions).
    pub(crate) fn reset_traces(&mut self) {
        self.e_hat = [[0.0; FX]; FA];
        self.scale = 1.0;
        self.e_bound = 0.0;
    }

    /// Number of `f32`s of [`Self::save`]: ω, then the scaled traces ê.
    pub(crate) const SNAPSHOT_F32S: usize = 2 * FA * FX;

    /// The trace scale `c` (traces are `e = c·ê`), stored beside [`Self::save`]'s arrays.
    pub(crate) fn trace_scale(&self) -> f32 {
        self.scale
    }

    /// Writes ω, then ê, row by row ([`crate::snapshot`]).
    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        for row in self.w.iter().chain(self.e_hat.iter()) {
            w.f32s(row);
        }
    }

    /// Reads what [`Self::save`] wrote, with trace scale `scale`, and recomputes the bounds.
    /// The caller has validated the values (finite, within the weight limit, `scale > 0`).
    pub(crate) fn load(&mut self, r: &mut Reader<'_>, scale: f32) {
        for row in self.w.iter_mut().chain(self.e_hat.iter_mut()) {
            r.f32s(row);
        }
        self.scale = scale;
        self.recompute_bounds();
    }

    /// Recomputes the bounds from the stored values (after a restore).
    fn recompute_bounds(&mut self) {
        let mut wb = 0.0f32;
        for &w in self.w.iter().flatten() {
            wb = wb.max(crate::math::abs(w));
        }
        let mut eb = 0.0f32;
        for &e in self.e_hat.iter().flatten() {
            eb = eb.max(crate::math::abs(e));
        }
        self.w_bound = wb;
        self.e_bound = eb * self.scale;
    }

    /// True traces `e = scale · ê` (tests and diagnostics).
    #[cfg(test)]
    pub(crate) fn trace(&self, i: usize, j: usize) -> f32 {
        self.scale * self.e_hat[i][j]
    }

    /// `(ωᵀφ_a, ωᵀφ_b)` for two state-feature vectors in one pass over the weights.
    pub(crate) fn project2(&self, pa: &[f32; FA], pb: &[f32; FA]) -> ([f32; FX], [f32; FX]) {
        let mut ua = [0.0f32; FX];
        let mut ub = [0.0f32; FX];
        for_column_blocks::<FX>(|j0, b| match b {
            8 => self.project2_block::<8>(pa, pb, j0, &mut ua, &mut ub),
            4 => self.project2_block::<4>(pa, pb, j0, &mut ua, &mut ub),
            2 => self.project2_block::<2>(pa, pb, j0, &mut ua, &mut ub),
            _ => self.project2_block::<1>(pa, pb, j0, &mut ua, &mut ub),
        });
        (ua, ub)
    }

    /// `ωᵀφ_s`, so that `Q(s, a) = project(φ_s) · φ_a`.
    pub(crate) fn project(&self, ps: &[f32; FA]) -> [f32; FX] {
        let mut u = [0.0f32; FX];
        for_column_blocks::<FX>(|j0, b| match b {
            8 => self.project_block::<8>(ps, j0, &mut u),
            4 => self.project_block::<4>(ps, j0, &mut u),
            2 => self.project_block::<2>(ps, j0, &mut u),
            _ => self.project_block::<1>(ps, j0, &mut u),
        });
        u
    }

    #[inline(always)]
    fn project2_block<const B: usize>(
        &self,
        pa: &[f32; FA],
        pb: &[f32; FA],
        j0: usize,
        ua: &mut [f32; FX],
        ub: &mut [f32; FX],
    ) {
        let mut acc_a = [0.0f32; B];
        let mut acc_b = [0.0f32; B];
        for ((row, &ca), &cb) in self.w.iter().zip(pa).zip(pb) {
            if let Some(block) = row.get(j0..j0 + B) {
                for ((a, b), &w) in acc_a.iter_mut().zip(acc_b.iter_mut()).zip(block) {
                    *a += ca * w;
                    *b += cb * w;
                }
            }
        }
        store_block(ua, j0, &acc_a);
        store_block(ub, j0, &acc_b);
    }

    #[inline(always)]
    fn project_block<const B: usize>(&self, ps: &[f32; FA], j0: usize, u: &mut [f32; FX]) {
        let mut acc = [0.0f32; B];
        for (row, &c) in self.w.iter().zip(ps) {
            if let Some(block) = row.get(j0..j0 + B) {
                for (a, &w) in acc.iter_mut().zip(block) {
                    *a += c * w;
                }
            }
        }
        store_block(u, j0, &acc);
    }

    /// Trace update with `φ = φ_s ⊗ φ_a` and decay `γλ`, then `ω ← ω + αδ·e`; returns
    /// `ω_newᵀ next_ps`, the projection the next step needs, computed in the same pass.
    ///
    /// With `e = scale·ê`: `scale ← γλ·scale`, `ê ← ê + φ/scale` (accumulating) or
    /// `ê ← max(ê, φ/scale)` (replacing), `ω ← ω + (αδ·scale)·ê` — the same numbers as the
    /// textbook form up to rounding. When the tracked bound says a weight could leave
    /// `±WEIGHT_LIMIT`, the pass clamps (never reached at sane reward scales) and the bound is
    /// recomputed exactly. The pass is blocked by columns so the action features and the
    /// returned projection stay in registers; every output sums rows in ascending order, so
    /// the returned projection is bit-identical to [`Self::project`] of the new weights.
    pub(crate) fn update(
        &mut self,
        ps: &[f32; FA],
        pa: &[f32; FX],
        decay: f32,
        alpha_delta: f32,
        traces: Traces,
        next_ps: &[f32; FA],
    ) -> [f32; FX] {
        let mut scale = self.scale * decay;
        if scale < RENORMALIZE_BELOW {
            // Fold the scale into the traces (also handles γλ = 0).
            for row in self.e_hat.iter_mut() {
                for e in row.iter_mut() {
                    *e *= scale;
                }
            }
            scale = 1.0;
        }
        self.scale = scale;
        let inv = 1.0 / scale;
        let step = alpha_delta * scale;
        self.e_bound = match traces {
            Traces::Accumulating => decay * self.e_bound + 1.0,
            Traces::Replacing => (decay * self.e_bound).max(1.0),
        };
        let growth = crate::math::abs(alpha_delta) * self.e_bound;
        let fast = self.w_bound + growth <= WEIGHT_LIMIT;
        let mut rs = [0.0f32; FA];
        for (r, &c) in rs.iter_mut().zip(ps) {
            *r = c * inv;
        }
        let mut carry = [0.0f32; FX];
        let k = UpdateArgs {
            rs: &rs,
            pa,
            step,
            next_ps,
        };
        match (traces, fast) {
            (Traces::Accumulating, true) => self.update_blocks::<false, false>(&k, &mut carry),
            (Traces::Replacing, true) => self.update_blocks::<true, false>(&k, &mut carry),
            (Traces::Accumulating, false) => self.update_blocks::<false, true>(&k, &mut carry),
            (Traces::Replacing, false) => self.update_blocks::<true, true>(&k, &mut carry),
        }
        if fast {
            self.w_bound += growth;
        } else {
            let mut wb = 0.0f32;
            for &w in self.w.iter().flatten() {
                wb = wb.max(crate::math::abs(w));
            }
            self.w_bound = wb;
        }
        carry
    }

    #[inline(always)]
    fn update_blocks<const REPLACE: bool, const CLAMP: bool>(
        &mut self,
        k: &UpdateArgs<'_, FA, FX>,
        carry: &mut [f32; FX],
    ) {
        for_column_blocks::<FX>(|j0, b| match b {
            8 => self.update_block::<8, REPLACE, CLAMP>(k, j0, carry),
            4 => self.update_block::<4, REPLACE, CLAMP>(k, j0, carry),
            2 => self.update_block::<2, REPLACE, CLAMP>(k, j0, carry),
            _ => self.update_block::<1, REPLACE, CLAMP>(k, j0, carry),
        });
    }

    #[inline(always)]
    fn update_block<const B: usize, const REPLACE: bool, const CLAMP: bool>(
        &mut self,
        k: &UpdateArgs<'_, FA, FX>,
        j0: usize,
        carry: &mut [f32; FX],
    ) {
        let mut f = [0.0f32; B];
        if let Some(src) = k.pa.get(j0..j0 + B) {
            f.copy_from_slice(src);
        }
        let mut acc = [0.0f32; B];
        let rows = self.w.iter_mut().zip(self.e_hat.iter_mut());
        for (((wrow, erow), &r), &cn) in rows.zip(k.rs).zip(k.next_ps) {
            let (Some(wb), Some(eb)) = (wrow.get_mut(j0..j0 + B), erow.get_mut(j0..j0 + B)) else {
                continue;
            };
            for (((w, e), &fj), a) in wb.iter_mut().zip(eb.iter_mut()).zip(&f).zip(&mut acc) {
                let en = if REPLACE { e.max(r * fj) } else { *e + r * fj };
                *e = en;
                let wn = *w + k.step * en;
                let wn = if CLAMP { clamp_weight(wn) } else { wn };
                *w = wn;
                *a += cn * wn;
            }
        }
        store_block(carry, j0, &acc);
    }
}

/// Arguments of the update kernel.
struct UpdateArgs<'a, const FA: usize, const FX: usize> {
    /// `φ_s / scale`.
    rs: &'a [f32; FA],
    pa: &'a [f32; FX],
    /// `αδ · scale`.
    step: f32,
    next_ps: &'a [f32; FA],
}

/// Calls `f(j0, width)` over `0..N` in blocks of 8, then 4, 2 and 1 columns.
#[inline(always)]
fn for_column_blocks<const N: usize>(mut f: impl FnMut(usize, usize)) {
    let mut j0 = 0;
    while j0 + 8 <= N {
        f(j0, 8);
        j0 += 8;
    }
    if j0 + 4 <= N {
        f(j0, 4);
        j0 += 4;
    }
    if j0 + 2 <= N {
        f(j0, 2);
        j0 += 2;
    }
    while j0 < N {
        f(j0, 1);
        j0 += 1;
    }
}

#[inline(always)]
fn store_block<const N: usize, const B: usize>(out: &mut [f32; N], j0: usize, acc: &[f32; B]) {
    if let Some(dst) = out.get_mut(j0..j0 + B) {
        dst.copy_from_slice(acc);
    }
}

/// Clamps to `±WEIGHT_LIMIT` (vectorizes to min/max).
#[inline(always)]
pub(crate) fn clamp_weight(w: f32) -> f32 {
    w.clamp(-WEIGHT_LIMIT, WEIGHT_LIMIT)
}

/// `a · b` with four partial sums (short vectors; order fixed, so results are reproducible).
#[inline]
pub(crate) fn dot<const N: usize>(a: &[f32; N], b: &[f32; N]) -> f32 {
    let mut s = [0.0f32; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        t += x * y;
    }
    t
}
