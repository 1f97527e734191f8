//! Learning behaviour with known answers: SARSA(λ) on a chain MDP, the actor on a two-armed
//! and on a continuous quadratic bandit, determinism of the action sequence.

use learner::{
    Action, ActorCritic, ActorUpdate, Config, Credit, CycleOutcome, HyperParameters, Observation,
    Outcome, PaperLearner, Range, Traces,
};
use rand_xoshiro::Xoshiro128PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

/// Four states from two binary signals, one binary action: 4 · 2 = 8 critic weights.
type Chain = ActorCritic<2, 0, 0, 1, 3, 4, 2>;
/// No state, one binary action.
type TwoArmed = ActorCritic<0, 0, 0, 1, 3, 1, 2>;
/// No state, one continuous action.
type Quadratic = ActorCritic<0, 0, 1, 0, 3, 1, 3>;
/// One continuous state, one continuous action, 3 centres each.
type OnState = ActorCritic<0, 1, 1, 0, 3, 3, 3>;

fn uniform(rng: &mut Xoshiro128PlusPlus) -> f64 {
    (rng.next_u32() >> 8) as f64 / 16_777_216.0
}

fn chain_obs(s: usize) -> Observation<2, 0> {
    Observation {
        binary: [s & 2 != 0, s & 1 != 0],
        continuous: [],
    }
}

/// Chain 0–1–2–3: action `true` moves right, `false` left (walls at the ends); reward 1 for
/// every transition that lands on state 3.
fn chain_next(s: usize, right: bool) -> (usize, f64) {
    let n = if right {
        (s + 1).min(3)
    } else {
        s.saturating_sub(1)
    };
    (n, if n == 3 { 1.0 } else { 0.0 })
}

/// Q^π of the uniformly random policy, γ = 0.9, by value iteration in f64 (contraction
/// 0.9^2000 ≈ 0: exact to machine precision).
fn chain_q_true() -> [[f64; 2]; 4] {
    let mut q = [[0.0f64; 2]; 4];
    for _ in 0..2000 {
        let mut nq = [[0.0; 2]; 4];
        for (s, row) in nq.iter_mut().enumerate() {
            for (a, v) in row.iter_mut().enumerate() {
                let (n, r) = chain_next(s, a == 1);
                *v = r + 0.9 * 0.5 * (q[n][0] + q[n][1]);
            }
        }
        q = nq;
    }
    q
}

fn run_chain(traces: Traces) -> [[f64; 2]; 4] {
    let hyper = HyperParameters {
        actor_alpha: 0.0, // fixed uniform policy: the critic must find Q^π
        alpha_decay_episodes: 20.0,
        traces,
        ..HyperParameters::default()
    };
    let mut l = Chain::new(
        &Config {
            state_ranges: [],
            action_ranges: [],
            hyper,
        },
        17,
    )
    .unwrap();
    let mut s = 0;
    let mut d = l
        .step(
            &chain_obs(s),
            0.0,
            &Action {
                continuous: [],
                binary: [false],
            },
        )
        .unwrap();
    let mut r = 0.0;
    for _episode in 0..400 {
        for _ in 0..100 {
            let (n, rew) = chain_next(s, d.action.binary[0]);
            let applied = d.action;
            s = n;
            r = rew;
            d = l.step(&chain_obs(s), r as f32, &applied).unwrap();
            assert!(!matches!(d.outcome, Outcome::Skipped(_)));
        }
        l.end_episode();
    }
    let _ = r;
    assert_eq!(l.binary_probabilities(&chain_obs(2)), [0.5]);
    let mut q = [[0.0; 2]; 4];
    for (s, row) in q.iter_mut().enumerate() {
        for (a, v) in row.iter_mut().enumerate() {
            *v = l.q_value(
                &chain_obs(s),
                &Action {
                    continuous: [],
                    binary: [a == 1],
                },
            ) as f64;
        }
    }
    q
}

