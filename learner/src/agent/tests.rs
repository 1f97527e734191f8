//! Unit tests that need the learner's internals (parameters, weights).
#![allow(clippy::needless_range_loop)] // index tables read clearer in tests

use crate::actor::{Actor, ActorUpdate, PolicyAt};
use crate::*;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro128PlusPlus;

fn paper_config() -> Config<2, 3> {
    Config {
        state_ranges: [Range::new(0.0, 100.0), Range::new(0.0, 100.0)],
        action_ranges: [
            Range::new(0.5, 5.0),
            Range::new(0.5, 5.0),
            Range::new(0.0, 1.0),
        ],
        hyper: HyperParameters::default(),
    }
}

fn noise(rng: &mut Xoshiro128PlusPlus, scale: f32) -> f32 {
    ((rng.next_u32() >> 8) as f32 / 16_777_216.0 - 0.5) * 2.0 * scale
}

/// A learner with random (seeded) policy parameters, to probe the score away from θ = 0.
fn randomized() -> PaperLearner {
    let mut l = PaperLearner::new(&paper_config(), 3).unwrap();
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(11);
    for row in l.actor.theta.c.iter_mut() {
        for x in row.iter_mut() {
            *x = 0.5 + noise(&mut rng, 0.4);
        }
    }
    for pair in l.actor.theta.d.iter_mut() {
        for x in pair.iter_mut().flatten() {
            *x = noise(&mut rng, 2.0);
        }
    }
    l
}

