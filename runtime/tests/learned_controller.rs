//! The `learner` controller at its interface: what it learns from, what it refuses, what it
//! allocates, and its snapshot.

use runtime::control::learned::{Learned, LearnedConfig, StateChoice};
use runtime::control::{
    Action, AppliedAction, Controller, Overrides, PeriodOutcome, ProcessInputs, Signal,
};
use runtime::episode::{Counter, MeterCounters, VolumeEstimates};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Plant inputs at step `k`: levels move, meters count up (energy 0.1 J, volume 1 mL).
fn inputs(k: u32) -> ProcessInputs {
    let c = |raw: u32, scale: f64| Counter::counts(raw, scale);
    let level = 40.0 + f64::from(k % 20);
    ProcessInputs {
        buffer_1_full: Signal::good(true),
        buffer_2_full: Signal::good(k.is_multiple_of(3)),
        mini_hopper_1_level_pct: Signal::good(level),
        mini_hopper_2_level_pct: Signal::good(100.0 - level),
        buffer_1_level_pct: Signal::good(Some(80.0)),
        buffer_2_level_pct: Signal::good(Some(50.0)),
        buffer_3_weight_kg: Signal::good(5.0),
        meters: Signal::good(MeterCounters {
            energy_belt_conveyor: Some(c(250 * k, 0.1)),
            energy_vacuum_pump_1: Some(c(1500 * k, 0.1)),
            energy_total: Some(c(2000 * k, 0.1)),
            ..MeterCounters::default()
        }),
        ..ProcessInputs::good_default()
    }
}

fn outcome(applied: Action, overridden: bool, good: bool) -> PeriodOutcome {
    PeriodOutcome {
        applied: AppliedAction {
            action: applied,
            overridden: Overrides {
                vacuum_pump_1: overridden,
                ..Overrides::default()
            },
            priming_took_effect: [true; 2],
        },
        inputs_good: good,
        period_s: 0.5,
        scans: 5,
        pump_cycles: [None; 2],
        // 50 mL delivered per period, as the control program measured it.
        volumes: VolumeEstimates {
            delivered_l: 0.05,
            ..VolumeEstimates::default()
        },
    }
}

fn drive(l: &mut Learned, steps: u32, applied: impl Fn(Action) -> (Action, bool)) {
    let mut prev: Option<PeriodOutcome> = None;
    for k in 0..steps {
        let a = l.decide(&inputs(k), f64::from(k) * 0.5, prev.as_ref());
        let (applied, over) = applied(a);
        prev = Some(outcome(applied, over, true));
    }
}

#[test]
fn a_period_with_bad_inputs_is_not_learned_from() {
    let mut l = Learned::new(LearnedConfig::default(), 1).expect("default config is valid");
    drive(&mut l, 10, |a| (a, false));
    let before = l.counters();
    let weights = l.export();
    // The period ends on a bad level reading: everything off, no update.
    let mut bad = inputs(10);
    bad.mini_hopper_1_level_pct = Signal::bad(50.0);
    let a = l.decide(&bad, 5.0, Some(&outcome(Action::OFF, false, true)));
    assert_eq!(a, Action::OFF);
    // The next period began on bad inputs (the runtime says so): no update either.
    let _ = l.decide(&inputs(11), 5.5, Some(&outcome(Action::OFF, false, false)));
    let after = l.counters();
    assert_eq!(
        after.updates, before.updates,
        "no update across bad periods"
    );
    assert_eq!(after.skipped_not_good, before.skipped_not_good + 2);
    // Good periods learn again: the first after the gap starts a new chain, then each one
    // completes a transition.
    let _ = l.decide(&inputs(12), 6.0, Some(&outcome(Action::OFF, false, true)));
    let _ = l.decide(&inputs(13), 6.5, Some(&outcome(Action::OFF, false, true)));
    assert_eq!(l.counters().updates, after.updates + 2);
    assert_ne!(l.export(), weights);
}

#[test]
fn the_applied_action_not_the_decided_one_is_learned_from() {
    // Same seed, same inputs; one is told its pump 1 cycle was refused (0 s applied).
    let mut told_decided = Learned::new(LearnedConfig::default(), 7).expect("valid");
    let mut told_refused = Learned::new(LearnedConfig::default(), 7).expect("valid");
    drive(&mut told_decided, 20, |a| (a, false));
    drive(&mut told_refused, 20, |a| {
        (
            Action {
                vacuum_pump_1_priming_s: 0.0,
                ..a
            },
            true,
        )
    });
    assert_ne!(told_decided.export(), told_refused.export());
    assert_eq!(told_refused.counters().overridden, 19);
    assert_eq!(told_decided.counters().overridden, 0);
}

