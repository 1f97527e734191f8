//! The control program's per-cycle measurement ([`runtime::control::PumpCycle`]) against the
//! simulator's own truth: `paper-baseline` on the nominal plant, in process, at the training
//! cycle (100 ms scans). Each full cycle of pump 1 moves 2.124 L (0.53 L/s × (4.575 − 0.567) s)
//! and of pump 2 3.178 L (0.373 L/s × (9.5 − 0.979) s), at 415 W (305 W + 1 Nm³/h of air at
//! 0.11 kWh/Nm³) and 566 W for the whole on-time. The measurement sees only the I/O image:
//! the pump's energy meter and the source mini hopper's level (with the feeder's inflow).

use ecoscan::cosim::InProcess;
use ecoscan::train::{TrainConfig, load_map, scan_config};
use plant_sim::device::{ClockMode, Device, DeviceConfig};
use plant_sim::scenario::Scenario;
use runtime::control::{PaperBaseline, PaperBaselineConfig};
use runtime::scan::Scanner;

#[test]
fn measured_cycles_match_the_simulator() {
    let config = TrainConfig::default();
    let map_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("io_map.toml");
    let map = load_map(&map_path).expect("map");
    let cfg = scan_config(&config, &map);
    let mut scenario = Scenario::nominal();
    scenario.params.step_s = config.scan.device_step_s;
    let device = Device::new(&scenario, DeviceConfig::for_clock(ClockMode::Lockstep));
    let mut transport = InProcess::new(device);
    let baseline = PaperBaseline::new(PaperBaselineConfig::default());
    let mut scanner = Scanner::new(&map, baseline, cfg).expect("scanner");

    let mut cycles: [Vec<runtime::control::PumpCycle>; 2] = [Vec::new(), Vec::new()];
    let mut last_decision = 0;
    // 20 plant minutes at 100 ms.
    for _ in 0..12_000 {
        scanner.scan(&mut transport, runtime::timing::now_ns());
        let program = scanner.program();
        if program.decisions() != last_decision {
            last_decision = program.decisions();
            if let Some(o) = program.last_outcome() {
                for (k, c) in o.pump_cycles.iter().enumerate() {
                    cycles[k].extend(c.iter().copied());
                }
            }
        }
    }
    // The run's totals (what `ecoscan run` reports) are the sums of the cycles, give or take
    // one that completed in the period still open (it is reported when that period closes).
    let totals = scanner.program().pump_cycle_totals();
    for (k, t) in totals.iter().enumerate() {
        let n = cycles[k].len() as u64;
        assert!(
            (n..=n + 1).contains(&t.cycles),
            "pump {}: {} of {n}",
            k + 1,
            t.cycles
        );
        assert_eq!((t.cut_short, t.not_good), (0, 0), "pump {}", k + 1);
        let kj: f64 = cycles[k].iter().map(|c| c.energy_kj).sum();
        let l: f64 = cycles[k].iter().map(|c| c.volume_l).sum();
        let want = 1000.0 * kj / l;
        let got = t.j_per_l().expect("litres");
        assert!(
            (got - want).abs() < 0.02 * want,
            "pump {}: {got} J/L, {want}",
            k + 1
        );
    }
    // (pump, litres of a full cycle, on-time at 100 ms scans, watts incl. air)
    let table = [(0, 2.124, 4.6, 415.0), (1, 3.178, 9.5, 566.0)];
    for (k, litres, on_s, watts) in table {
        // Skip the first 80 s, where the mini hoppers run short of a full load (the plant
        // starts part-filled and the pumps cycle back to back), and cut-short cycles.
        let full: Vec<_> = cycles[k]
            .iter()
            .filter(|c| c.at_s > 80.0 && (c.on_s - on_s).abs() < 1e-6)
            .collect();
        assert!(
            full.len() >= 20,
            "pump {} full cycles: {}",
            k + 1,
            full.len()
        );
        for c in &full {
            assert!(c.good, "pump {} cycle at {} s not good", k + 1, c.at_s);
            // Energy from the meter (0.1 J counts): exact to 0.1 %.
            let want_kj = watts * on_s / 1000.0;
            assert!(
                (c.energy_kj - want_kj).abs() < 1e-3 * want_kj,
                "pump {} energy {} kJ, want {want_kj}",
                k + 1,
                c.energy_kj
            );
            // Volume from the source's drop with the inflow correction: within 1 %.
            assert!(
                (c.volume_l - litres).abs() < 0.01 * litres,
                "pump {} cycle at {} s: {} L, want {litres}",
                k + 1,
                c.at_s,
                c.volume_l
            );
        }
    }
}