/// ∇_θ log π of both policy kinds against central finite differences of `log_policy`.
///
/// Gaussian block: `log π` is a quadratic in θ, so central differences are exact up to f32
/// rounding; tolerance 2·10⁻³ absolute (gradients are O(1–10)). Softmax block: `log π` goes
/// through micromath's `exp`/`ln` (relative error ≤ 2.5·10⁻³, piecewise smooth), so with
/// h = 0.05 the difference quotient carries up to ~0.01 of approximation error; tolerance
/// 0.015 absolute on gradients of O(0.1–1).
#[test]
fn score_matches_finite_differences() {
    let base = randomized();
    let probes = [
        (
            Observation {
                binary: [false, true],
                continuous: [20.0, 70.0],
            },
            [1.2f32, 4.1, 0.3],
            true,
        ),
        (
            Observation {
                binary: [true, true],
                continuous: [95.0, 5.0],
            },
            [3.0, 0.9, 0.8],
            false,
        ),
        (
            Observation {
                binary: [true, false],
                continuous: [50.0, 50.0],
            },
            [2.2, 2.8, 0.5],
            true,
        ),
    ];
    let mut checked = 0;
    for (obs, cont, bit) in probes {
        let action = Action {
            continuous: cont,
            binary: [bit],
        };
        let ps = base.state_features(&obs);
        let pol = base.actor.policy(&ps, base.sigma, &[false; 3]);
        let u = base.features.normalize_action(&action);
        let coef = Actor::<36, 3, 1>::score_coefficients(&pol, &u, &[bit]);
        // Continuous parameters θ_c[k][i]
        for k in 0..3 {
            for i in (0..36).step_by(5) {
                let h = 1e-2;
                let mut plus = base.clone();
                plus.actor.theta.c[k][i] += h;
                let mut minus = base.clone();
                minus.actor.theta.c[k][i] -= h;
                let fd =
                    (plus.log_policy(&obs, &action) - minus.log_policy(&obs, &action)) / (2.0 * h);
                let analytic = coef.c[k] * ps[i];
                assert!(
                    (fd - analytic).abs() < 2e-3,
                    "c k={k} i={i}: fd {fd} vs {analytic}"
                );
                checked += 1;
            }
        }
        // Discrete parameters θ_d[0][value][i]
        for v in 0..2 {
            for i in (0..36).step_by(5) {
                let h = 5e-2;
                let mut plus = base.clone();
                plus.actor.theta.d[0][v][i] += h;
                let mut minus = base.clone();
                minus.actor.theta.d[0][v][i] -= h;
                let fd =
                    (plus.log_policy(&obs, &action) - minus.log_policy(&obs, &action)) / (2.0 * h);
                let analytic = coef.d[0][v] * ps[i];
                assert!(
                    (fd - analytic).abs() < 1.5e-2,
                    "d v={v} i={i}: fd {fd} vs {analytic}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 3 * (3 * 8 + 2 * 8));
}

/// Policy at θ: means are θ_cᵀφ_s (sum of φ_s is 1, so θ = ½ gives ½) and π(true) is the
/// sigmoid of the preference difference.
#[test]
fn policy_values_at_known_parameters() {
    let l = PaperLearner::new(&paper_config(), 1).unwrap();
    let obs = Observation {
        binary: [true, false],
        continuous: [33.0, 81.0],
    };
    let pol: PolicyAt<3, 1> = l.actor.policy(&l.state_features(&obs), 0.2, &[false; 3]);
    for m in pol.mu {
        assert!((m - 0.5).abs() < 1e-6);
    }
    assert_eq!(pol.p_true, [0.5]);
    let table: [(f32, f32); 4] = [
        (0.0, 0.5),
        (2.0, 0.880_797),
        (-2.0, 0.119_203),
        (200.0, 1.0),
    ];
    for (x, want) in table {
        assert!((actor::sigmoid(x) - want).abs() < 2e-3, "sigmoid({x})");
    }
}

fn applied_of(d: &Decision<3, 1>) -> Action<3, 1> {
    d.action
}

/// NaN reward, NaN applied action and NaN observation skip learning: weights and policy are
/// bit-identical, the counter increments, and traces are cleared.
#[test]
fn non_finite_inputs_leave_weights_unchanged() {
    let mut l = PaperLearner::new(&paper_config(), 5).unwrap();
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(9);
    let mut obs = Observation {
        binary: [false, false],
        continuous: [10.0, 90.0],
    };
    let mut d = l
        .step(
            &obs,
            0.0,
            &Action {
                continuous: [1.0; 3],
                binary: [false],
            },
        )
        .unwrap();
    for _ in 0..200 {
        obs.continuous = [50.0 + noise(&mut rng, 50.0), 50.0 + noise(&mut rng, 50.0)];
        d = l.step(&obs, noise(&mut rng, 1.0), &applied_of(&d)).unwrap();
    }
    assert_eq!(l.counters().updates, 200);
    let traces_nonzero = |l: &PaperLearner| l.critic.e_hat.iter().flatten().any(|&e| e != 0.0);
    assert!(traces_nonzero(&l));

    // NaN reward
    let (w, theta) = (l.critic.w, l.actor.theta.clone());
    let d2 = l.step(&obs, f32::NAN, &applied_of(&d)).unwrap();
    assert_eq!(d2.outcome, Outcome::Skipped(SkipReason::NonFiniteReward));
    assert_eq!(l.critic.w, w);
    assert_eq!(l.actor.theta, theta);
    assert!(!traces_nonzero(&l));
    assert_eq!(l.counters().skipped_non_finite, 1);
    assert_eq!(l.counters().updates, 200);

    // infinite reward
    let d3 = l.step(&obs, f32::INFINITY, &applied_of(&d2)).unwrap();
    assert_eq!(d3.outcome, Outcome::Skipped(SkipReason::NonFiniteReward));
    assert_eq!(l.critic.w, w);

    // NaN applied action
    let mut bad = d3.action;
    bad.continuous[1] = f32::NAN;
    let d4 = l.step(&obs, 1.0, &bad).unwrap();
    assert_eq!(
        d4.outcome,
        Outcome::Skipped(SkipReason::NonFiniteAppliedAction)
    );
    assert_eq!(l.critic.w, w);
    assert_eq!(l.actor.theta, theta);
    assert_eq!(l.counters().skipped_non_finite, 3);

    // NaN observation: rejected, no action, pending dropped
    let nan_obs = Observation {
        binary: [false, false],
        continuous: [f32::NAN, 1.0],
    };
    assert_eq!(
        l.step(&nan_obs, 1.0, &d4.action),
        Err(Rejected::NonFiniteObservation)
    );
    assert!(!l.has_pending());
    assert_eq!(l.critic.w, w);
    assert_eq!(l.counters().skipped_non_finite, 4);
    assert_eq!(l.greedy_action(&nan_obs), None);
    // the next finite observation starts a new chain
    let d5 = l.step(&obs, 1.0, &d4.action).unwrap();
    assert_eq!(d5.outcome, Outcome::Started);
    assert_eq!(l.critic.w, w);
    // and the one after learns again
    let d6 = l.step(&obs, 1.0, &d5.action).unwrap();
    assert!(matches!(d6.outcome, Outcome::Learned { .. }));
    assert_ne!(l.critic.w, w);
}

/// A finite but absurd reward cannot overflow a weight: weights are clamped to the limit.
#[test]
fn huge_finite_reward_keeps_weights_finite() {
    let mut l = PaperLearner::new(&paper_config(), 5).unwrap();
    let obs = Observation {
        binary: [true, false],
        continuous: [30.0, 60.0],
    };
    let mut d = l
        .step(
            &obs,
            0.0,
            &Action {
                continuous: [1.0; 3],
                binary: [false],
            },
        )
        .unwrap();
    for _ in 0..50 {
        d = l.step(&obs, f32::MAX, &d.action).unwrap();
    }
    let all = l
        .critic
        .w
        .iter()
        .flatten()
        .chain(l.actor.theta.c.iter().flatten());
    for &w in all {
        assert!(w.is_finite() && w.abs() <= WEIGHT_LIMIT);
    }
    // and the learner still decides finite actions
    let a = l.step(&obs, 0.0, &d.action).unwrap().action;
    assert!(a.continuous.iter().all(|x| x.is_finite()));
}

/// `skip` drops the pending decision and clears traces without touching weights.
#[test]
fn skip_breaks_the_chain() {
    let mut l = PaperLearner::new(&paper_config(), 8).unwrap();
    let obs = Observation {
        binary: [true, true],
        continuous: [30.0, 60.0],
    };
    let mut d = l
        .step(
            &obs,
            0.0,
            &Action {
                continuous: [1.0; 3],
                binary: [false],
            },
        )
        .unwrap();
    for i in 0..10 {
        d = l.step(&obs, i as f32, &d.action).unwrap();
    }
    let w = l.critic.w;
    l.skip();
    assert!(!l.has_pending());
    assert!(l.critic.e_hat.iter().flatten().all(|&e| e == 0.0));
    assert_eq!(l.critic.w, w);
    assert_eq!(l.counters().skipped_by_caller, 1);
    assert_eq!(
        l.step(&obs, 5.0, &d.action).unwrap().outcome,
        Outcome::Started
    );
}

/// The SARSA(λ) update touches exactly what the formulas say: after one step from zero
/// weights with accumulating traces, e = φ and ω = αδφ with δ = r.
#[test]
fn first_sarsa_step_by_hand() {
    let mut l = PaperLearner::new(&paper_config(), 2).unwrap();
    let obs = Observation {
        binary: [false, true],
        continuous: [10.0, 40.0],
    };
    let d0 = l
        .step(
            &obs,
            0.0,
            &Action {
                continuous: [1.0; 3],
                binary: [false],
            },
        )
        .unwrap();
    let applied = Action {
        continuous: [2.0, 3.0, 0.25],
        binary: [true],
    };
    let d1 = l.step(&obs, 2.0, &applied).unwrap();
    let _ = d0;
    assert_eq!(
        d1.outcome,
        Outcome::Learned {
            td_error: 2.0,
            advantage: 2.0
        }
    );
    let ps = l.state_features(&obs);
    let pa = l.action_features(&applied);
    for i in 0..36 {
        for j in 0..54 {
            let phi = ps[i] * pa[j];
            assert!((l.critic.trace(i, j) - phi).abs() < 1e-7);
            assert!((l.critic.w[i][j] - 0.1 * 2.0 * phi).abs() < 1e-7);
        }
    }
    // Q(s, applied) = αδ‖φ‖²
    let norm2: f32 = ps.iter().map(|x| x * x).sum::<f32>() * pa.iter().map(|x| x * x).sum::<f32>();
    assert!((l.q_value(&obs, &applied) - 0.2 * norm2).abs() < 1e-6);
}

/// The scaled-trace, column-blocked critic update equals the textbook SARSA(λ) update
/// (`e ← γλe + φ` or `max(γλe, φ)`, `ω ← ω + αδe`, computed in f64) over 400 steps, which
/// include 6 folds of the trace scale (γλ = 0.81, fold below 2⁻²⁰); and the projection it
/// returns is bit-identical to `project` of the new weights.
#[test]
fn critic_update_equals_textbook_form() {
    use crate::critic::Critic;
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(77);
    for traces in [Traces::Accumulating, Traces::Replacing] {
        let mut c = Critic::<36, 54>::new();
        let mut w_ref = [[0.0f64; 54]; 36];
        let mut e_ref = [[0.0f64; 54]; 36];
        let decay = 0.81f32;
        let mut max_rel = 0.0f64;
        for t in 0..400 {
            let mut ps = [0.0f32; 36];
            let mut pa = [0.0f32; 54];
            let mut next = [0.0f32; 36];
            for x in ps.iter_mut().chain(pa.iter_mut()).chain(next.iter_mut()) {
                *x = (rng.next_u32() >> 8) as f32 / 16_777_216.0;
            }
            let s: f32 = ps.iter().sum();
            ps.iter_mut().for_each(|x| *x /= s);
            let s: f32 = pa.iter().sum();
            pa.iter_mut().for_each(|x| *x /= s);
            let ad = noise(&mut rng, 0.5);
            let carry = c.update(&ps, &pa, decay, ad, traces, &next);
            assert_eq!(carry, c.project(&next), "t={t}: carry differs from project");
            let (p1, p2) = c.project2(&next, &ps);
            assert_eq!((p1, p2), (c.project(&next), c.project(&ps)));
            for i in 0..36 {
                for j in 0..54 {
                    let phi = ps[i] as f64 * pa[j] as f64;
                    e_ref[i][j] = match traces {
                        Traces::Accumulating => decay as f64 * e_ref[i][j] + phi,
                        Traces::Replacing => (decay as f64 * e_ref[i][j]).max(phi),
                    };
                    w_ref[i][j] += ad as f64 * e_ref[i][j];
                }
            }
        }
        let scale = w_ref.iter().flatten().fold(0.0f64, |m, &w| m.max(w.abs()));
        for i in 0..36 {
            for j in 0..54 {
                max_rel = max_rel.max((c.w[i][j] as f64 - w_ref[i][j]).abs() / scale);
                let e = c.trace(i, j) as f64;
                assert!(
                    (e - e_ref[i][j]).abs() <= 1e-5 * (1.0 + e_ref[i][j]),
                    "{traces:?} e[{i}][{j}]"
                );
            }
        }
        assert!(
            max_rel < 1e-5,
            "{traces:?}: max weight error {max_rel} of max |w|"
        );
    }
}

/// `mean_in_range`: the Gaussian mean is θᵀφ_s clamped to [0, 1], and a policy-gradient step
/// that would push θᵀφ_s further out of the range at the updated state is dropped, while one
/// that moves it back is taken. Table of (θ_c entries, applied u, advantage, in_range) →
/// (mean seen by the policy, θᵀφ_s after the step); tolerance 1e-5 on values of O(1).
#[test]
fn mean_in_range_clamps_the_mean_and_projects_the_step() {
    let l = PaperLearner::new(&paper_config(), 1).unwrap();
    let obs = Observation {
        binary: [false, true],
        continuous: [40.0, 60.0],
    };
    let ps = l.state_features(&obs);
    let sigma = 0.1f32;
    let alpha = 0.5f32;
    // The step on θᵀφ_s is α·A·(u − μ)·φ_sᵀφ_s (σ² cancels the score's 1/σ²).
    let pp = crate::critic::dot(&ps, &ps);
    let table: [(f32, f32, f32, bool, f32, f32); 6] = [
        // above the range: an outward step (u < μ with A < 0) is dropped ...
        (1.5, 0.9, -1.0, true, 1.0, 1.5),
        // ... an inward one (u < μ with A > 0) is taken, from the clamped mean
        (1.5, 0.9, 1.0, true, 1.0, 1.5 - alpha * 0.1 * pp),
        // below the range, mirrored
        (-0.5, 0.1, -1.0, true, 0.0, -0.5),
        (-0.5, 0.1, 1.0, true, 0.0, -0.5 + alpha * 0.1 * pp),
        // the paper's unbounded mean: the mean is θᵀφ_s and every step is taken
        (1.5, 0.9, -1.0, false, 1.5, 1.5 + alpha * 0.6 * pp),
        // inside the range both agree
        (0.5, 0.6, 1.0, true, 0.5, 0.5 + alpha * 0.1 * pp),
    ];
    for (theta, u, adv, in_range, want_mu, want_after) in table {
        let mut actor: Actor<36, 3, 1> = Actor::new();
        for x in actor.theta.c[0].iter_mut() {
            *x = theta;
        }
        let held = [in_range; 3];
        let pol = actor.policy(&ps, sigma, &held);
        assert!((pol.mu[0] - want_mu).abs() < 1e-5, "μ for θ {theta}");
        actor.update(
            &ps,
            &pol,
            &[u, pol.mu[1], pol.mu[2]],
            &[false],
            &[true; 3],
            adv,
            ActorUpdate::PolicyGradient,
            &held,
            alpha,
            0.0,
        );
        let after = crate::critic::dot(&actor.theta.c[0], &ps);
        assert!(
            (after - want_after).abs() < 1e-5,
            "θ {theta}, u {u}, A {adv}, in_range {in_range}: θᵀφ {after}, want {want_after}"
        );
    }
}

/// `step_with_effect`: a continuous action marked as not having taken effect is left out of
/// the actor's step (its θ row is bit-identical), the others and the critic still learn.
#[test]
fn actions_that_did_not_take_effect_do_not_move_the_actor() {
    let obs = Observation {
        binary: [true, false],
        continuous: [20.0, 70.0],
    };
    let run = |effect: [bool; 3]| {
        let mut l = randomized();
        let d = l.step(
            &obs,
            0.0,
            &Action {
                continuous: [1.0, 1.0, 0.5],
                binary: [false],
            },
        );
        let a = d.unwrap().action;
        l.step_with_effect(&obs, -3.0, &a, &effect).unwrap();
        l
    };
    let before = randomized();
    let all = run([true; 3]);
    let masked = run([false, true, true]);
    assert_eq!(masked.actor.theta.c[0], before.actor.theta.c[0]);
    assert_ne!(all.actor.theta.c[0], before.actor.theta.c[0]);
    assert_eq!(masked.actor.theta.c[1], all.actor.theta.c[1]);
    assert_eq!(masked.actor.theta.c[2], all.actor.theta.c[2]);
    assert_eq!(masked.critic.w, all.critic.w);
}
