//! Export/restore: exact round trip, and every refusal leaves the learner untouched.

use learner::snapshot::{MAGIC, VERSION, crc32};
use learner::{
    Action, ActorCritic, Config, ExportError, HyperParameters, Observation, PaperLearner, Range,
    RestoreError,
};

const LEN: usize = PaperLearner::SNAPSHOT_LEN;

fn config() -> Config<2, 3> {
    Config {
        state_ranges: [Range::new(0.0, 100.0), Range::new(0.0, 100.0)],
        action_ranges: [
            Range::new(0.5, 5.0),
            Range::new(0.5, 5.0),
            Range::new(0.0, 1.0),
        ],
        hyper: HyperParameters {
            sigma_decay: 0.97,
            ..HyperParameters::default()
        },
    }
}

fn obs(k: usize) -> Observation<2, 2> {
    let x = k as f32;
    Observation {
        binary: [k.is_multiple_of(3), k.is_multiple_of(7)],
        continuous: [(x * 7.3) % 100.0, (x * 13.1 + 20.0) % 100.0],
    }
}

/// Drives a learner `n` steps from step index `from`; returns the actions.
fn drive(
    l: &mut PaperLearner,
    from: usize,
    n: usize,
    mut applied: Action<3, 1>,
) -> Vec<Action<3, 1>> {
    let mut out = Vec::new();
    for k in from..from + n {
        let r = ((k as f32) * 0.37).sin();
        let d = l.step(&obs(k), r, &applied).unwrap();
        applied = d.action;
        // an interlock that sometimes overrides the belt speed
        if k % 5 == 0 {
            applied.continuous[2] = 0.0;
        }
        if k % 40 == 39 {
            l.end_episode();
        }
        out.push(d.action);
    }
    out
}

fn trained() -> (PaperLearner, Action<3, 1>) {
    let mut l = PaperLearner::new(&config(), 21).unwrap();
    let start = Action {
        continuous: [1.0; 3],
        binary: [false],
    };
    let acts = drive(&mut l, 0, 333, start);
    (l, *acts.last().unwrap())
}

fn snapshot_of(l: &PaperLearner) -> Vec<u8> {
    let mut buf = vec![0u8; LEN];
    assert_eq!(l.export(&mut buf), Ok(LEN));
    buf
}

fn fix_crc(buf: &mut [u8]) {
    let body = buf.len() - 4;
    let c = crc32(&buf[..body]);
    buf[body..].copy_from_slice(&c.to_le_bytes());
}

/// Size: header 108 + 4·(2·1944 + 2·180 + 36+3+1+1+54+3+1+54 + 3·(8 + 2·36)) + 4 bytes.
#[test]
fn snapshot_length_is_as_documented() {
    assert_eq!(PaperLearner::CRITIC_WEIGHTS, 1944);
    assert_eq!(PaperLearner::ACTOR_PARAMETERS, 180);
    assert_eq!(LEN, 108 + 4 * (2 * 1944 + 2 * 180 + 153 + 3 * 80) + 4);
    let buf = snapshot_of(&trained().0);
    assert_eq!(&buf[..4], &MAGIC);
    assert_eq!(u16::from_le_bytes([buf[4], buf[5]]), VERSION);
}

/// Restoring into a fresh learner (other seed) makes it identical: the snapshot of the
/// restored learner is byte-identical, and both continue with bit-identical actions.
#[test]
fn round_trip_continues_bit_identically() {
    let (mut a, last) = trained();
    let buf = snapshot_of(&a);
    let mut b = PaperLearner::new(&config(), 999).unwrap();
    b.restore(&buf).unwrap();
    assert_eq!(snapshot_of(&b), buf);
    assert_eq!(a.counters(), b.counters());
    assert_eq!(a.sigma(), b.sigma());
    let ca = drive(&mut a, 333, 300, last);
    let cb = drive(&mut b, 333, 300, last);
    assert_eq!(ca, cb);
    assert_eq!(snapshot_of(&a), snapshot_of(&b));
}

