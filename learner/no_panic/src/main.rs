//! Calls every public operation of [`learner::PaperLearner`] with run-time inputs, so the
//! optimizer cannot fold them away, on `thumbv7em-none-eabihf` with a panic handler that
//! references an undefined symbol. The binary links only if no panic path is reachable.
#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]

use learner::{Action, Config, Credit, HyperParameters, Observation, PaperLearner, Range};

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    unsafe extern "C" {
        /// Defined nowhere: referencing it makes the link fail.
        fn __a_panic_path_exists() -> !;
    }
    // SAFETY: never executed in a successful build — the link fails if this is reachable.
    unsafe { __a_panic_path_exists() }
}

/// Entry point kept by the linker flag in `.cargo/config.toml`.
#[unsafe(no_mangle)]
pub extern "C" fn learner_no_panic_entry(
    seed: u64,
    x: f32,
    r: f32,
    snapshot: &mut [u8; 32],
) -> f32 {
    let cfg = Config {
        state_ranges: [Range::new(0.0, 100.0), Range::new(0.0, x)],
        action_ranges: [
            Range::new(0.5, 5.0),
            Range::new(0.5, 5.0),
            Range::new(0.0, x),
        ],
        hyper: HyperParameters {
            sigma: r,
            // run-time settings: cycle credit for some actions, means held in range
            credit: [0, 1, 2].map(|k| {
                if seed >> k & 1 == 1 {
                    Credit::Cycle
                } else {
                    Credit::PerDecision
                }
            }),
            mean_in_range: x > 2.0,
            ..HyperParameters::default()
        },
    };
    let Ok(mut l) = PaperLearner::new(&cfg, seed) else {
        return -1.0;
    };
    let obs = Observation {
        binary: [x > 1.0, r > 0.0],
        continuous: [x, r],
    };
    let mut applied = Action {
        continuous: [x, r, x],
        binary: [r > x],
    };
    let mut acc = 0.0;
    for k in 0..3 {
        if let Ok(d) = l.step(&obs, r, &applied) {
            applied = d.action;
            acc += d.action.continuous[0];
        }
        let effect = [x > 0.5, r > 0.5, k > 0];
        if let Ok(d) = l.step_with_effect(&obs, r, &applied, &effect) {
            applied = d.action;
        }
        // any index, including one past the actions
        if let learner::CycleOutcome::Learned { advantage } =
            l.cycle_outcome(k + seed as usize, -r, x)
        {
            acc += advantage;
        }
    }
    l.end_episode();
    l.skip();
    let _ = l.terminate(r, &applied);
    let mut buf = [0u8; PaperLearner::SNAPSHOT_LEN];
    if let Ok(n) = l.export(&mut buf) {
        acc += n as f32;
    }
    if l.restore(&buf).is_ok() {
        acc += 1.0;
    }
    // a caller-sized (too small) buffer takes the error paths
    let _ = l.export(snapshot);
    let _ = l.restore(snapshot);
    acc += l.q_value(&obs, &applied) + l.state_value(&obs) + l.log_policy(&obs, &applied);
    if let Some(g) = l.greedy_action(&obs) {
        acc += g.continuous[1];
    }
    acc + l.binary_probabilities(&obs)[0] + l.sigma() + l.counters().decisions as f32
}
