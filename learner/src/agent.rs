//! The actor-critic learner: one decision per call, learning from the previous one (paper
//! section 4, "the resulting ACRL algorithm", steps 2–6).
//!
//! # Use from a control program
//! ```text
//! every decision period:   match learner.step(&obs, reward_of_last, &applied_last) {
//!                              Ok(d)  => command d.action (interlocks may change it; remember
//!                                        what was really applied and pass it next time),
//!                              Err(_) => safe/baseline action (the chain was broken)  }
//! inputs not trustworthy:  learner.skip()            (comm loss, manual mode, stale data)
//! end of an episode:       learner.end_episode()     (continuing plant: keeps the pending step)
//! terminal state reached:  learner.terminate(r, &applied)
//! persist:                 learner.export(&mut buf) / learner.restore(&buf)
//! ```
//! The caller decides what counts as valid data; the learner only guarantees that nothing
//! non-finite gets in.
//!
//! # One decision ([`ActorCritic::step`])
//! With the pending pair `(s, a)` from the previous call, the reward `r` it earned, the action
//! `a_applied` that was actually applied (after interlocks) and the new observation `s'`:
//! 1. features `φ_s(s')` (eq. 18–21) and the policy at `s'` (eq. 23–24);
//! 2. draw `a'` from `π(s', ·)` (step 3);
//! 3. SARSA(λ) on `(s, a_applied, r, s', a')` (step 4, [`crate::critic`]):
//!    `δ = r + γ Q(s',a') − Q(s, a_applied)`;
//! 4. the actor step (step 5, eq. 12–16 or 22, [`crate::actor`]) with the advantage estimate
//!    of [`crate::Advantage`] at `(s, a_applied)`;
//! 5. `(s', a')` becomes the pending pair and `a'` is returned (step 6).
//!
//! The state value needed for the advantage comes from the critic by eq. 15,
//! `V(s) = Σ_a π(a|s) Q(s,a)`. Because the action dimensions are drawn independently and `Q`
//! is linear in the product of per-dimension factors, `V(s) = φ_sᵀ ω E_π[φ_a]` with
//! `E_π[φ_a] = ⊗_d E_π[φ_{a_d}]`: exact for binary actions, and for each Gaussian a
//! three-point Gauss–Hermite rule (nodes μ, μ ± √3 σ, exact for polynomials up to degree 5)
//! read from a table interpolated in μ ([`crate::rbf`], ≤ 10⁻³ from the direct rule) — the
//! approximations in this module.
//!
//! # Cost
//! A step evaluates no exponential for features (per-dimension factors and `E_π[φ_a]` come
//! from tables, [`crate::rbf`]), one per binary probability, and one Gaussian pair (`ln`,
//! `sqrt`) per two continuous actions; then two passes over the `FA·FX` critic weights
//! (projection, then trace and weight update, [`crate::critic`]), eight flops per weight.
//!
//! # Deviations from the paper, and why
//! - The TD target uses `Q(s', a')` with the *sampled* `a'`, because the action applied at `s'`
//!   is only known at the next call; the next update then uses the applied one for
//!   `Q(s', a_applied)` and for the traces. When an interlock overrides `a'`, the bootstrap
//!   target of that one step is the intended action's value.
//! - The learning rates decay per episode as `α_e = α₀ · τ / (τ + e)` ("vanishing for a high
//!   number of episodes", section 5.4; the paper gives no formula), σ as
//!   `σ_e = max(σ_min, σ₀ · κ^e)`.
//! - The score `∇θ log π(a|s)` is evaluated with the policy that drew the action (cached with
//!   the decision), i.e. before the actor update of the step in between — the likelihood of
//!   the behaviour that was actually executed.
//! - The actor's advantage is estimated from the Q-critic (eq. 13, 15) rather than taken as
//!   the SARSA TD error itself: the latter has zero mean under an accurate Q-critic and would
//!   stop the actor exactly when the critic becomes good ([`crate::Advantage`]).
//!
//! # Guards (nothing non-finite propagates)
//! - A non-finite observation is rejected ([`crate::Rejected`]): no action, no learning, the chain
//!   of transitions is broken (pending pair dropped, traces cleared), a counter increments.
//! - A non-finite reward, applied action, TD error or advantage skips the update
//!   ([`crate::Outcome::Skipped`]): weights are not touched, traces are cleared (the chain through
//!   this transition is broken), a counter increments, and the new decision is still made.
//! - Weights are clamped to `±WEIGHT_LIMIT`; actions are clamped to their ranges.
//! - Nothing here panics, allocates, or reads a clock.