/// SARSA(λ) with either trace kind converges to the known Q^π of the chain within 0.08
/// (values 1.5–4.0; 40 000 transitions, α decaying 0.1 → 0.005; measured max error ≈ 0.04).
#[test]
fn sarsa_lambda_converges_to_known_q_on_chain() {
    let want = chain_q_true();
    // spot-check the reference: Q(3, right) = 1 + 0.9 V(3)
    assert!((want[3][1] - (1.0 + 0.45 * (want[3][0] + want[3][1]))).abs() < 1e-9);
    for traces in [Traces::Accumulating, Traces::Replacing] {
        let got = run_chain(traces);
        for s in 0..4 {
            for a in 0..2 {
                let err = (got[s][a] - want[s][a]).abs();
                assert!(
                    err < 0.08,
                    "{traces:?} Q({s},{a}) = {} want {}",
                    got[s][a],
                    want[s][a]
                );
            }
        }
    }
}

fn two_armed(update: ActorUpdate) -> f32 {
    let hyper = HyperParameters {
        actor_update: update,
        alpha_decay_episodes: f32::INFINITY,
        ..HyperParameters::default()
    };
    let mut l = TwoArmed::new(
        &Config {
            state_ranges: [],
            action_ranges: [],
            hyper,
        },
        99,
    )
    .unwrap();
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(5);
    let obs = Observation {
        binary: [],
        continuous: [],
    };
    let none = Action {
        continuous: [],
        binary: [false],
    };
    for _ in 0..3000 {
        let d = l.step(&obs, 0.0, &none).unwrap();
        // arm `true` pays 1.0, arm `false` 0.4, both ± 0.5 uniform noise
        let mean = if d.action.binary[0] { 1.0 } else { 0.4 };
        let r = mean + (uniform(&mut rng) - 0.5);
        let out = l.terminate(r as f32, &d.action);
        assert!(matches!(out, Outcome::Learned { .. }));
    }
    l.binary_probabilities(&obs)[0]
}

/// The actor picks the better arm: π(better) ≥ 0.98 after 3000 pulls, for both updates
/// (measured: 0.997 policy gradient, 1.0 natural).
#[test]
fn actor_finds_better_arm_of_two_armed_bandit() {
    for update in [ActorUpdate::PolicyGradient, ActorUpdate::NaturalCompatible] {
        let p = two_armed(update);
        assert!(p >= 0.98, "{update:?}: π(better arm) = {p}");
    }
}

fn quadratic(update: ActorUpdate) -> f32 {
    let hyper = HyperParameters {
        actor_update: update,
        alpha_decay_episodes: f32::INFINITY,
        sigma: 0.2,
        sigma_decay: 0.999,
        sigma_min: 0.05,
        ..HyperParameters::default()
    };
    let cfg = Config {
        state_ranges: [],
        action_ranges: [Range::new(0.0, 10.0)],
        hyper,
    };
    let mut l = Quadratic::new(&cfg, 3).unwrap();
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(6);
    let obs = Observation {
        binary: [],
        continuous: [],
    };
    for _ in 0..4000 {
        let d = l
            .step(
                &obs,
                0.0,
                &Action {
                    continuous: [0.0],
                    binary: [],
                },
            )
            .unwrap();
        let a = d.action.continuous[0] as f64;
        assert!((0.0..=10.0).contains(&a));
        let r = 1.0 - ((a - 7.0) / 3.0).powi(2) + 0.1 * (uniform(&mut rng) - 0.5);
        l.terminate(r as f32, &d.action);
    }
    l.greedy_action(&obs).unwrap().continuous[0]
}

/// The Gaussian actor finds the optimum 7 of r = 1 − ((a − 7)/3)² on [0, 10] from its start at
/// mid-range (5) to within ± 0.2, for both updates (measured: 7.03 and 7.07).
#[test]
fn actor_finds_optimum_of_quadratic_bandit() {
    for update in [ActorUpdate::PolicyGradient, ActorUpdate::NaturalCompatible] {
        let a = quadratic(update);
        assert!((a - 7.0).abs() < 0.2, "{update:?}: greedy action {a}");
    }
}

/// A latched "priming time" on 0..15 s: the value drawn at every 6th decision starts a cycle
/// whose energy per litre is `P·T / V(T)` with `V = clamp(T − 0.5, 0, 3.5)` (evacuation 0.5 s,
/// container full at 4 s), reported 5 decisions later through `cycle_outcome`. The
/// per-decision reward is noise only. Returns the greedy priming time after `cycles` cycles
/// and how many cycles were learned from.
fn latched_pump(credit: Credit, cycles: usize) -> (f32, u32) {
    latched_pump_with(credit, false, cycles)
}

