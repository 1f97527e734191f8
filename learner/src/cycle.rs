//! Cycle-level credit for latched continuous actions (a semi-Markov actor step).
//!
//! # Why
//! Some set-points take effect only at an event and then act for a long, variable time: a
//! vacuum pump's priming time is latched when its cycle starts (like a PLC timer preset) and
//! decides the whole cycle's energy and the litres it moves, seconds later. The per-decision
//! actor of eq. 12–16 cannot credit such a choice: its one-step advantage ends long before the
//! cycle does, and the paper's Table 1 state does not show how long the pump has been on.
//! Treating the latched choice as an option that lasts one cycle (Sutton, Precup and Singh
//! 1999, semi-Markov decision processes) gives it its own sample: the reward of the whole
//! cycle, reported by the caller when the cycle is over (for a pump, minus its energy per
//! litre).
//!
//! # What is learned
//! For each continuous action `k` with [`crate::Credit::Cycle`]
//! ([`crate::HyperParameters::credit`]) the learner keeps, in the same normalized RBF state
//! features `φ_s` as the actor:
//! - the latch: `φ_s`, `μ_k` and σ of the decision whose value a cycle latched;
//! - a baseline `b_k(s) = v_kᵀ φ_s` of the cycle reward, fitted by normalized LMS (the first
//!   reward sets it everywhere, since `Σ φ_s = 1`);
//! - a running mean square `m_k` of the advantage `A = r − b_k(s)`.
//!
//! When the cycle's reward `r` arrives: `A = r − b_k(s)`, `Â = clamp(A / √m_k, ±3)` and
//! `θ_k ← θ_k + α_cycle · Â · z · φ_s/‖φ_s‖²` with `z = (a − μ_k)/σ`, the sample's standard
//! score.
//! `E[Â z]` is the correlation of the advantage with the exploration, so a step moves the
//! mean by at most `α_cycle · 3` of the range, whatever the reward's scale and whatever σ has
//! decayed to: a cycle-level choice gets few samples (one per cycle), and its steps should
//! neither vanish with σ nor grow with the reward's units. The mean is held inside the range
//! (as [`crate::HyperParameters::mean_in_range`]); `α_cycle` does not decay, so the choice
//! keeps following a drifting plant.
//!
//! With [`crate::HyperParameters::cycle_mirrored`], latched samples come in antithetic pairs
//! (Sehnke et al. 2010, symmetric sampling in parameter-exploring policy gradients): the
//! first of a pair is drawn fresh, `μ + σz`, and the next latched sample is its mirror
//! `μ − σz`. Over a pair the baseline cancels from the two steps (`(r₊ − b)z + (r₋ − b)(−z)
//! = (r₊ − r₋)z`), so the pair's step is a central difference of the cycle reward, free of
//! the baseline's error and of the noise an unpaired sample adds. A pair is a pair of
//! latches, not of decisions: decisions in between (no cycle started) mirror too, but are
//! never latched.
//!
//! Two choices of the step, both off by default:
//! - [`crate::HyperParameters::cycle_score_sampled`]: `z` is the sample's standard score as
//!   it was drawn (kept with the latch), not `(applied − μ)/σ` of the value the cycle ran
//!   at. The reward is then any function of the drawn sample, the caller's rounding
//!   included, and `E[Â z]` is the score-function gradient of the smoothed reward (Williams
//!   1992). Scored by the applied value, a timer that counts whole 0.1 s scans adds up to
//!   0.1 s/σ to every score, with a mean of half that: noise and a bias as large as the
//!   exploration itself when σ is a scan or so.
//! - [`crate::HyperParameters::cycle_step_spread`] `ρ`: the step on `θ_k` is
//!   `step · (ρ·1 + (1 − ρ) φ_s/‖φ_s‖²)`, which still moves the latched state's mean by
//!   `step` (the features sum to 1) and every other state's by at least `ρ · step`. A
//!   latched choice whose best value hardly depends on the state (a pump's priming time:
//!   the container fills in the same time whatever the levels) then learns from every
//!   cycle, instead of each state's mean from the few cycles latched near it, whose means
//!   otherwise wander apart and lag behind.
//!
//! The per-decision actor step is never taken along such an action, and the critic's
//! `Q(s, a)` still sees its value as an action feature.
//!
//! # Guarantees
//! No allocation, no panic; non-finite rewards, values or steps change nothing.

use crate::codec::{Reader, Writer};
use crate::critic::clamp_weight;

/// Largest normalized advantage used in a step.
const ADVANTAGE_CLIP: f32 = 3.0;
/// Weight of a new squared advantage in the running mean square.
const MEAN_SQUARE_RATE: f32 = 0.1;

/// What [`crate::ActorCritic::cycle_outcome`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CycleOutcome {
    /// No latched decision of that action was waiting (or the action does not get cycle
    /// credit): nothing changed.
    NotLatched,
    /// The actor and the baseline were updated.
    Learned {
        /// `r − b(s)`, in the reward's units.
        advantage: f32,
    },
    /// A number was not finite: the latch was dropped, nothing else changed.
    NonFinite,
}

/// A latched decision of one continuous action, waiting for its cycle's reward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Latch<const FA: usize> {
    /// State features of the decision.
    pub(crate) ps: [f32; FA],
    /// Its Gaussian mean along the action (normalized units).
    pub(crate) mu: f32,
    /// Its exploration σ (normalized units).
    pub(crate) sigma: f32,
    /// The sample's standard score `(u − μ)/σ` as it was drawn.
    pub(crate) z: f32,
}

