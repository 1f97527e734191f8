//! The public API: configuration checks, features, schedules, episode handling, messages.

use learner::{
    Action, ActorCritic, Advantage, Config, ConfigError, HyperParameters, Observation, Outcome,
    PaperLearner, Range, Rejected,
};

fn config() -> Config<2, 3> {
    Config {
        state_ranges: [Range::new(0.0, 100.0), Range::new(-1.0, 1.0)],
        action_ranges: [
            Range::new(0.5, 5.0),
            Range::new(0.5, 5.0),
            Range::new(0.0, 1.0),
        ],
        hyper: HyperParameters::default(),
    }
}

#[test]
fn invalid_configurations_are_refused_with_the_field_named() {
    let h = HyperParameters::default();
    let cases: Vec<(Config<2, 3>, ConfigError)> = vec![
        (
            Config {
                state_ranges: [Range::new(0.0, 1.0), Range::new(1.0, 1.0)],
                ..config()
            },
            ConfigError::StateRange { index: 1 },
        ),
        (
            Config {
                action_ranges: [
                    Range::new(0.0, f32::NAN),
                    Range::new(0.0, 1.0),
                    Range::new(0.0, 1.0),
                ],
                ..config()
            },
            ConfigError::ActionRange { index: 0 },
        ),
        (
            Config {
                action_ranges: [
                    Range::new(0.0, 1.0),
                    Range::new(0.0, 1.0),
                    Range::new(-3e38, 3e38),
                ],
                ..config()
            },
            ConfigError::ActionRange { index: 2 },
        ),
        (
            Config {
                hyper: HyperParameters { gamma: 1.5, ..h },
                ..config()
            },
            hp("gamma"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    gamma: 1.0,
                    lambda: 1.0,
                    ..h
                },
                ..config()
            },
            hp("lambda"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    critic_alpha: -0.1,
                    ..h
                },
                ..config()
            },
            hp("critic_alpha"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    actor_alpha: f32::NAN,
                    ..h
                },
                ..config()
            },
            hp("actor_alpha"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    alpha_decay_episodes: 0.0,
                    ..h
                },
                ..config()
            },
            hp("alpha_decay_episodes"),
        ),
        (
            Config {
                hyper: HyperParameters { sigma: 0.0, ..h },
                ..config()
            },
            hp("sigma"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    sigma_decay: 1.1,
                    ..h
                },
                ..config()
            },
            hp("sigma_decay"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    sigma_min: 0.5,
                    ..h
                },
                ..config()
            },
            hp("sigma_min"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    continuous_width: 0.0,
                    ..h
                },
                ..config()
            },
            hp("continuous_width"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    binary_width: -1.0,
                    ..h
                },
                ..config()
            },
            hp("binary_width"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    cycle_step_spread: 1.5,
                    ..h
                },
                ..config()
            },
            hp("cycle_step_spread"),
        ),
        (
            Config {
                hyper: HyperParameters {
                    cycle_step_spread: f32::NAN,
                    ..h
                },
                ..config()
            },
            hp("cycle_step_spread"),
        ),
    ];
    let more: Vec<(HyperParameters<3>, ConfigError)> = vec![
        (
            HyperParameters {
                sigma: 1e-4,
                sigma_min: 1e-4,
                ..h
            },
            hp("sigma"),
        ),
        (
            HyperParameters {
                sigma_min: 1e-4,
                ..h
            },
            hp("sigma_min"),
        ),
        (
            HyperParameters {
                continuous_width: 0.05,
                ..h
            },
            hp("continuous_width"),
        ),
        (
            HyperParameters {
                binary_width: 11.0,
                ..h
            },
            hp("binary_width"),
        ),
    ];
    for (hyper, want) in more {
        assert_eq!(
            PaperLearner::new(&Config { hyper, ..config() }, 0).err(),
            Some(want)
        );
    }
    for (cfg, want) in cases {
        assert_eq!(PaperLearner::new(&cfg, 0).err(), Some(want));
    }
    assert_eq!(
        ConfigError::StateRange { index: 1 }.to_string(),
        "state_ranges[1] must be finite with min < max"
    );
    assert_eq!(
        hp("sigma").to_string(),
        "hyper-parameter `sigma` out of range"
    );
    assert_eq!(
        Rejected::NonFiniteObservation.to_string(),
        "observation holds a non-finite value"
    );
}

fn hp(name: &'static str) -> ConfigError {
    ConfigError::HyperParameter { name }
}