use crate::actor::{Actor, PolicyAt};
use crate::codec::{Reader, Writer};
use crate::config::{Advantage, Config, ConfigError, Credit, HyperParameters};
use crate::critic::{Critic, dot, dots};
use crate::cycle::{CycleCredit, CycleOutcome, Latch};
use crate::features::Features;
use crate::io::{Action, Counters, Decision, Observation, Outcome, Rejected, SkipReason};
use crate::rbf::{self, ExpectedFactors};
use crate::snapshot::{self, ExportError, Header, RestoreError, Shape};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro128PlusPlus;

/// The decision awaiting its reward: state features, the policy there, and the action drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending<const FA: usize, const FX: usize, const AC: usize, const AD: usize> {
    ps: [f32; FA],
    pol: PolicyAt<AC, AD>,
    /// `E_π[φ_a]` at this state, for `V(s)`.
    mean_pa: [f32; FX],
    /// The action handed out, and its features: reused when it is applied unchanged.
    action: Action<AC, AD>,
    pa: [f32; FX],
    /// `ωᵀφ_s` with the current weights, when the update that produced them computed it
    /// (saves one projection pass in the next step; never stored in a snapshot).
    u: Option<[f32; FX]>,
}

impl<const FA: usize, const FX: usize, const AC: usize, const AD: usize> Pending<FA, FX, AC, AD> {
    /// Number of `f32`s of [`Self::save`]: φ_s, μ, π(true), σ, E[φ_a], action, φ_a.
    const SNAPSHOT_F32S: usize = FA + AC + AD + 1 + FX + AC + AD + FX;
    /// Index of σ among them.
    const SIGMA_INDEX: usize = FA + AC + AD;

    /// What a snapshot holds when no decision is pending.
    const NONE: Self = Self {
        ps: [0.0; FA],
        pol: PolicyAt {
            mu: [0.0; AC],
            p_true: [0.0; AD],
            sigma: 0.0,
        },
        mean_pa: [0.0; FX],
        action: Action {
            continuous: [0.0; AC],
            binary: [false; AD],
        },
        pa: [0.0; FX],
        u: None,
    };

    fn save(&self, w: &mut Writer<'_>) {
        w.f32s(&self.ps);
        w.f32s(&self.pol.mu);
        w.f32s(&self.pol.p_true);
        w.f32(self.pol.sigma);
        w.f32s(&self.mean_pa);
        w.f32s(&self.action.continuous);
        for &b in &self.action.binary {
            w.flag(b);
        }
        w.f32s(&self.pa);
    }

    fn load(r: &mut Reader<'_>) -> Self {
        let mut p = Self::NONE;
        r.f32s(&mut p.ps);
        r.f32s(&mut p.pol.mu);
        r.f32s(&mut p.pol.p_true);
        p.pol.sigma = r.f32();
        r.f32s(&mut p.mean_pa);
        r.f32s(&mut p.action.continuous);
        for b in &mut p.action.binary {
            *b = r.flag();
        }
        r.f32s(&mut p.pa);
        p
    }
}

