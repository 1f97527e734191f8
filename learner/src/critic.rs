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
//! Both passes run over blocks of 16 adjacent columns (the rest in narrower blocks), all
//! rows of a block at a time, its sums held in registers: each output still sums its rows
//! in ascending order, so the numbers do not depend on the blocking. At the paper's size
//! they are ~3/5 of a step (profiled with `perf`; see the crate's README).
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
        let mut k = Project2 {
            w: &self.w,
            pa,
            pb,
            ua: [0.0; FX],
            ub: [0.0; FX],
        };
        for_column_blocks::<FX>(&mut k);
        (k.ua, k.ub)
    }

    /// `ωᵀφ_s`, so that `Q(s, a) = project(φ_s) · φ_a`.
    pub(crate) fn project(&self, ps: &[f32; FA]) -> [f32; FX] {
        let mut k = Project {
            w: &self.w,
            ps,
            u: [0.0; FX],
        };
        for_column_blocks::<FX>(&mut k);
        k.u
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
        let (w, e_hat) = (&mut self.w, &mut self.e_hat);
        let args = UpdateArgs {
            rs: &rs,
            pa,
            step,
            next_ps,
        };
        let carry = match (traces, fast) {
            (Traces::Accumulating, true) => Update::<_, _, false, false>::run(w, e_hat, args),
            (Traces::Replacing, true) => Update::<_, _, true, false>::run(w, e_hat, args),
            (Traces::Accumulating, false) => Update::<_, _, false, true>::run(w, e_hat, args),
            (Traces::Replacing, false) => Update::<_, _, true, true>::run(w, e_hat, args),
        };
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
}

/// Widest column block of the projection and of the update: the block's accumulators (and
/// for the update its action features) stay in registers across all rows, and its four
/// independent SSE lanes of sums hide the latency of the row-by-row additions. Measured on
/// x86_64 at the paper's size (54 columns): 16 beats 8 (the previous width), 18 and 54, and
/// 24 is no better.
const WIDE: usize = 16;

/// A pass over all rows of a block of `B` adjacent columns starting at `j0`.
trait ColumnKernel {
    fn block<const B: usize>(&mut self, j0: usize);
}

/// Runs `k` over columns `0..N`: blocks of `WIDE` while they fit, then the remaining
/// `< WIDE` columns greedily in blocks of 12, 8, 6, 4, 2 and 1, each width at most once
/// (every remainder below 16 is covered so).
#[inline(always)]
fn for_column_blocks<const N: usize>(k: &mut impl ColumnKernel) {
    let mut j0 = 0;
    while j0 + WIDE <= N {
        k.block::<WIDE>(j0);
        j0 += WIDE;
    }
    tail::<N, 12>(k, &mut j0);
    tail::<N, 8>(k, &mut j0);
    tail::<N, 6>(k, &mut j0);
    tail::<N, 4>(k, &mut j0);
    tail::<N, 2>(k, &mut j0);
    tail::<N, 1>(k, &mut j0);
}

/// One block of `B` columns at `*j0` if it is narrower than [`WIDE`] and fits.
#[inline(always)]
fn tail<const N: usize, const B: usize>(k: &mut impl ColumnKernel, j0: &mut usize) {
    if B < WIDE && *j0 + B <= N {
        k.block::<B>(*j0);
        *j0 += B;
    }
}

/// `u = ωᵀφ_s`.
struct Project<'a, const FA: usize, const FX: usize> {
    w: &'a [[f32; FX]; FA],
    ps: &'a [f32; FA],
    u: [f32; FX],
}

impl<const FA: usize, const FX: usize> ColumnKernel for Project<'_, FA, FX> {
    #[inline(always)]
    fn block<const B: usize>(&mut self, j0: usize) {
        let mut acc = [0.0f32; B];
        for (row, &c) in self.w.iter().zip(self.ps) {
            if let Some(block) = row.get(j0..j0 + B) {
                for (a, &w) in acc.iter_mut().zip(block) {
                    *a += c * w;
                }
            }
        }
        store_block(&mut self.u, j0, &acc);
    }
}

/// `(ωᵀφ_a, ωᵀφ_b)`.
struct Project2<'a, const FA: usize, const FX: usize> {
    w: &'a [[f32; FX]; FA],
    pa: &'a [f32; FA],
    pb: &'a [f32; FA],
    ua: [f32; FX],
    ub: [f32; FX],
}