/// φ_s and φ_a at hand-computed points (β = 2 continuous, β = 2 binary, see rbf tests):
/// continuous factors at u = 0, ½, 1 and binary factors (0.880797, 0.119203).
#[test]
fn features_match_hand_computed_values_and_sum_to_one() {
    let l = PaperLearner::new(&config(), 0).unwrap();
    let b = [0.880_797f32, 0.119_203];
    let c0 = [0.574_097f32, 0.348_207, 0.077_696]; // u = 0
    let ch = [0.274_069f32, 0.451_863, 0.274_069]; // u = ½
    let c1 = [0.077_696f32, 0.348_207, 0.574_097]; // u = 1
    // state (false, true, 0 %, 0.0 V → u = ½)
    let ps = l.state_features(&Observation {
        binary: [false, true],
        continuous: [0.0, 0.0],
    });
    // index = ((b1·2 + b2)·3 + k1)·3 + k2 with b-index 0 = "near false"
    let table = [
        (0usize, b[0] * b[1] * c0[0] * ch[0]),
        (4, b[0] * b[1] * c0[1] * ch[1]),
        (9, b[0] * b[0] * c0[0] * ch[0]),
        (35, b[1] * b[0] * c0[2] * ch[2]),
        (22, b[1] * b[1] * c0[1] * ch[1]),
    ];
    for (j, want) in table {
        assert!(
            (ps[j] - want).abs() < 2e-3 * want + 1e-6,
            "φ_s[{j}] = {} want {want}",
            ps[j]
        );
    }
    assert!((ps.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    // action (5.0 → u = 1, 0.5 → u = 0, 0.5 → u = ½, on)
    let pa = l.action_features(&Action {
        continuous: [5.0, 0.5, 0.5],
        binary: [true],
    });
    let want = c1[2] * c0[0] * ch[1] * b[0];
    // index = ((k1·3 + k2)·3 + k3)·2 + bit-center; center 1 is "near true"
    assert!((pa[((2 * 3) * 3 + 1) * 2 + 1] - want).abs() < 2e-3 * want);
    assert!((pa.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    // sums stay 1 over a sweep, including out-of-range inputs (clamped)
    for k in 0..200 {
        let x = k as f32 * 0.7 - 20.0;
        let ps = l.state_features(&Observation {
            binary: [k % 2 == 0, k % 3 == 0],
            continuous: [x, x / 50.0],
        });
        assert!((ps.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!(ps.iter().all(|&v| (0.0..=1.0).contains(&v)));
    }
}

/// α_e = α₀ τ/(τ+e), σ_e = max(σ_min, σ₀ κ^e): values after 1, 10 and 100 episodes.
#[test]
fn schedules_follow_their_formulas() {
    let cfg = Config {
        hyper: HyperParameters {
            alpha_decay_episodes: 50.0,
            sigma: 0.2,
            sigma_decay: 0.95,
            sigma_min: 0.05,
            ..HyperParameters::default()
        },
        ..config()
    };
    let mut l = PaperLearner::new(&cfg, 0).unwrap();
    let mut e = 0;
    for (episodes, alpha, sigma) in [
        (1, 0.1 * 50.0 / 51.0, 0.19),
        (10, 0.1 * 50.0 / 60.0, 0.2 * 0.598_737),
        (100, 0.1 * 50.0 / 150.0, 0.05),
    ] {
        while e < episodes {
            l.end_episode();
            e += 1;
        }
        let (ac, aa, _) = l.learning_rates();
        assert!(
            (ac - alpha).abs() < 1e-6 && (aa - alpha).abs() < 1e-6,
            "α after {episodes}"
        );
        assert!(
            (l.sigma() - sigma).abs() < 1e-5,
            "σ after {episodes}: {}",
            l.sigma()
        );
    }
    assert_eq!(l.counters().episodes, 100);
}

/// Exploration: sampled continuous actions have the configured spread around the mean and
/// stay in range; binary actions are drawn with π(true) = ½ at the start.
#[test]
fn exploration_matches_sigma_and_ranges() {
    let mut l = PaperLearner::new(
        &Config {
            hyper: HyperParameters {
                sigma: 0.1,
                actor_alpha: 0.0,
                ..HyperParameters::default()
            },
            ..config()
        },
        9,
    )
    .unwrap();
    let obs = Observation {
        binary: [false, false],
        continuous: [50.0, 0.0],
    };
    let n = 4000;
    let (mut sum, mut sum2, mut on) = (0.0f64, 0.0f64, 0);
    let mut applied = Action {
        continuous: [1.0; 3],
        binary: [false],
    };
    for _ in 0..n {
        let d = l.step(&obs, 0.0, &applied).unwrap();
        let a = d.action.continuous[0] as f64;
        assert!((0.5..=5.0).contains(&a));
        let u = (a - 0.5) / 4.5; // normalized
        sum += u;
        sum2 += u * u;
        on += d.action.binary[0] as u32;
        applied = d.action;
    }
    let mean = sum / n as f64;
    let sd = (sum2 / n as f64 - mean * mean).sqrt();
    // θ_c = ½ (mean mid-range), σ = 0.1; 5-standard-error bands
    assert!((mean - 0.5).abs() < 0.008, "mean {mean}");
    assert!((sd - 0.1).abs() < 0.006, "sd {sd}");
    assert!((on as f64 / n as f64 - 0.5).abs() < 0.04, "π(on) {on}");
}

/// terminate learns without bootstrap and drops the pending decision; end_episode keeps it.
#[test]
fn episode_boundaries() {
    let mut l = PaperLearner::new(&config(), 3).unwrap();
    let obs = Observation {
        binary: [true, false],
        continuous: [20.0, 0.3],
    };
    let none = Action {
        continuous: [1.0; 3],
        binary: [false],
    };
    assert_eq!(l.terminate(1.0, &none), Outcome::Started);
    let d = l.step(&obs, 0.0, &none).unwrap();
    assert_eq!(d.outcome, Outcome::Started);
    // zero weights: δ = r, and the TD advantage r − V(s) = r too
    assert_eq!(
        l.terminate(2.5, &d.action),
        Outcome::Learned {
            td_error: 2.5,
            advantage: 2.5
        }
    );
    assert!(!l.has_pending());
    let d = l.step(&obs, 0.0, &none).unwrap();
    assert_eq!(d.outcome, Outcome::Started);
    l.end_episode();
    assert!(l.has_pending());
    assert!(matches!(
        l.step(&obs, 1.0, &d.action).unwrap().outcome,
        Outcome::Learned { .. }
    ));
    let c = l.counters();
    assert_eq!((c.decisions, c.updates, c.episodes), (3, 2, 3));
}

/// Q − V advantage: learns and stays finite on a small closed loop; V(s) lies between the
/// smallest and largest Q over the action grid corners.
#[test]
fn q_minus_v_advantage_runs_and_v_is_an_average_of_q() {
    let cfg = Config {
        hyper: HyperParameters {
            advantage: Advantage::QMinusV,
            ..HyperParameters::default()
        },
        ..config()
    };
    let mut l = PaperLearner::new(&cfg, 12).unwrap();
    let mut applied = Action {
        continuous: [1.0; 3],
        binary: [false],
    };
    for k in 0..3000 {
        let x = k as f32;
        let obs = Observation {
            binary: [k % 2 == 0, false],
            continuous: [(x * 3.7) % 100.0, 0.2],
        };
        let r = -(applied.continuous[2] - 0.8).powi(2);
        applied = l.step(&obs, r, &applied).unwrap().action;
    }
    let obs = Observation {
        binary: [true, false],
        continuous: [40.0, 0.2],
    };
    let v = l.state_value(&obs);
    let mut qmin = f32::INFINITY;
    let mut qmax = f32::NEG_INFINITY;
    // V is a convex combination of Q at (clamped) quadrature nodes, so it lies within the
    // range of Q over the action space, approximated by an 11-point grid per dimension.
    let grid = |lo: f32, hi: f32, i: usize| lo + (hi - lo) * i as f32 / 10.0;
    for i0 in 0..=10 {
        for i1 in 0..=10 {
            for i2 in 0..=10 {
                for b in [false, true] {
                    let a = [grid(0.5, 5.0, i0), grid(0.5, 5.0, i1), grid(0.0, 1.0, i2)];
                    let q = l.q_value(
                        &obs,
                        &Action {
                            continuous: a,
                            binary: [b],
                        },
                    );
                    qmin = qmin.min(q);
                    qmax = qmax.max(q);
                }
            }
        }
    }
    assert!(
        v.is_finite() && qmin <= v + 1e-4 && v <= qmax + 1e-4,
        "V {v} not in [{qmin}, {qmax}]"
    );
    assert!(qmax - qmin > 1e-3, "critic learned nothing");
}

/// A different grid size compiles with its own constants.
#[test]
fn other_sizes() {
    type Tiny = ActorCritic<1, 1, 1, 1, 2, 4, 4>;
    assert_eq!(Tiny::CRITIC_WEIGHTS, 16);
    assert_eq!(Tiny::ACTOR_PARAMETERS, 12);
    let cfg = Config {
        state_ranges: [Range::new(0.0, 1.0)],
        action_ranges: [Range::new(0.0, 1.0)],
        hyper: HyperParameters::default(),
    };
    let mut t = Tiny::new(&cfg, 1).unwrap();
    let obs = Observation {
        binary: [true],
        continuous: [0.5],
    };
    let d = t
        .step(
            &obs,
            0.0,
            &Action {
                continuous: [0.0],
                binary: [false],
            },
        )
        .unwrap();
    assert!(t.step(&obs, 1.0, &d.action).is_ok());
    assert!((t.state_features(&obs).iter().sum::<f32>() - 1.0).abs() < 1e-6);
}