/// RBF actor-critic with `SB` binary and `SC` continuous state signals, `AC` continuous and
/// `AD` binary actions, `NC` RBF centers per continuous dimension, `FA` state grid points and
/// `FX` action grid points. The critic has `FA · FX` weights.
///
/// Stable Rust cannot compute `FA` and `FX` from the other parameters in a type, so they are
/// given explicitly and checked at compile time: `FA = 2^SB · NC^SC`, `FX = NC^AC · 2^AD`
/// (a mismatch fails the build when [`ActorCritic::new`] is instantiated).
/// [`PaperLearner`] is the paper's size.
///
/// ```
/// use learner::{ActorCritic, Config, HyperParameters, Range};
/// type Right = ActorCritic<2, 2, 3, 1, 3, 36, 54>;
/// let cfg = Config {
///     state_ranges: [Range::new(0.0, 1.0); 2],
///     action_ranges: [Range::new(0.0, 1.0); 3],
///     hyper: HyperParameters::default(),
/// };
/// assert!(Right::new(&cfg, 0).is_ok());
/// ```
/// The same with a wrong state grid size does not compile:
/// ```compile_fail
/// use learner::{ActorCritic, Config, HyperParameters, Range};
/// type Wrong = ActorCritic<2, 2, 3, 1, 3, 35, 54>; // FA must be 2²·3² = 36
/// let cfg = Config {
///     state_ranges: [Range::new(0.0, 1.0); 2],
///     action_ranges: [Range::new(0.0, 1.0); 3],
///     hyper: HyperParameters::default(),
/// };
/// assert!(Wrong::new(&cfg, 0).is_ok());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ActorCritic<
    const SB: usize,
    const SC: usize,
    const AC: usize,
    const AD: usize,
    const NC: usize,
    const FA: usize,
    const FX: usize,
> {
    features: Features<SC, AC, NC>,
    hyper: HyperParameters<AC>,
    critic: Critic<FA, FX>,
    actor: Actor<FA, AC, AD>,
    rng: Xoshiro128PlusPlus,
    /// The decision awaiting its reward.
    pending: Option<Pending<FA, FX, AC, AD>>,
    sigma: f32,
    /// `E_π[φ_a]` per-dimension table for the current σ.
    expected: ExpectedFactors<NC>,
    alpha_critic: f32,
    alpha_actor: f32,
    alpha_compatible: f32,
    counters: Counters,
    cycles: [CycleCredit<FA>; AC],
}

/// The paper's learner (Table 1): state = 2 buffer switches (binary) + 2 mini hopper levels;
/// actions = 3 continuous (vacuum pump 1 and 2 priming time, belt conveyor speed) + 1 binary
/// (vibration conveyor on/off); 3 centers per continuous dimension. 36 state grid points,
/// 54 action grid points, 1944 critic weights, 180 policy parameters.
pub type PaperLearner = ActorCritic<2, 2, 3, 1, 3, 36, 54>;

impl<
    const SB: usize,
    const SC: usize,
    const AC: usize,
    const AD: usize,
    const NC: usize,
    const FA: usize,
    const FX: usize,