impl<const FA: usize, const FX: usize> ColumnKernel for Project2<'_, FA, FX> {
    #[inline(always)]
    fn block<const B: usize>(&mut self, j0: usize) {
        let mut acc_a = [0.0f32; B];
        let mut acc_b = [0.0f32; B];
        for ((row, &ca), &cb) in self.w.iter().zip(self.pa).zip(self.pb) {
            if let Some(block) = row.get(j0..j0 + B) {
                for ((a, b), &w) in acc_a.iter_mut().zip(acc_b.iter_mut()).zip(block) {
                    *a += ca * w;
                    *b += cb * w;
                }
            }
        }
        store_block(&mut self.ua, j0, &acc_a);
        store_block(&mut self.ub, j0, &acc_b);
    }
}

/// What the update pass reads besides the weights and traces.
#[derive(Clone, Copy)]
struct UpdateArgs<'a, const FA: usize, const FX: usize> {
    /// `φ_s / scale`.
    rs: &'a [f32; FA],
    pa: &'a [f32; FX],
    /// `αδ · scale`.
    step: f32,
    next_ps: &'a [f32; FA],
}

/// The trace and weight update of [`Critic::update`] and the projection of the new weights.
struct Update<'a, const FA: usize, const FX: usize, const REPLACE: bool, const CLAMP: bool> {
    w: &'a mut [[f32; FX]; FA],
    e_hat: &'a mut [[f32; FX]; FA],
    args: UpdateArgs<'a, FA, FX>,
    carry: [f32; FX],
}

impl<'a, const FA: usize, const FX: usize, const REPLACE: bool, const CLAMP: bool>
    Update<'a, FA, FX, REPLACE, CLAMP>
{
    /// Runs the pass over all columns; returns `ω_newᵀ next_ps`.
    #[inline(always)]
    fn run(
        w: &'a mut [[f32; FX]; FA],
        e_hat: &'a mut [[f32; FX]; FA],
        args: UpdateArgs<'a, FA, FX>,
    ) -> [f32; FX] {
        let mut k = Self {
            w,
            e_hat,
            args,
            carry: [0.0; FX],
        };
        for_column_blocks::<FX>(&mut k);
        k.carry
    }
}