#[test]
fn actions_stay_within_the_signal_ranges() {
    let mut l = Learned::new(LearnedConfig::default(), 3).expect("valid");
    let r = l.config().ranges;
    let mut prev: Option<PeriodOutcome> = None;
    for k in 0..500 {
        let a = l.decide(&inputs(k), f64::from(k) * 0.5, prev.as_ref());
        assert!((0.0..=r.vacuum_pump_1_priming_max_s + 1e-4).contains(&a.vacuum_pump_1_priming_s));
        assert!((0.0..=r.vacuum_pump_2_priming_max_s + 1e-4).contains(&a.vacuum_pump_2_priming_s));
        assert!((0.0..=r.belt_conveyor_max_rpm + 0.1).contains(&a.belt_conveyor_rpm));
        prev = Some(outcome(a, false, true));
    }
}

#[test]
fn decide_and_episode_end_do_not_allocate() {
    for state in [StateChoice::Paper, StateChoice::PaperWithDosing] {
        let mut l = Learned::new(
            LearnedConfig {
                state,
                ..LearnedConfig::default()
            },
            5,
        )
        .expect("valid");
        let record = runtime::episode::EpisodeRecord::default();
        let mut prev = outcome(Action::OFF, false, true);
        let ins: Vec<ProcessInputs> = (0..200).map(inputs).collect();
        let n = allocations(|| {
            for (k, i) in ins.iter().enumerate() {
                let a = l.decide(i, k as f64 * 0.5, Some(&prev));
                prev = outcome(a, k % 4 == 0, k % 17 != 0);
                if k % 30 == 29 {
                    l.episode_end(&record);
                }
            }
        });
        assert_eq!(n, 0, "{state:?}");
    }
}

#[test]
fn snapshot_round_trips_and_a_foreign_one_is_refused() {
    let mut a = Learned::new(LearnedConfig::default(), 11).expect("valid");
    drive(&mut a, 50, |x| (x, false));
    let snap = a.export();
    let mut b = Learned::new(LearnedConfig::default(), 99).expect("valid");
    b.restore(&snap).expect("same shape restores");
    assert_eq!(b.export(), snap);
    // Flipped byte: refused, learner unchanged.
    let mut bad = snap.clone();
    bad[200] ^= 0x10;
    let fresh = Learned::new(LearnedConfig::default(), 99).expect("valid");
    let mut c = fresh.clone();
    assert!(c.restore(&bad).is_err());
    assert_eq!(c.export(), fresh.export());
    // Another state choice: refused by length.
    let mut d = Learned::new(
        LearnedConfig {
            state: StateChoice::PaperWithDosing,
            ..LearnedConfig::default()
        },
        1,
    )
    .expect("valid");
    let err = d.restore(&snap).expect_err("other shape");
    assert!(err.to_string().contains("bytes"), "{err}");
}

/// Cycle credit at the controller's interface: a period in which a cycle latched the priming
/// time arms the learner; the measured cycle is then learned from — unless an interlock cut
/// it short, or its readings were not good (the latch is dropped either way).
#[test]
fn pump_cycles_are_credited_unless_cut_short_or_not_good() {
    use runtime::control::PumpCycle;
    // (cut short, good) -> (cycle updates, cycles cut)
    let table = [
        ((false, true), (1, 0)),
        ((true, true), (0, 1)),
        ((false, false), (0, 0)),
    ];
    for ((cut_short, good), want) in table {
        let mut l = Learned::new(LearnedConfig::default(), 4).expect("valid");
        let first = l.decide(&inputs(0), 0.0, None);
        // The period in which pump 1's cycle started with the decided priming time.
        let mut latched = outcome(first, false, true);
        latched.applied.priming_took_effect = [true, false];
        let second = l.decide(&inputs(1), 0.5, Some(&latched));
        // Its cycle ends, measured.
        let mut done = outcome(second, false, true);
        done.applied.priming_took_effect = [false, false];
        done.pump_cycles[0] = Some(PumpCycle {
            on_s: first.vacuum_pump_1_priming_s,
            energy_kj: 1.9,
            volume_l: 2.1,
            at_s: 5.1,
            good,
            cut_short,
        });
        l.decide(&inputs(2), 1.0, Some(&done));
        let c = l.counters();
        assert_eq!(
            (c.cycle_updates, c.cycles_cut),
            want,
            "cut {cut_short}, good {good}"
        );
    }
}