/// Per continuous action: its latch, baseline and advantage scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CycleCredit<const FA: usize> {
    latch: Option<Latch<FA>>,
    /// Weights `v` of the baseline `b(s) = vᵀφ_s`, once a cycle's reward has set them.
    baseline: Option<[f32; FA]>,
    mean_square: f32,
    /// Standard score of the last latched sample that was drawn fresh: the next latched
    /// sample mirrors it (antithetic sampling), then a fresh one is drawn again.
    mirror: Option<f32>,
}

impl<const FA: usize> CycleCredit<FA> {
    /// Number of `f32`s of [`Self::save`]: latch present (0.0/1.0), latched μ, latched σ,
    /// advantage mean square, baseline started (0.0/1.0), latched `φ_s`, baseline weights,
    /// mirror open (0.0/1.0), mirrored score, latched score.
    pub(crate) const SNAPSHOT_F32S: usize = 8 + 2 * FA;

    pub(crate) const fn new() -> Self {
        Self {
            latch: None,
            baseline: None,
            mean_square: 0.0,
            mirror: None,
        }
    }

    /// Latches a decision (replacing one that is waiting): a fresh sample is mirrored by the
    /// next latched one, a mirrored one ends the pair.
    pub(crate) fn latch(&mut self, latch: Latch<FA>) {
        let z = latch.z;
        self.latch = Some(latch);
        self.mirror = match self.mirror {
            Some(_) => None,
            None => z.is_finite().then_some(z),
        };
    }

    /// The standard score the next sample must mirror, if a pair is open.
    pub(crate) fn mirror(&self) -> Option<f32> {
        self.mirror
    }

    /// Whether a decision is latched.
    pub(crate) fn is_latched(&self) -> bool {
        self.latch.is_some()
    }

    /// Drops the latched decision; returns whether one was latched.
    pub(crate) fn discard(&mut self) -> bool {
        self.latch.take().is_some()
    }

    /// One cycle's reward `reward` for the latched sample, which ran at `applied_u`
    /// (normalized); the step's score `z` is the sample's as drawn when `score_sampled`, else
    /// `(applied_u − μ)/σ`. Returns the advantage, the latched state features and the step to
    /// take on `θ_kᵀφ` (`None`: nothing latched or not finite). Consumes the latch and updates
    /// the baseline and the advantage scale.
    pub(crate) fn outcome(
        &mut self,
        reward: f32,
        applied_u: f32,
        alpha: f32,
        baseline_alpha: f32,
        score_sampled: bool,
    ) -> Option<(f32, [f32; FA], f32)> {
        let l = self.latch.take()?;
        if !(reward.is_finite() && applied_u.is_finite() && l.sigma > 0.0) {
            return None;
        }
        let baseline = self.baseline.get_or_insert([reward; FA]);
        let b = crate::critic::dot(baseline, &l.ps);
        let advantage = reward - b;
        let ms =
            (1.0 - MEAN_SQUARE_RATE) * self.mean_square + MEAN_SQUARE_RATE * advantage * advantage;
        let z = if score_sampled {
            l.z
        } else {
            (applied_u - l.mu) / l.sigma
        };
        let norm = if ms > 0.0 {
            (advantage / crate::math::sqrt(ms)).clamp(-ADVANTAGE_CLIP, ADVANTAGE_CLIP)
        } else {
            0.0
        };
        let step = alpha * norm * z;
        let pp = crate::critic::dot(&l.ps, &l.ps);
        let fit = baseline_alpha * advantage / pp.max(f32::MIN_POSITIVE);
        if !(ms.is_finite() && step.is_finite() && fit.is_finite()) {
            return None;
        }
        self.mean_square = ms;
        for (v, &p) in baseline.iter_mut().zip(&l.ps) {
            *v = clamp_weight(*v + fit * p);
        }
        Some((advantage, l.ps, step))
    }

    /// Writes the credit's state ([`Self::SNAPSHOT_F32S`] values; an absent latch or
    /// baseline as zeros, with σ = 1).
    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        let (ps, mu, sigma) = match &self.latch {
            Some(l) => (&l.ps, l.mu, l.sigma),
            None => (&[0.0; FA], 0.0, 1.0),
        };
        w.flag(self.latch.is_some());
        w.f32(mu);
        w.f32(sigma);
        w.f32(self.mean_square);
        w.flag(self.baseline.is_some());
        w.f32s(ps);
        w.f32s(self.baseline.as_ref().unwrap_or(&[0.0; FA]));
        w.flag(self.mirror.is_some());
        w.f32(self.mirror.unwrap_or(0.0));
        w.f32(self.latch.as_ref().map_or(0.0, |l| l.z));
    }

    /// Reads what [`Self::save`] wrote (values validated by the caller).
    pub(crate) fn load(&mut self, r: &mut Reader<'_>) {
        let latched = r.flag();
        let mut latch = Latch {
            ps: [0.0; FA],
            mu: r.f32(),
            sigma: r.f32(),
            z: 0.0,
        };
        self.mean_square = r.f32();
        let started = r.flag();
        r.f32s(&mut latch.ps);
        let mut baseline = [0.0; FA];
        r.f32s(&mut baseline);
        let mirrored = r.flag();
        let z = r.f32();
        latch.z = r.f32();
        self.latch = latched.then_some(latch);
        self.baseline = started.then_some(baseline);
        self.mirror = mirrored.then_some(z);
    }
}
