//! The demo's comparison table and scan statistics on standard output.

use runtime::scan::RunReport;

use super::{ControllerRun, nominal_limit};

/// Print the comparison over each run's last `window` episodes (reduction against
/// `paper-baseline`), then the scan statistics of every run and of the realtime phase.
pub fn print_results(runs: &[ControllerRun], realtime: Option<&RunReport>, window: u32) {
    let base = runs
        .iter()
        .find(|r| r.report.controller == "paper-baseline")
        .map(|r| r.window.energy_j_per_l);
    println!();
    println!(
        "Controllers over TCP (lockstep), means per 15 s episode over each run's last {window} episodes:"
    );
    println!(
        "{:<15} {:>8} {:>10} {:>10} {:>8} {:>8} {:>9} {:>8} {:>12} {:>10}",
        "controller",
        "episodes",
        "energy kJ",
        "corr. kJ",
        "J/L",
        "x limit",
        "volume L",
        "spill L",
        "shortfall L",
        "reduction"
    );
    for r in runs {
        let w = &r.window;
        let reduction = match base {
            Some(b) if b > 0.0 && w.energy_j_per_l.is_finite() => {
                format!("{:+.1} %", 100.0 * (1.0 - w.energy_j_per_l / b))
            }
            _ => "-".into(),
        };
        println!(
            "{:<15} {:>8} {:>10.3} {:>10.3} {:>8.1} {:>8.4} {:>9.3} {:>8.3} {:>12.3} {:>10}",
            r.report.controller,
            r.report.episodes,
            w.energy_kj,
            w.energy_corrected_kj,
            w.energy_j_per_l,
            w.vs_limit,
            w.volume_l,
            w.spill_l,
            w.shortfall_l,
            reduction
        );
    }
    println!(
        "(energy: every actuator, rotary feeder included, electrical + instrument air as the device"
    );
    println!(
        " counts it; corr.: plus the visible stock drawn down over the window, valued at the stages'"
    );
    println!(
        " best J/L; J/L and x limit on the corrected energy, limit {:.1} J/L; reduction: J/L vs",
        nominal_limit().total_j_per_l()
    );
    let bound = runs
        .iter()
        .map(|r| r.window.unseen_stock_bound)
        .fold(0.0_f64, f64::max);
    println!(
        " paper-baseline. The vacuum pumps' containers have no sensor: the correction is exact"
    );
    println!(
        " to within ±{:.1} % of J/L; `ecoscan train` corrects with the simulator's ground truth)",
        100.0 * bound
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
    if let Some(r) = realtime {
        let l = &r.lateness_us;
        println!(
            "  {:<15} realtime: {} cycles ({:.1} s plant), overruns {}, missed {}, {:.2} requests/scan, comm-lost {}",
            r.controller,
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