> ActorCritic<SB, SC, AC, AD, NC, FA, FX>
{
    /// Number of critic weights `FA · FX`.
    pub const CRITIC_WEIGHTS: usize = FA * FX;
    /// Number of policy parameters `FA · (AC + 2·AD)`.
    pub const ACTOR_PARAMETERS: usize = FA * (AC + 2 * AD);
    /// The snapshot's shape: dimensions and the arrays after the frame, in the order
    /// [`Self::export`] writes them ([`crate::snapshot`]).
    const SHAPE: Shape = Shape {
        dims: [SB, SC, AC, AD, NC],
        grid: [FA, FX],
        arrays: Critic::<FA, FX>::SNAPSHOT_F32S
            + Actor::<FA, AC, AD>::SNAPSHOT_F32S
            + Pending::<FA, FX, AC, AD>::SNAPSHOT_F32S
            + AC * CycleCredit::<FA>::SNAPSHOT_F32S,
        pending_sigma: Critic::<FA, FX>::SNAPSHOT_F32S
            + Actor::<FA, AC, AD>::SNAPSHOT_F32S
            + Pending::<FA, FX, AC, AD>::SIGMA_INDEX,
    };
    /// Bytes of a snapshot ([`Self::export`]).
    pub const SNAPSHOT_LEN: usize = snapshot::len(Self::SHAPE.arrays);

    /// Builds a learner with zero critic weights, mid-range continuous means, even binary
    /// probabilities and the RNG seeded from `seed` (SplitMix64 expansion).
    ///
    /// # Errors
    /// [`ConfigError`] names the range or hyper-parameter that is out of its domain.
    pub fn new(config: &Config<SC, AC>, seed: u64) -> Result<Self, ConfigError> {
        const {
            assert!(NC >= 2, "at least two centers per continuous dimension");
            assert!(FA == rbf::grid_size(SB, SC, NC), "FA must be 2^SB * NC^SC");
            assert!(FX == rbf::grid_size(AD, AC, NC), "FX must be NC^AC * 2^AD");
            assert!(SB < u16::MAX as usize && SC < u16::MAX as usize);
            assert!(AC < u16::MAX as usize && AD < u16::MAX as usize);
            assert!(NC < u16::MAX as usize && FA < u32::MAX as usize && FX < u32::MAX as usize);
        }
        let h = &config.hyper;
        h.validate()?;
        let features = Features::new(config)?;
        Ok(Self {
            expected: ExpectedFactors::new(features.unit_axis(), h.sigma),
            features,
            hyper: *h,
            critic: Critic::new(),
            actor: Actor::new(),
            rng: Xoshiro128PlusPlus::seed_from_u64(seed),
            pending: None,
            sigma: h.sigma,
            alpha_critic: h.critic_alpha,
            alpha_actor: h.actor_alpha,
            alpha_compatible: h.compatible_alpha,
            counters: Counters::default(),
            cycles: [CycleCredit::new(); AC],
        })
    }

    /// One decision: learns from the pending decision (if any) with the `reward` it earned
    /// and the action `applied` for it (after interlocks), then draws and returns the action
    /// for `obs`. Without a pending decision, `reward` and `applied` are ignored.
    ///
    /// # Errors
    /// [`Rejected`] if `obs` is not finite; the pending decision is then dropped (its
    /// transition cannot be completed) and traces are cleared.
    pub fn step(
        &mut self,
        obs: &Observation<SB, SC>,
        reward: f32,
        applied: &Action<AC, AD>,
    ) -> Result<Decision<AC, AD>, Rejected> {
        self.step_with_effect(obs, reward, applied, &[true; AC])
    }

    /// [`Self::step`] where the caller also says which continuous actions of the pending
    /// decision took effect in its period. One that did not (e.g. a vacuum pump's priming
    /// time, which a PLC latches only when a pump cycle starts, in a period where no cycle
    /// started) still enters the critic's `Q(s, a)` with the value passed in `applied`, but
    /// the actor is not updated along it: its sample had no influence on the reward.
    ///
    /// # Errors
    /// As [`Self::step`].
    pub fn step_with_effect(
        &mut self,
        obs: &Observation<SB, SC>,
        reward: f32,
        applied: &Action<AC, AD>,
        took_effect: &[bool; AC],
    ) -> Result<Decision<AC, AD>, Rejected> {
        if obs.continuous.iter().any(|x| !x.is_finite()) {
            return Err(self.reject(Rejected::NonFiniteObservation));
        }
        let ps = self.state_features(obs);
        let pol = self.policy(&ps);
        if pol
            .mu
            .iter()
            .chain(pol.p_true.iter())
            .any(|x| !x.is_finite())
        {
            return Err(self.reject(Rejected::NonFiniteAction));
        }
        let action = self.sample(&pol);
        // Features of the action as the caller will report it back (its physical value), so
        // the cached features equal what `learn` would compute for it bit for bit.
        let pa = self.action_features(&action);
        let mean_pa = self.features.expected_action(&self.expected, &pol);
        let (outcome, u) = self.learn(reward, applied, took_effect, Some((&ps, &pa, &mean_pa)));
        // Field by field into the pending slot, so the record is not assembled first and
        // then copied again.
        let p = self.pending.get_or_insert(Pending::NONE);
        p.ps = ps;
        p.pol = pol;
        p.mean_pa = mean_pa;
        p.action = action;
        p.pa = pa;
        p.u = u;
        self.counters.decisions += 1;
        Ok(Decision { action, outcome })
    }

    /// The cycle that a latched value of continuous action `k` started has ended, with
    /// `reward` for the whole cycle (e.g. minus its energy per litre) after running at
    /// `applied` (in the action's unit: the value the cycle actually got, e.g. a shortened
    /// on-time). Only for actions with [`Credit::Cycle`] ([`HyperParameters::credit`]); see
    /// [`crate::cycle`]. Does not allocate or panic.
    pub fn cycle_outcome(&mut self, k: usize, reward: f32, applied: f32) -> CycleOutcome {
        if self.hyper.credit.get(k) != Some(&Credit::Cycle) {
            return CycleOutcome::NotLatched;
        }
        let Some(u) = self.features.normalize(k, applied) else {
            return CycleOutcome::NotLatched;
        };
        let h = &self.hyper;
        let (alpha, beta, sampled) = (h.cycle_alpha, h.cycle_baseline_alpha, h.cycle_score_sampled);
        let spread = h.cycle_step_spread;
        let Some(cycle) = self.cycles.get_mut(k) else {
            return CycleOutcome::NotLatched;
        };
        if !cycle.is_latched() {
            return CycleOutcome::NotLatched;
        }
        let Some((advantage, ps, step)) = cycle.outcome(reward, u, alpha, beta, sampled) else {
            return CycleOutcome::NonFinite;
        };
        self.actor.cycle_step(k, &ps, step, spread);
        CycleOutcome::Learned { advantage }
    }

    /// Drop the latched decision of continuous action `k` without learning from it (its
    /// cycle's outcome says nothing about the decision, e.g. an interlock cut it short).
    /// Returns whether one was latched.
    pub fn discard_latch(&mut self, k: usize) -> bool {
        self.cycles.get_mut(k).is_some_and(CycleCredit::discard)
    }

    /// The pending decision led to a terminal state: learns with `Q(terminal) = 0`, then ends
    /// the episode ([`Self::end_episode`]) and drops the pending decision, so the next
    /// [`Self::step`] starts afresh. Returns [`Outcome::Started`] if nothing was pending.
    pub fn terminate(&mut self, reward: f32, applied: &Action<AC, AD>) -> Outcome {
        let outcome = self.learn(reward, applied, &[true; AC], None).0;
        self.pending = None;
        self.end_episode();
        outcome
    }

    /// Episode boundary of a continuing task (the paper's 15 s episodes): clears the traces,
    /// counts the episode and advances the α and σ schedules. The pending decision stays, so
    /// the next [`Self::step`] still learns from it. When σ changes, the `E_π[φ_a]` table is
    /// rebuilt (`256 · 3 · 2` exponentials, ~10 µs, the one costly call of the API).
    pub fn end_episode(&mut self) {
        self.critic.reset_traces();
        self.counters.episodes = self.counters.episodes.saturating_add(1);
        let e = self.counters.episodes as f32;
        let h = &self.hyper;
        let schedule = if h.alpha_decay_episodes.is_finite() {
            h.alpha_decay_episodes / (h.alpha_decay_episodes + e)
        } else {
            1.0
        };
        self.alpha_critic = h.critic_alpha * schedule;
        self.alpha_actor = h.actor_alpha * schedule;
        self.alpha_compatible = h.compatible_alpha * schedule;
        self.set_sigma((self.sigma * h.sigma_decay).max(h.sigma_min));
    }

    /// The caller cannot vouch for the pending decision's transition (comm loss, manual mode,
    /// stale inputs): drops it and clears the traces, so nothing is learned across the gap.
    /// The next [`Self::step`] starts a new chain.
    pub fn skip(&mut self) {
        if self.pending.take().is_some() {
            self.counters.skipped_by_caller += 1;
        }
        self.critic.reset_traces();
    }

    /// Counters since construction.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Current exploration σ of the continuous actions (fraction of range).
    pub fn sigma(&self) -> f32 {
        self.sigma
    }

    /// Current learning rates `(critic, actor, compatible)`.
    pub fn learning_rates(&self) -> (f32, f32, f32) {
        (self.alpha_critic, self.alpha_actor, self.alpha_compatible)
    }

    /// Whether a decision is waiting for its reward.
    pub fn has_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// The deterministic action: Gaussian means clamped to range, each binary action its more
    /// probable value (`π(true|s) ≥ ½`). Uses no randomness; `None` for a non-finite `obs`.
    pub fn greedy_action(&self, obs: &Observation<SB, SC>) -> Option<Action<AC, AD>> {
        if obs.continuous.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let pol = self.policy(&self.state_features(obs));
        let mut a = Action {
            continuous: [0.0; AC],
            binary: [false; AD],
        };
        for (i, (c, &m)) in a.continuous.iter_mut().zip(&pol.mu).enumerate() {
            *c = self.features.denormalize(i, rbf::clamp01(m));
        }
        for (b, &p) in a.binary.iter_mut().zip(&pol.p_true) {
            *b = p >= 0.5;
        }
        Some(a)
    }

    /// `π(true | s)` of each binary action.
    pub fn binary_probabilities(&self, obs: &Observation<SB, SC>) -> [f32; AD] {
        self.policy(&self.state_features(obs)).p_true
    }

    /// `log π(a|s)` of the current policy (eq. 23–24), with continuous actions measured in
    /// range-normalized units and σ the current exploration width; the clamp is ignored.
    pub fn log_policy(&self, obs: &Observation<SB, SC>, action: &Action<AC, AD>) -> f32 {
        let pol = self.policy(&self.state_features(obs));
        let u = self.features.normalize_action(action);
        crate::actor::log_policy(&pol, &u, &action.binary)
    }

    /// Critic estimate `Q(s, a) = ωᵀφ(s, a)`.
    pub fn q_value(&self, obs: &Observation<SB, SC>, action: &Action<AC, AD>) -> f32 {
        let u = self.critic.project(&self.state_features(obs));
        dot(&u, &self.action_features(action))
    }

    /// State value `V(s) = Σ_a π(a|s) Q(s,a)` (eq. 15) as the learner computes it (see the
    /// module header for the quadrature).
    pub fn state_value(&self, obs: &Observation<SB, SC>) -> f32 {
        let ps = self.state_features(obs);
        let pol = self.policy(&ps);
        dot(
            &self.critic.project(&ps),
            &self.features.expected_action(&self.expected, &pol),
        )
    }

    /// Normalized state features `φ_s` (eq. 21), the actor's features; they sum to 1.
    pub fn state_features(&self, obs: &Observation<SB, SC>) -> [f32; FA] {
        self.features.state(obs)
    }

    /// Normalized action features `φ_a`; the critic's features are `φ_s ⊗ φ_a`, index
    /// `i · FX + j`, and sum to 1.
    pub fn action_features(&self, action: &Action<AC, AD>) -> [f32; FX] {
        self.features
            .action(&self.features.normalize_action(action), &action.binary)
    }

    /// Writes the complete learning state (weights, traces, policy, compatible weights, RNG,
    /// schedules, counters, pending decision) into `buf` in the format of
    /// [`crate::snapshot`]; returns the number of bytes written ([`Self::SNAPSHOT_LEN`]).
    /// Restoring it and continuing with the same inputs reproduces the same actions bit for
    /// bit. Hyper-parameters and ranges are not stored (they are configuration); a digest of
    /// the ranges and widths is, so a restore into differently-defined features is refused.
    ///
    /// # Errors
    /// [`ExportError::BufferTooSmall`] if `buf` is shorter than [`Self::SNAPSHOT_LEN`].
    pub fn export(&self, buf: &mut [u8]) -> Result<usize, ExportError> {
        let header = Header {
            digest: self.features.digest(),
            pending: self.pending.is_some(),
            counters: self.counters,
            rng: self.rng.state(),
            sigma: self.sigma,
            rates: [self.alpha_critic, self.alpha_actor, self.alpha_compatible],
            trace_scale: self.critic.trace_scale(),
        };
        snapshot::write(buf, &Self::SHAPE, &header, |w| {
            self.critic.save(w);
            self.actor.save(w);
            self.pending.as_ref().unwrap_or(&Pending::NONE).save(w);
            for c in &self.cycles {
                c.save(w);
            }
        })
    }

    /// Restores a snapshot written by [`Self::export`] of a learner of the same type and
    /// features. Everything is validated first; on any error the learner is untouched.
    ///
    /// # Errors
    /// [`RestoreError`] says which check failed.
    pub fn restore(&mut self, buf: &[u8]) -> Result<(), RestoreError> {
        let (h, mut r) = snapshot::read(buf, &Self::SHAPE, self.features.digest())?;
        // Validated: now apply, in the order of `export`.
        self.counters = h.counters;
        self.rng = Xoshiro128PlusPlus::from_seed(h.rng);
        self.set_sigma(h.sigma);
        [self.alpha_critic, self.alpha_actor, self.alpha_compatible] = h.rates;
        self.critic.load(&mut r, h.trace_scale);
        self.actor.load(&mut r);
        let pending = Pending::load(&mut r);
        self.pending = h.pending.then_some(pending);
        for c in &mut self.cycles {
            c.load(&mut r);
        }
        Ok(())
    }

    // ---- internals -------------------------------------------------------------------

    /// The policy at state features `ps` with the current σ.
    fn policy(&self, ps: &[f32; FA]) -> PolicyAt<AC, AD> {
        self.actor.policy(ps, self.sigma, &self.hyper.mean_held())
    }

    /// Sets σ, rebuilding the `E_π[φ_a]` table if it changed.
    fn set_sigma(&mut self, sigma: f32) {
        if sigma != self.sigma {
            self.sigma = sigma;
            self.expected = ExpectedFactors::new(self.features.unit_axis(), sigma);
        }
    }

    fn reject(&mut self, why: Rejected) -> Rejected {
        self.pending = None;
        self.critic.reset_traces();
        self.counters.skipped_non_finite += 1;
        why
    }

    /// Draws an action in the signals' units.
    fn sample(&mut self, pol: &PolicyAt<AC, AD>) -> Action<AC, AD> {
        let (mut u, binary) = pol.sample(&mut self.rng);
        if self.hyper.cycle_mirrored {
            for ((ui, c), &mu) in u.iter_mut().zip(&self.cycles).zip(&pol.mu) {
                if let Some(z) = c.mirror() {
                    *ui = rbf::clamp01(mu - pol.sigma * z);
                }
            }
        }
        let mut continuous = [0.0; AC];
        for (k, (c, &ui)) in continuous.iter_mut().zip(&u).enumerate() {
            *c = self.features.denormalize(k, ui);
        }
        Action { continuous, binary }
    }

    /// SARSA(λ) + actor update for the transition from the pending decision
    /// ([`Outcome::Started`] if none is pending); `next` is `None` at a terminal state.
    /// Weights are touched only after every number has been found finite. Returns the outcome
    /// and, after an update, `ωᵀφ_s(next)` with the new weights.
    fn learn(
        &mut self,
        reward: f32,
        applied: &Action<AC, AD>,
        took_effect: &[bool; AC],
        next: Option<(&[f32; FA], &[f32; FX], &[f32; FX])>,
    ) -> (Outcome, Option<[f32; FX]>) {
        let Some(prev) = &self.pending else {
            return (Outcome::Started, None);
        };
        if !reward.is_finite() {
            return (self.skip_non_finite(SkipReason::NonFiniteReward), None);
        }
        if applied.continuous.iter().any(|x| !x.is_finite()) {
            return (
                self.skip_non_finite(SkipReason::NonFiniteAppliedAction),
                None,
            );
        }
        let applied_u = self.features.normalize_action(applied);
        let unchanged = applied.binary == prev.action.binary
            && applied
                .continuous
                .iter()
                .zip(&prev.action.continuous)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        let computed;
        let pa_prev = if unchanged {
            &prev.pa
        } else {
            computed = self.features.action(&applied_u, &applied.binary);
            &computed
        };
        let gamma = self.hyper.gamma;
        let (q_prev, v_prev, q_next, v_next) = match next {
            Some((ps_next, pa_next, mean_next)) => {
                let both;
                let (u_prev, u_next) = match &prev.u {
                    Some(u_prev) => (u_prev, self.critic.project(ps_next)),
                    None => {
                        both = self.critic.project2(&prev.ps, ps_next);
                        (&both.0, both.1)
                    }
                };
                let [q_prev, v_prev] = dots(u_prev, [pa_prev, &prev.mean_pa]);
                let [q_next, v_next] = dots(&u_next, [pa_next, mean_next]);
                (q_prev, v_prev, q_next, v_next)
            }
            None => {
                let computed;
                let u_prev = match &prev.u {
                    Some(u) => u,
                    None => {
                        computed = self.critic.project(&prev.ps);
                        &computed
                    }
                };
                let [q_prev, v_prev] = dots(u_prev, [pa_prev, &prev.mean_pa]);
                (q_prev, v_prev, 0.0, 0.0)
            }
        };
        let td_error = reward + gamma * q_next - q_prev;
        let advantage = match self.hyper.advantage {
            Advantage::TdError => reward + gamma * v_next - v_prev,
            Advantage::QMinusV => q_prev - v_prev,
        };
        let step = self.alpha_critic * td_error;
        if !(td_error.is_finite() && advantage.is_finite() && step.is_finite()) {
            return (self.skip_non_finite(SkipReason::NonFiniteTdError), None);
        }
        let terminal;
        let next_ps = match next {
            Some((ps_next, _, _)) => ps_next,
            None => {
                terminal = [0.0; FA];
                &terminal
            }
        };
        let mut per_decision = *took_effect;
        for (e, &credit) in per_decision.iter_mut().zip(&self.hyper.credit) {
            *e &= credit == Credit::PerDecision;
        }
        let u = self.critic.update(
            &prev.ps,
            pa_prev,
            gamma * self.hyper.lambda,
            step,
            self.hyper.traces,
            next_ps,
        );
        self.actor.update(
            &prev.ps,
            &prev.pol,
            &applied_u,
            &applied.binary,
            &per_decision,
            advantage,
            self.hyper.actor_update,
            &self.hyper.mean_held(),
            self.alpha_actor,
            self.alpha_compatible,
        );
        let latches = self
            .cycles
            .iter_mut()
            .zip(took_effect)
            .zip(&self.hyper.credit);
        let sampled_u = self.features.normalize_action(&prev.action);
        for ((((cycle, &effect), &credit), &mu), &u) in latches.zip(&prev.pol.mu).zip(&sampled_u) {
            if effect && credit == Credit::Cycle {
                let sigma = prev.pol.sigma;
                cycle.latch(Latch {
                    ps: prev.ps,
                    mu,
                    sigma,
                    z: (u - mu) / sigma,
                });
            }
        }
        self.counters.updates += 1;
        (
            Outcome::Learned {
                td_error,
                advantage,
            },
            next.map(|_| u),
        )
    }

    fn skip_non_finite(&mut self, why: SkipReason) -> Outcome {
        self.critic.reset_traces();
        self.counters.skipped_non_finite += 1;
        Outcome::Skipped(why)
    }
}

#[cfg(test)]
mod tests;
