//! `ecoscan jitter`: the bare wake-up lateness of the scan's timing strategy on this machine.
//!
//! The loop is the scan loop without the scan: a [`Ticker`] with the chosen
//! [`WakeStrategy`] and the skip overrun policy, the real-time settings of `--rt`
//! ([`RtConfig::measured_best`], applied to the measuring thread exactly as the scan loop
//! applies them), and the same [`Histogram`] (log-linear, ≤ 1.6 % bucket error, exact
//! maximum) the scan loop records its lateness in. Its summary line has the scan loop's
//! format, so `ecoscan jitter` and `ecoscan run` / the demo compare line for line: the
//! difference is what the scan's I/O adds to the wake-up.
//!
//! `--load` starts one busy thread pinned to CPU 0 (the "other core" when `--rt` pins the
//! measurement to the last CPU) that streams over a 8 MiB buffer, so it loads the shared
//! cache and memory bus as well as the core. Without `--rt` the measuring thread is not
//! pinned and may share CPU 0 with the load; that is the point of comparing the two.
//!
//! Lateness is `woke − deadline` on CLOCK_MONOTONIC (POSIX clock_nanosleep TIMER_ABSTIME,
//! see `runtime::timing`); cycles whose deadline passed entirely count as missed.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context as _, bail};
use clap::Args;
use runtime::stats::{Histogram, Percentiles};
use runtime::timing::{self, OverrunPolicy, RtConfig, RtReport, Ticker, WakeStrategy};
use serde::Serialize;

use crate::cli_support::Machine;

/// Arguments of `ecoscan jitter`.
#[derive(Debug, Args)]
pub struct JitterArgs {
    /// Cycle period (µs of wall time).
    #[arg(long, default_value_t = 1000)]
    cycle_us: u32,
    /// Measurement length (s of wall time).
    #[arg(long, default_value_t = 30.0)]
    duration: f64,
    /// Run a busy load thread pinned to CPU 0 during the measurement.
    #[arg(long)]
    load: bool,
    /// Sleep to the deadline minus this many µs, then spin (0 = pure absolute sleep).
    #[arg(long, default_value_t = 0)]
    spin_us: u32,
    /// Apply the scan loop's real-time settings (SCHED_FIFO 80, pinning to the last CPU,
    /// mlockall, 1 ns timer slack, keep-alive thread); each refusal is reported.
    #[arg(long)]
    rt: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// What `ecoscan jitter --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct JitterReport {
    /// `absolute-sleep` or `absolute-sleep-then-spin`.
    pub strategy: &'static str,
    /// Spin window (µs; 0 for absolute sleep).
    pub spin_us: u32,
    /// Cycle period (µs).
    pub cycle_us: u32,
    /// Measurement length asked for (s).
    pub duration_s: f64,
    /// A load thread ran on CPU 0.
    pub load: bool,
    /// Real-time settings were asked for.
    pub rt: bool,
    /// What the real-time settings achieved.
    pub rt_report: RtReport,
    /// Wake-ups measured.
    pub cycles: u64,
    /// Wake-ups that came after the following deadline had already passed.
    pub overruns: u64,
    /// Deadlines skipped entirely.
    pub missed_cycles: u64,
    /// Wake-up lateness (µs), the scan loop's histogram.
    pub lateness_us: Percentiles,
    /// The machine.
    pub machine: Machine,
}

/// Run `ecoscan jitter`.
pub fn run(args: JitterArgs) -> anyhow::Result<()> {
    if args.cycle_us == 0 {
        bail!("--cycle-us must be at least 1");
    }
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 86_400.0) {
        bail!(
            "--duration {}: must be in (0, 86400] seconds",
            args.duration
        );
    }
    if args.spin_us >= args.cycle_us {
        bail!(
            "--spin-us {} must be shorter than the cycle (--cycle-us {})",
            args.spin_us,
            args.cycle_us
        );
    }
    let report = measure(&args)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).context("cannot encode the report")?
        );
    } else {
        for w in report.rt_report.warnings() {
            eprintln!("warning: {w}");
        }
        print_text(&report);
    }
    Ok(())
}