/// The same with the priming times on cycle credit and mirrored sampling, restored while a
/// latch and a mirror are open: the continuation (latches, mirrored samples, cycle
/// outcomes) is bit-identical.
#[test]
fn round_trip_keeps_latches_and_mirrors() {
    use learner::Credit;
    let mut cfg = config();
    cfg.hyper.credit = [Credit::Cycle, Credit::Cycle, Credit::PerDecision];
    cfg.hyper.cycle_mirrored = true;
    cfg.hyper.cycle_score_sampled = true;
    cfg.hyper.cycle_step_spread = 0.5;
    // Latch pump 1's value every 4th decision and pump 2's every 6th; report each cycle
    // two decisions later with a reward that depends on the latched value.
    let run = |l: &mut PaperLearner, from: usize, n: usize, mut applied: Action<3, 1>| {
        let mut out = Vec::new();
        for k in from..from + n {
            let effect = [k % 4 == 1, k % 6 == 1, true];
            let d = l
                .step_with_effect(&obs(k), ((k as f32) * 0.37).sin(), &applied, &effect)
                .unwrap();
            for (i, every) in [(0usize, 4usize), (1, 6)] {
                if k % every == 3 {
                    let t = applied.continuous[i];
                    out.push(l.cycle_outcome(i, -(t - 2.5).abs(), t));
                }
            }
            applied = d.action;
            out.push(learner::CycleOutcome::Learned {
                advantage: applied.continuous[0],
            });
        }
        (out, applied)
    };
    let mut a = PaperLearner::new(&cfg, 21).unwrap();
    let start = Action {
        continuous: [1.0; 3],
        binary: [false],
    };
    let (_, last) = run(&mut a, 0, 333, start);
    let buf = snapshot_of(&a);
    let mut b = PaperLearner::new(&cfg, 999).unwrap();
    b.restore(&buf).unwrap();
    assert_eq!(snapshot_of(&b), buf);
    assert_eq!(run(&mut a, 333, 300, last), run(&mut b, 333, 300, last));
    assert_eq!(snapshot_of(&a), snapshot_of(&b));
}

/// A larger buffer is fine (only the first SNAPSHOT_LEN bytes are used); a shorter one is
/// refused on export and on restore.
#[test]
fn buffer_sizes() {
    let (l, _) = trained();
    let mut big = vec![0xAAu8; LEN + 10];
    assert_eq!(l.export(&mut big), Ok(LEN));
    assert_eq!(&big[LEN..], &[0xAA; 10]);
    let mut small = vec![0u8; LEN - 1];
    assert_eq!(
        l.export(&mut small),
        Err(ExportError::BufferTooSmall {
            needed: LEN,
            got: LEN - 1
        })
    );
    let mut m = PaperLearner::new(&config(), 1).unwrap();
    m.restore(&big).unwrap();
    assert_eq!(snapshot_of(&m), snapshot_of(&l));
}