impl<const FA: usize, const FX: usize, const REPLACE: bool, const CLAMP: bool> ColumnKernel
    for Update<'_, FA, FX, REPLACE, CLAMP>
{
    #[inline(always)]
    fn block<const B: usize>(&mut self, j0: usize) {
        let mut f = [0.0f32; B];
        let UpdateArgs {
            rs,
            pa,
            step,
            next_ps,
        } = self.args;
        if let Some(src) = pa.get(j0..j0 + B) {
            f.copy_from_slice(src);
        }
        let mut acc = [0.0f32; B];
        let rows = self.w.iter_mut().zip(self.e_hat.iter_mut());
        for (((wrow, erow), &r), &cn) in rows.zip(rs).zip(next_ps) {
            let (Some(wb), Some(eb)) = (wrow.get_mut(j0..j0 + B), erow.get_mut(j0..j0 + B)) else {
                continue;
            };
            for (((w, e), &fj), a) in wb.iter_mut().zip(eb.iter_mut()).zip(&f).zip(&mut acc) {
                let en = if REPLACE { e.max(r * fj) } else { *e + r * fj };
                *e = en;
                let wn = *w + step * en;
                let wn = if CLAMP { clamp_weight(wn) } else { wn };
                *w = wn;
                *a += cn * wn;
            }
        }
        store_block(&mut self.carry, j0, &acc);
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
    let [d] = dots(a, [b]);
    d
}

/// `[a · b_k]` for every `b_k`, in one pass over `a`: each is summed exactly as [`dot`] sums
/// it (four partial sums over chunks of four, then the rest), so bit-identical to `K` calls
/// of it, but the `K` sums are independent and do not wait for each other.
#[inline]
pub(crate) fn dots<const N: usize, const K: usize>(a: &[f32; N], b: [&[f32; N]; K]) -> [f32; K] {
    let mut s = [[0.0f32; 4]; K];
    let mut c = 0;
    while c + 4 <= N {
        if let Some(Ok(x)) = a.get(c..c + 4).map(<&[f32; 4]>::try_from) {
            for (sk, bk) in s.iter_mut().zip(b) {
                if let Some(Ok(y)) = bk.get(c..c + 4).map(<&[f32; 4]>::try_from) {
                    for l in 0..4 {
                        sk[l] += x[l] * y[l];
                    }
                }
            }
        }
        c += 4;
    }
    let tail = N - N % 4;
    let mut out = [0.0f32; K];
    for ((o, sk), bk) in out.iter_mut().zip(&s).zip(b) {
        let mut t = (sk[0] + sk[1]) + (sk[2] + sk[3]);
        if let (Some(xa), Some(xb)) = (a.get(tail..), bk.get(tail..)) {
            for (x, y) in xa.iter().zip(xb) {
                t += x * y;
            }
        }
        *o = t;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A value in `[-1, 1)` from a counter (a fixed, varied pattern).
    fn pattern(k: usize) -> f32 {
        ((k * 7919 % 1000) as f32 / 500.0) - 1.0
    }

    /// Sums rows in ascending order, one column at a time: the order every pass keeps.
    fn naive_project<const FA: usize, const FX: usize>(
        w: &[[f32; FX]; FA],
        ps: &[f32; FA],
    ) -> [f32; FX] {
        let mut u = [0.0f32; FX];
        for (j, uj) in u.iter_mut().enumerate() {
            for i in 0..FA {
                *uj += ps[i] * w[i][j];
            }
        }
        u
    }

    fn check_width<const FX: usize>() {
        let mut c = Critic::<5, FX>::new();
        for (k, w) in c.w.iter_mut().flatten().enumerate() {
            *w = pattern(k);
        }
        let ps: [f32; 5] = core::array::from_fn(|i| pattern(i + 100).abs());
        let next: [f32; 5] = core::array::from_fn(|i| pattern(i + 200).abs());
        let pa: [f32; FX] = core::array::from_fn(|j| pattern(j + 300).abs());
        let u = c.project(&ps);
        assert_eq!(
            u.map(f32::to_bits),
            naive_project(&c.w, &ps).map(f32::to_bits)
        );
        let (a, b) = c.project2(&ps, &next);
        assert_eq!((a, b), (u, c.project(&next)), "width {FX}");
        let carry = c.update(&ps, &pa, 0.81, 0.3, Traces::Accumulating, &next);
        assert_eq!(
            carry.map(f32::to_bits),
            naive_project(&c.w, &next).map(f32::to_bits),
            "width {FX}"
        );
    }

    /// Every column is covered exactly once, in ascending row order, for widths that use
    /// each block width of the dispatcher (16, 12, 8, 6, 4, 2, 1 and their combinations).
    #[test]
    fn column_blocks_cover_every_width() {
        check_width::<1>();
        check_width::<2>();
        check_width::<3>();
        check_width::<5>();
        check_width::<7>();
        check_width::<13>();
        check_width::<15>();
        check_width::<16>();
        check_width::<17>();
        check_width::<31>();
        check_width::<54>();
    }

    /// `dots` is bit-identical to `dot` taken one at a time, and `dot` sums as stated.
    #[test]
    fn dots_equal_dot_bit_for_bit() {
        fn reference<const N: usize>(a: &[f32; N], b: &[f32; N]) -> f32 {
            let mut s = [0.0f32; 4];
            for c in 0..N / 4 {
                for l in 0..4 {
                    s[l] += a[4 * c + l] * b[4 * c + l];
                }
            }
            let mut t = (s[0] + s[1]) + (s[2] + s[3]);
            for k in N - N % 4..N {
                t += a[k] * b[k];
            }
            t
        }
        let a: [f32; 54] = core::array::from_fn(pattern);
        let b: [f32; 54] = core::array::from_fn(|k| pattern(k + 1000));
        let c: [f32; 54] = core::array::from_fn(|k| pattern(k + 2000));
        let [x, y] = dots(&a, [&b, &c]);
        assert_eq!(x.to_bits(), reference(&a, &b).to_bits());
        assert_eq!(y.to_bits(), reference(&a, &c).to_bits());
        assert_eq!(dot(&a, &b).to_bits(), x.to_bits());
        let a3: [f32; 3] = [0.5, -1.25, 2.0];
        assert_eq!(dot(&a3, &a3), 0.25 + 1.5625 + 4.0);
    }
}