fn latched_pump_with(credit: Credit, mirrored: bool, cycles: usize) -> (f32, u32) {
    let hyper = HyperParameters {
        cycle_mirrored: mirrored,
        alpha_decay_episodes: f32::INFINITY,
        sigma: 0.2,
        sigma_decay: 0.99,
        sigma_min: 0.01,
        credit: [credit],
        cycle_alpha: 0.005,
        ..HyperParameters::default()
    };
    let cfg = Config {
        state_ranges: [],
        action_ranges: [Range::new(0.0, 15.0)],
        hyper,
    };
    let mut l = Quadratic::new(&cfg, 5).unwrap();
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(8);
    let obs = Observation {
        binary: [],
        continuous: [],
    };
    let mut applied = Action {
        continuous: [0.0],
        binary: [],
    };
    let mut latched_t = None;
    let mut learned = 0;
    for k in 0..6 * cycles {
        let noise = 0.1 * (uniform(&mut rng) - 0.5) as f32;
        let took_effect = [k % 6 == 1];
        let d = l
            .step_with_effect(&obs, noise, &applied, &took_effect)
            .unwrap();
        if k % 6 == 1 {
            // The previous decision's value was latched by this cycle.
            latched_t = Some(applied.continuous[0]);
        }
        if k % 6 == 0
            && let Some(t) = latched_t.take()
        {
            let v = (t - 0.5).clamp(0.0, 3.5).max(0.01);
            let j_per_l = 0.4 * t / v;
            if let CycleOutcome::Learned { .. } = l.cycle_outcome(0, -j_per_l, t) {
                learned += 1;
            }
        }
        applied = d.action;
        if k % 30 == 29 {
            l.end_episode();
        }
    }
    (l.greedy_action(&obs).unwrap().continuous[0], learned)
}

/// Cycle-level credit finds a latched action's kinked interior optimum (4 s of 0..15 s, where
/// the container is full) from mid-range (7.5 s) within ± 0.4 s in 1500 cycles, every cycle
/// credited; the per-decision actor, whose rewards carry nothing about the choice, does not
/// get within 1.5 s (measured: 3.93 s and 7.60 s).
#[test]
fn cycle_credit_finds_a_latched_interior_optimum() {
    let (t, learned) = latched_pump(Credit::Cycle, 1500);
    assert!((t - 4.0).abs() < 0.4, "cycle credit: greedy priming {t} s");
    assert_eq!(
        learned, 1499,
        "every cycle but the last is reported before the end"
    );
    let (t, learned) = latched_pump(Credit::PerDecision, 1500);
    assert!(
        (t - 4.0).abs() > 1.5,
        "per-decision actor: greedy priming {t} s"
    );
    assert_eq!(learned, 0);
}

/// With mirrored sampling, every second latched sample is the first one reflected about the
/// mean (`μ − σz` after `μ + σz`, the mean unchanged in between when no outcome arrived),
/// then a fresh sample follows; and the mirrored learner still finds the kinked optimum
/// within ± 0.4 s (measured: 3.67 s, the optimum of the smoothed cost: the cost rises 7×
/// faster above the kink than below it, so exploration pulls the best mean below 4 s).
#[test]
fn mirrored_sampling_pairs_latched_samples() {
    let cfg = Config {
        state_ranges: [],
        action_ranges: [Range::new(0.0, 15.0)],
        hyper: HyperParameters {
            credit: [Credit::Cycle],
            cycle_mirrored: true,
            sigma: 0.2,
            ..HyperParameters::default()
        },
    };
    let mut l = Quadratic::new(&cfg, 4).unwrap();
    let obs = Observation {
        binary: [],
        continuous: [],
    };
    let mu = l.greedy_action(&obs).unwrap().continuous[0];
    let mut applied = Action {
        continuous: [mu],
        binary: [],
    };
    // Every third decision's value is latched (reported as taking effect by the next step,
    // as a pump start would), so decisions 0, 3, 6, … are latched; no cycle outcome is
    // reported, so the mean stays where it is. Latch 0 (fresh) opens a pair, decision 3
    // mirrors it and closes it, decision 6 is fresh again, and so on.
    let mut latched = Vec::new();
    for k in 0..19usize {
        let d = l
            .step_with_effect(&obs, 0.0, &applied, &[k % 3 == 1])
            .unwrap();
        applied = d.action;
        if k % 3 == 0 {
            latched.push(d.action.continuous[0]);
        }
    }
    let cases = [(0usize, 1usize), (2, 3), (4, 5)];
    for (fresh, mirror) in cases {
        let (a, b) = (latched[fresh] - mu, latched[mirror] - mu);
        assert!(
            (a + b).abs() < 1e-4 && a.abs() > 1e-3,
            "pair {fresh}/{mirror}: {} and {} about {mu}",
            latched[fresh],
            latched[mirror]
        );
    }
    assert!(
        (latched[1] - mu + (latched[2] - mu)).abs() > 1e-3,
        "a new pair starts fresh"
    );
    let (t, learned) = latched_pump_with(Credit::Cycle, true, 1500);
    assert!((t - 4.0).abs() < 0.4, "mirrored: greedy priming {t} s");
    assert_eq!(learned, 1499);
}

