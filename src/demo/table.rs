//! The demo's tables and scan statistics on standard output: one table per plant (nominal,
//! then drifted), each with its header (episodes, cycle, clock) and one line under it that
//! says what the limit is, how much any controller could save against the fixed programs
//! and how much the learner took; then the interlock trips and the scan statistics.

use ecoscan::eval::WindowMeans;
use ecoscan::train::ScenarioSummary;
use runtime::control::{InterlockId, InterlockTrips};
use runtime::scan::RunReport;

use super::{ControllerRun, Reference, drift_limit, nominal_limit};

/// The lockstep phases' clock and cycle, for each table's header.
fn clock_line(cycle_s: f64, device_step_s: f64) -> String {
    format!(
        "lockstep over Modbus TCP: scan every {:.0} ms of plant time ({:.0} simulator steps of \
         {:.0} ms), virtual clock (as fast as the two processes exchange)",
        cycle_s * 1000.0,
        (cycle_s / device_step_s).round(),
        device_step_s * 1000.0
    )
}

/// `x` against `base` as a saving in %.
fn saving_pct(x: f64, base: f64) -> f64 {
    100.0 * (1.0 - x / base)
}

/// One phase's table.
fn print_phase(
    title: &str,
    runs: &[ControllerRun],
    window_of: impl Fn(&ControllerRun) -> &WindowMeans,
    episodes_of: impl Fn(&ControllerRun) -> String,
    limit_j_per_l: f64,
    reference: &ScenarioSummary,
    clock: &str,
) {
    println!();
    println!(
        "{title}: {}",
        runs.iter()
            .map(|r| format!("{} episodes {}", r.report.controller, episodes_of(r)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("  {clock}; means per 15 s episode");
    let base = runs
        .iter()
        .find(|r| r.report.controller == "paper-baseline")
        .map(|r| window_of(r).energy_j_per_l);
    println!(
        "  {:<15} {:>8} {:>16} {:>11} {:>12} {:>18}",
        "controller", "J/L", "x limit", "spill L", "shortfall L", "vs paper-baseline"
    );
    let mut below = false;
    for r in runs {
        let w = window_of(r);
        let mark = if w.vs_limit < 1.0 {
            below = true;
            "*"
        } else {
            " "
        };
        let vs = match base {
            Some(b) if b > 0.0 && w.energy_j_per_l.is_finite() => {
                format!("{:+.1} %", saving_pct(w.energy_j_per_l, b))
            }
            _ => "-".into(),
        };
        println!(
            "  {:<15} {:>8.1} {:>8.3}{mark} ±{:<6.3} {:>10.3} {:>12.3} {:>18}",
            r.report.controller,
            w.energy_j_per_l,
            w.vs_limit,
            w.vs_limit * w.unseen_stock_bound,
            w.spill_l,
            w.shortfall_l,
            vs
        );
    }
    let pb = reference.paper_baseline.energy_j_per_l.mean;
    let rule = reference.rule.energy_j_per_l.mean;
    let learned = reference.learned.energy_j_per_l.mean;
    println!(
        "  The limit, {limit_j_per_l:.1} J/L, is every stage at its best specific energy (eq. 34): no \
         controller can do better. Against the fixed programs any controller could save at most \
         {:.1} % (paper-baseline) / {:.1} % (rule); the learner saved {:+.1} % / {:+.1} % \
         (in-process, exact stock: paper-baseline {:.3}, rule {:.3}, learner {:.3} x limit).",
        saving_pct(limit_j_per_l, pb),
        saving_pct(limit_j_per_l, rule),
        saving_pct(learned, pb),
        saving_pct(learned, rule),
        reference.paper_baseline_vs_limit,
        reference.rule_vs_limit,
        reference.energy_vs_limit,
    );
    if saving_pct(limit_j_per_l, pb.min(rule)) < 1.0 {
        println!(
            "  The fixed programs are at the limit on this plant: there is nothing left to learn, \
             and the learner's search costs it."
        );
    }
    if below {
        println!(
            "  * below 1 within its ± bound: over TCP the vacuum pumps' containers, which have no \
             level sensor, hold stock the correction cannot see (full at one end of the window, \
             empty at the other)."
        );
    }
}

/// The interlocks that tripped in a run, by name, most first.
fn trips_by_name(t: &InterlockTrips) -> String {
    let mut named: Vec<(u64, &str)> = InterlockId::ALL
        .iter()
        .map(|&id| (t.get(id), id.name()))
        .filter(|(n, _)| *n > 0)
        .collect();
    named.sort_by_key(|&(n, _)| std::cmp::Reverse(n));
    if named.is_empty() {
        return "none".into();
    }
    named
        .iter()
        .map(|(n, name)| format!("{name} {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Print both phases' tables, the interlock trips, then the scan statistics of every run and
/// of the realtime phase.
pub fn print_results(
    runs: &[ControllerRun],
    reference: &Reference,
    realtime: Option<(&RunReport, f64)>,
    window: u32,
) {
    let clock = clock_line(
        ecoscan::train::TrainScan::default().cycle_s,
        plant_sim::params::Params::default().step_s,
    );
    println!();
    println!(
        "J/L: the device's energy (every actuator, electrical + instrument air) per litre \
         delivered, plus the stock its level sensors show drawn down over the window; x limit: \
         J/L over the plant's energy limit, ± the stock no sensor shows; spill and shortfall per \
         episode. Means over the last {window} episodes of each phase."
    );
    print_phase(
        "Nominal plant",
        runs,
        |r| &r.nominal,
        |r| format!("1-{}", r.change_after_episodes),
        nominal_limit().total_j_per_l(),
        &reference.nominal,
        &clock,
    );
    print_phase(
        "Drifted plant (pump 1 conveys 30 % faster, pump 2 30 % slower, demand +20 %; \
         paper-baseline and rule keep their tuning, the learner keeps learning)",
        runs,
        |r| &r.drift,
        |r| {
            format!(
                "{}-{}",
                r.change_after_episodes + 1,
                r.report.episode_records.len()
            )
        },
        drift_limit().total_j_per_l(),
        &reference.drift,
        &clock,
    );
    println!();
    println!(
        "Interlock trips (an interlock overriding a command so nothing overflows; for \
         paper-baseline they are how it runs: its conveyors and pumps are always on and the \
         interlocks stop them at full levels; for the learner they stop what its search would \
         overfill): {}",
        runs.iter()
            .map(|r| format!(
                "{}: {}",
                r.report.controller,
                trips_by_name(&r.report.interlock_trips)
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    println!();
    println!("Scan statistics:");
    for r in runs {
        println!(
            "  {:<15} lockstep: {} cycles, {:.2} requests/scan, scan (step+read+logic+write) us p50 {:.1} p99 {:.1} max {:.1}, comm-lost {}, interlock trips {}, wall {:.1} s",
            r.report.controller,
            r.report.cycles,
            r.report.requests_per_cycle,
            r.report.exec_us.p50,
            r.report.exec_us.p99,
            r.report.exec_us.max,
            r.report.comm_lost_cycles,
            r.report.interlock_trips_total,
            r.wall_s
        );
    }
    if let Some((r, speed)) = realtime {
        let l = &r.lateness_us;
        println!(
            "  {:<15} realtime (nominal plant, fresh learner; scan every {:.0} ms of plant time at \
             x{} speed, wall clock): {} cycles ({:.1} s plant), overruns {}, missed {}, {:.2} \
             requests/scan, comm-lost {}",
            r.controller,
            r.cycle_ms,
            speed,
            r.cycles,
            r.plant_time_s,
            r.overruns,
            r.missed_cycles,
            r.requests_per_cycle,
            r.comm_lost_cycles
        );
        println!(
            "  {:<15} lateness us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}; exec us p50 {:.1} p99 {:.1} max {:.1}",
            "", l.p50, l.p99, l.p999, l.max, r.exec_us.p50, r.exec_us.p99, r.exec_us.max
        );
        println!(
            "  {:<15} spilled {:.3} L, shortfall {:.3} L, interlock trips {}",
            "", r.spill_l, r.shortfall_l, r.interlock_trips_total
        );
        for w in r.realtime.warnings() {
            println!("  warning: {w}");
        }
    }
}