/// Each corruption is refused with its own error, and the target learner stays exactly as
/// it was (byte-identical snapshot before and after).
#[test]
fn each_refusal_leaves_the_learner_untouched() {
    let (src, _) = trained();
    let good = snapshot_of(&src);
    let (mut target, _) = {
        let mut l = PaperLearner::new(&config(), 5).unwrap();
        let a = drive(
            &mut l,
            1000,
            50,
            Action {
                continuous: [2.0; 3],
                binary: [true],
            },
        );
        (l, a)
    };
    let before = snapshot_of(&target);

    let mut cases: Vec<(&str, Vec<u8>, RestoreError)> = Vec::new();
    cases.push((
        "short",
        good[..LEN - 1].to_vec(),
        RestoreError::TooShort {
            needed: LEN,
            got: LEN - 1,
        },
    ));
    let mut b = good.clone();
    b[0] = b'X';
    cases.push(("magic", b, RestoreError::BadMagic));
    let mut b = good.clone();
    b[4..6].copy_from_slice(&1u16.to_le_bytes());
    fix_crc(&mut b);
    cases.push(("version", b, RestoreError::UnsupportedVersion { found: 1 }));
    let mut b = good.clone();
    b[16..20].copy_from_slice(&37u32.to_le_bytes()); // FA
    fix_crc(&mut b);
    cases.push(("shape", b, RestoreError::ShapeMismatch));
    let mut b = good.clone();
    b[24] ^= 1; // feature digest
    fix_crc(&mut b);
    cases.push(("features", b, RestoreError::FeatureMismatch));
    let mut b = good.clone();
    b[500] ^= 0x10; // a critic weight, checksum not fixed
    let stored = u32::from_le_bytes(b[LEN - 4..].try_into().unwrap());
    let computed = crc32(&b[..LEN - 4]);
    cases.push((
        "checksum",
        b,
        RestoreError::BadChecksum { stored, computed },
    ));
    let mut b = good.clone();
    b[200..204].copy_from_slice(&f32::NAN.to_le_bytes()); // a critic weight
    fix_crc(&mut b);
    cases.push(("nan weight", b, RestoreError::InvalidValue { offset: 200 }));
    let mut b = good.clone();
    b[88..92].copy_from_slice(&0.0f32.to_le_bytes()); // σ
    fix_crc(&mut b);
    cases.push(("zero sigma", b, RestoreError::InvalidValue { offset: 88 }));
    let mut b = good.clone();
    b[88..92].copy_from_slice(&1e-4f32.to_le_bytes()); // σ below MIN_SIGMA
    fix_crc(&mut b);
    cases.push(("tiny sigma", b, RestoreError::InvalidValue { offset: 88 }));
    let mut b = good.clone();
    b[28] = 7; // pending flag
    fix_crc(&mut b);
    cases.push(("pending flag", b, RestoreError::InvalidValue { offset: 28 }));
    let mut b = good.clone();
    b[300..304].copy_from_slice(&2.0e9f32.to_le_bytes()); // beyond the weight limit
    fix_crc(&mut b);
    cases.push(("huge weight", b, RestoreError::InvalidValue { offset: 300 }));

    for (name, buf, want) in cases {
        assert_eq!(target.restore(&buf), Err(want), "{name}");
        assert_eq!(snapshot_of(&target), before, "{name}: learner changed");
    }
    // and the good snapshot still restores
    target.restore(&good).unwrap();
    assert_eq!(snapshot_of(&target), good);
}

/// Same shape, other ranges: refused as a feature mismatch. Another shape: refused.
#[test]
fn other_features_or_shape_are_refused() {
    let good = snapshot_of(&trained().0);
    let mut other = config();
    other.state_ranges[1] = Range::new(0.0, 50.0);
    let mut l = PaperLearner::new(&other, 1).unwrap();
    assert_eq!(l.restore(&good), Err(RestoreError::FeatureMismatch));

    // a learner with one continuous action fewer has a shorter snapshot
    type Smaller = ActorCritic<2, 2, 2, 1, 3, 36, 18>;
    let cfg = Config {
        state_ranges: config().state_ranges,
        action_ranges: [Range::new(0.5, 5.0), Range::new(0.5, 5.0)],
        hyper: HyperParameters::default(),
    };
    let mut s = Smaller::new(&cfg, 1).unwrap();
    let n = Smaller::SNAPSHOT_LEN;
    assert!(n < LEN);
    // its own prefix length but our header: the shape check catches it
    let mut b = good[..n].to_vec();
    fix_crc(&mut b);
    assert_eq!(s.restore(&b), Err(RestoreError::ShapeMismatch));
}

/// Display texts name the problem.
#[test]
fn error_messages() {
    let table: [(RestoreError, &str); 4] = [
        (RestoreError::BadMagic, "not a learner snapshot (bad magic)"),
        (
            RestoreError::TooShort { needed: 9, got: 3 },
            "snapshot too short: need 9 bytes, got 3",
        ),
        (
            RestoreError::BadChecksum {
                stored: 1,
                computed: 2,
            },
            "snapshot checksum mismatch: stored 0x00000001, computed 0x00000002",
        ),
        (
            RestoreError::InvalidValue { offset: 88 },
            "snapshot holds an invalid number at byte 88",
        ),
    ];
    for (e, want) in table {
        assert_eq!(e.to_string(), want);
    }
}