/// One cycle-credited action on 0..15 s over a one-dimensional state (3 RBF centres on
/// 0..1): every decision's value is latched and its cycle reported at once with reward
/// `−|t − 4|` and on-time `report(t)`. Returns the greedy action at states 0, 0.5 and 1
/// after `cycles` cycles, all at state 0.
fn latched_on_state(
    sampled: bool,
    spread: f32,
    report: impl Fn(f32) -> f32,
    cycles: usize,
) -> [f32; 3] {
    let cfg = Config {
        state_ranges: [Range::new(0.0, 1.0)],
        action_ranges: [Range::new(0.0, 15.0)],
        hyper: HyperParameters {
            credit: [Credit::Cycle],
            cycle_mirrored: true,
            cycle_score_sampled: sampled,
            cycle_step_spread: spread,
            cycle_alpha: 0.005,
            sigma: 0.02,
            sigma_min: 0.02,
            ..HyperParameters::default()
        },
    };
    let mut l = OnState::new(&cfg, 7).unwrap();
    let at = |x: f32| Observation {
        binary: [],
        continuous: [x],
    };
    let mut applied = Action {
        continuous: [7.5],
        binary: [],
    };
    for _ in 0..cycles {
        let d = l
            .step_with_effect(&at(0.0), 0.0, &applied, &[true])
            .unwrap();
        let t = applied.continuous[0];
        l.cycle_outcome(0, -(t - 4.0).abs(), report(t));
        applied = d.action;
    }
    [0.0, 0.5, 1.0].map(|x| l.greedy_action(&at(x)).unwrap().continuous[0])
}

/// With the score of the sample as drawn, how the caller reports the on-time does not
/// matter: rounding it up to whole 0.1 s scans gives bit for bit the same learner as
/// reporting it exactly. Scored by the reported value, the rounding moves the result.
#[test]
fn sampled_score_ignores_the_callers_rounding() {
    let scan = |t: f32| (t * 10.0).ceil() / 10.0;
    let exact = latched_on_state(true, 0.0, |t| t, 400);
    let rounded = latched_on_state(true, 0.0, scan, 400);
    assert_eq!(exact.map(f32::to_bits), rounded.map(f32::to_bits));
    let applied_exact = latched_on_state(false, 0.0, |t| t, 400);
    let applied_rounded = latched_on_state(false, 0.0, scan, 400);
    assert_ne!(applied_exact[0].to_bits(), applied_rounded[0].to_bits());
}

/// A spread `ρ` of the cycle-level step moves the mean at states never latched by at least
/// `ρ` of its move at the latched state (state 0). At state 1, the far end, the share is
/// `ρ + (1 − ρ)·s₀`, with `s₀` that of the normalized LMS step alone (the RBFs overlap:
/// measured 0.46): the table's bands, and exactly 1 with `ρ = 1`. From 7.5 s towards the
/// optimum 4 s, 300 cycles.
#[test]
fn spread_steps_move_the_mean_at_every_state() {
    // (ρ, smallest and largest share at state 1 of the move at state 0)
    let table = [
        (0.0f32, 0.40f32, 0.52f32),
        (0.5, 0.70, 0.76),
        (1.0, 0.9999, 1.0001),
    ];
    for (rho, lo, hi) in table {
        let [at0, mid, at1] = latched_on_state(true, rho, |t| t, 300);
        let moved = 7.5 - at0;
        assert!(
            moved > 1.0,
            "ρ = {rho}: the latched state's mean moved {moved} s"
        );
        let share = (7.5 - at1) / moved;
        assert!(
            (lo..=hi).contains(&share),
            "ρ = {rho}: share {share} at state 1"
        );
        assert!(
            7.5 - mid >= rho * moved - 1e-3,
            "ρ = {rho}: state 0.5 at {mid} s"
        );
    }
}