fn print_text(r: &JitterReport) {
    println!(
        "jitter: {} (spin {} us), cycle {} us, {} s, load {}, rt {}",
        r.strategy,
        r.spin_us,
        r.cycle_us,
        r.duration_s,
        if r.load { "on (CPU 0)" } else { "off" },
        if r.rt { "on" } else { "off" }
    );
    println!("  machine: {}", r.machine.line());
    println!(
        "  {} cycles, overruns {}, missed {}",
        r.cycles, r.overruns, r.missed_cycles
    );
    let l = &r.lateness_us;
    println!(
        "  lateness us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} (mean {:.1})",
        l.p50, l.p99, l.p999, l.max, l.mean
    );
}

/// A busy thread pinned to CPU 0 streaming over a buffer; stopped and joined on drop.
struct Load {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Load {
    fn start() -> anyhow::Result<Load> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("ecoscan-load".into())
            .spawn(move || {
                if let Err(e) = runtime::os::pin_current_thread(0) {
                    eprintln!("warning: load thread not pinned to CPU 0: {e}");
                }
                let mut buf = vec![0u64; 1 << 20]; // 8 MiB: larger than the last-level cache
                let mut x = 0x9e37_79b9_7f4a_7c15u64;
                while !flag.load(Ordering::Relaxed) {
                    for v in buf.iter_mut() {
                        x ^= x << 13;
                        x ^= x >> 7;
                        x ^= x << 17;
                        *v = v.wrapping_add(x);
                    }
                }
                std::hint::black_box(&buf);
            })
            .context("cannot spawn the load thread")?;
        Ok(Load {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Measure on a dedicated thread (so `--rt` changes only that thread, as in the scan loop).
fn measure(args: &JitterArgs) -> anyhow::Result<JitterReport> {
    let wake = if args.spin_us == 0 {
        WakeStrategy::AbsoluteSleep
    } else {
        WakeStrategy::AbsoluteSleepThenSpin {
            spin_us: args.spin_us,
        }
    };
    let rt_config = if args.rt {
        RtConfig::measured_best()
    } else {
        RtConfig::default()
    };
    let period = Duration::from_micros(u64::from(args.cycle_us));
    let total = ((args.duration * 1e6) / f64::from(args.cycle_us))
        .round()
        .max(1.0) as u64;
    let _load = if args.load {
        Some(Load::start()?)
    } else {
        None
    };
    let handle = std::thread::Builder::new()
        .name("ecoscan-jitter".into())
        .spawn(move || {
            let (rt_report, _keep_alive) = timing::apply_realtime(&rt_config);
            let mut lateness = Histogram::new();
            let (mut overruns, mut missed) = (0u64, 0u64);
            let mut ticker = Ticker::new(period, wake, OverrunPolicy::Skip);
            // Deadlines, not wake-ups, are counted: a run of `total` periods ends on time
            // even when deadlines are skipped.
            let mut deadlines = 0u64;
            while deadlines < total {
                let tick = ticker.wait();
                lateness.record(tick.lateness_ns);
                overruns += u64::from(tick.overrun);
                // Deadlines skipped past the end of the run are not part of it.
                let skipped = tick.missed.min(total - deadlines - 1);
                missed += skipped;
                deadlines += 1 + skipped;
            }
            (rt_report, lateness, overruns, missed)
        })
        .context("cannot spawn the measuring thread")?;
    let (rt_report, lateness, overruns, missed) = handle
        .join()
        .map_err(|_| anyhow::anyhow!("the measuring thread panicked"))?;
    Ok(JitterReport {
        strategy: match wake {
            WakeStrategy::AbsoluteSleep => "absolute-sleep",
            WakeStrategy::AbsoluteSleepThenSpin { .. } => "absolute-sleep-then-spin",
        },
        spin_us: args.spin_us,
        cycle_us: args.cycle_us,
        duration_s: args.duration,
        load: args.load,
        rt: args.rt,
        rt_report,
        cycles: lateness.count(),
        overruns,
        missed_cycles: missed,
        lateness_us: lateness.summary_us(),
        machine: Machine::this(),
    })
}