/// A cycle that completes in a period whose inputs were not all good drops its latch: the
/// next cycle's measurement, arriving without a new latch, is not credited to the old one.
#[test]
fn a_cycle_completed_in_a_bad_period_drops_its_latch() {
    use runtime::control::PumpCycle;
    let cycle = PumpCycle {
        on_s: 4.6,
        energy_kj: 1.9,
        volume_l: 2.1,
        at_s: 5.1,
        good: true,
        cut_short: false,
    };
    let mut l = Learned::new(LearnedConfig::default(), 4).expect("valid");
    let first = l.decide(&inputs(0), 0.0, None);
    let mut latched = outcome(first, false, true);
    latched.applied.priming_took_effect = [true, false];
    let second = l.decide(&inputs(1), 0.5, Some(&latched));
    let mut bad = outcome(second, false, false);
    bad.pump_cycles[0] = Some(cycle);
    let third = l.decide(&inputs(2), 1.0, Some(&bad));
    let mut good = outcome(third, false, true);
    good.pump_cycles[0] = Some(cycle);
    l.decide(&inputs(3), 1.5, Some(&good));
    assert_eq!(l.counters().cycle_updates, 0);
}

/// The retain files' identity is an explicit byte encoding, fixed per configuration: a table
/// of known configurations and their identities and kind tags (CRC-32 of the identity), so a
/// change of either is a deliberate one; and different configurations differ.
#[test]
fn retain_identity_is_stable_and_tells_configurations_apart() {
    let of = |state| {
        Learned::new(
            LearnedConfig {
                state,
                ..LearnedConfig::default()
            },
            0,
        )
        .expect("valid")
    };
    // "LR", identity layout 1, state code, snapshot format 3 (LE), snapshot length (u32 LE).
    let table = [
        (
            StateChoice::Paper,
            [b'L', b'R', 1, 1, 3, 0, 0xE8, 0x48, 0x00, 0x00], // 18 664 bytes
            0xBAA3_2A83u32,
        ),
        (
            StateChoice::PaperWithDosing,
            [b'L', b'R', 1, 2, 3, 0, 0x88, 0xD5, 0x00, 0x00], // 54 664 bytes
            0x45A6_ECBEu32,
        ),
    ];
    for (state, identity, kind) in table {
        let l = of(state);
        assert_eq!(l.retain_identity(), identity, "{state:?}");
        assert_eq!(
            l.retain_kind(),
            kind,
            "{state:?}: {:#010x}",
            l.retain_kind()
        );
    }
    assert_ne!(
        of(StateChoice::Paper).retain_kind(),
        of(StateChoice::PaperWithDosing).retain_kind()
    );
    // The seed, the reward and the hyper-parameters are not part of the shape.
    let mut other = LearnedConfig::default();
    other.hyper.sigma = 0.3;
    other.reward_scale = 2.0;
    let l = Learned::new(other, 9).expect("valid");
    assert_eq!(l.retain_kind(), of(StateChoice::Paper).retain_kind());
}

/// A refused restore changes nothing, the pending decision's reward mark included: the
/// learner goes on exactly like a copy that was never asked, learning from the very next
/// period.
#[test]
fn a_refused_restore_changes_nothing() {
    let mut a = Learned::new(LearnedConfig::default(), 6).expect("valid");
    let mut prev = None;
    for k in 0..20 {
        let d = a.decide(&inputs(k), f64::from(k) * 0.5, prev.as_ref());
        prev = Some(outcome(d, false, true));
    }
    let mut b = a.clone();
    let mut corrupt = a.export();
    corrupt[200] ^= 0x10;
    assert!(b.restore(&corrupt).is_err(), "bad checksum");
    assert!(b.restore(&corrupt[1..]).is_err(), "wrong length");
    let (mut pa, mut pb) = (prev, prev);
    for k in 20..40 {
        let da = a.decide(&inputs(k), f64::from(k) * 0.5, pa.as_ref());
        let db = b.decide(&inputs(k), f64::from(k) * 0.5, pb.as_ref());
        assert_eq!(da, db, "decision {k}");
        pa = Some(outcome(da, false, true));
        pb = Some(outcome(db, false, true));
    }
    assert_eq!(a.counters(), b.counters());
    assert_eq!(b.counters().skipped_not_good, 0);
    assert_eq!(a.export(), b.export());
}

#[test]
fn the_exploration_width_is_the_learners_sigma_and_decays_per_episode() {
    use runtime::control::{Rule, RuleConfig};
    use runtime::episode::EpisodeRecord;

    let config = LearnedConfig::default();
    let h = config.hyper;
    let (sigma, decay, floor) = (h.sigma, h.sigma_decay, h.sigma_min);
    let mut l: Box<dyn Controller> = Box::new(Learned::new(config, 1).expect("valid"));
    // (episodes ended) -> σ (fraction of each action's range), through the Box as the CLI
    // holds it.
    let mut want = sigma;
    for episodes in 0..=3 {
        let got = l.exploration_sigma().expect("a learner explores");
        assert!(
            (got - f64::from(want)).abs() <= 1e-6,
            "after {episodes} episodes: σ {got} vs {want}"
        );
        l.episode_end(&EpisodeRecord::default());
        want = (want * decay).max(floor);
    }
    assert_eq!(Rule::new(RuleConfig::default()).exploration_sigma(), None);
}