/// A cycle outcome without a latch, for an action without cycle credit, or with a non-finite
/// reward changes nothing (the latch is dropped in the last case).
#[test]
fn cycle_outcome_refusals() {
    let cfg = Config {
        state_ranges: [],
        action_ranges: [Range::new(0.0, 15.0)],
        hyper: HyperParameters {
            credit: [Credit::Cycle],
            ..HyperParameters::default()
        },
    };
    let mut l = Quadratic::new(&cfg, 1).unwrap();
    let obs = Observation {
        binary: [],
        continuous: [],
    };
    let a0 = Action {
        continuous: [0.0],
        binary: [],
    };
    assert_eq!(l.cycle_outcome(0, -1.0, 5.0), CycleOutcome::NotLatched);
    assert_eq!(l.cycle_outcome(1, -1.0, 5.0), CycleOutcome::NotLatched);
    let d = l.step(&obs, 0.0, &a0).unwrap();
    l.step_with_effect(&obs, 0.0, &d.action, &[true]).unwrap();
    let before = l.greedy_action(&obs).unwrap();
    assert_eq!(l.cycle_outcome(0, f32::NAN, 5.0), CycleOutcome::NonFinite);
    assert_eq!(l.cycle_outcome(0, -1.0, 5.0), CycleOutcome::NotLatched);
    assert_eq!(l.greedy_action(&obs).unwrap(), before);
    // No cycle credit for action 0: its latch is never kept.
    let mut cfg = cfg;
    cfg.hyper.credit = [Credit::PerDecision];
    let mut m = Quadratic::new(&cfg, 1).unwrap();
    let d = m.step(&obs, 0.0, &a0).unwrap();
    m.step_with_effect(&obs, 0.0, &d.action, &[true]).unwrap();
    assert_eq!(m.cycle_outcome(0, -1.0, 5.0), CycleOutcome::NotLatched);
    // A setting for an action that does not exist does not compile (`Credit`'s doc test).
}

fn paper_config() -> Config<2, 3> {
    Config {
        state_ranges: [Range::new(0.0, 100.0), Range::new(0.0, 100.0)],
        action_ranges: [
            Range::new(0.5, 5.0),
            Range::new(0.5, 5.0),
            Range::new(0.0, 1.0),
        ],
        hyper: HyperParameters {
            sigma_decay: 0.99,
            ..HyperParameters::default()
        },
    }
}

/// A toy closed loop: levels follow the actions, reward penalizes the belt speed.
fn run_paper(seed: u64, steps: usize) -> Vec<Action<3, 1>> {
    let mut l = PaperLearner::new(&paper_config(), seed).unwrap();
    let mut levels = [50.0f32, 50.0];
    let mut applied = Action {
        continuous: [1.0; 3],
        binary: [false],
    };
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let obs = Observation {
            binary: [levels[0] > 80.0, levels[1] < 20.0],
            continuous: levels,
        };
        let r = levels[0] / 100.0 - applied.continuous[2];
        let d = l.step(&obs, r, &applied).unwrap();
        applied = d.action;
        levels[0] = (levels[0] + applied.continuous[0] - 2.0).clamp(0.0, 100.0);
        levels[1] = (levels[1] + applied.continuous[1] - if applied.binary[0] { 3.0 } else { 1.0 })
            .clamp(0.0, 100.0);
        if k % 50 == 49 {
            l.end_episode();
        }
        out.push(d.action);
    }
    out
}

/// Same seed ⇒ bit-identical action sequence over 2000 closed-loop decisions; another seed
/// ⇒ a different one.
#[test]
fn same_seed_gives_identical_actions() {
    let a = run_paper(42, 2000);
    let b = run_paper(42, 2000);
    let c = run_paper(43, 2000);
    let bits = |v: &[Action<3, 1>]| -> Vec<u32> {
        v.iter()
            .flat_map(|a| {
                a.continuous
                    .iter()
                    .map(|x| x.to_bits())
                    .chain([a.binary[0] as u32])
            })
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
}
