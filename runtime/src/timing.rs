//! Scan timing: absolute deadlines, wake-up strategies, overrun policy and the real-time
//! settings of the scan thread.
//!
//! A [`Ticker`] holds the scan's deadlines on CLOCK_MONOTONIC: deadline k is
//! `start + k · period`, computed, never accumulated from wake-up times, so lateness never
//! drifts (IEC 61131-3 cyclic tasks; step 1 of the scan in [`crate::scan`]). Strategies:
//!
//! - [`WakeStrategy::AbsoluteSleep`]: `clock_nanosleep(TIMER_ABSTIME)` to the deadline.
//! - [`WakeStrategy::AbsoluteSleepThenSpin`]: sleep to `deadline − spin_us`, then poll the
//!   clock until the deadline. The spin is bounded to `spin_us` per cycle, and never more
//!   than half the period: pure spinning is never used (on a VM it gets throttled by the
//!   host).
//!
//! A halted vCPU wakes slowly, which a SCHED_IDLE keep-alive thread pinned to the scan core
//! avoids ([`KeepAlive`]); no strategy bounds the lateness a hypervisor adds by stealing the
//! vCPU. The measurements behind these choices are in README, "Timing on 2 cores"
//! (`ecoscan jitter`).
//!
//! Overruns ([`OverrunPolicy`]): when a scan ends after one or more whole periods have
//! passed since its next deadline, `Skip` (default) drops the deadlines whose window has
//! closed, counts them as missed and runs at once for the latest one; `CatchUp` runs every
//! deadline, late, until the schedule is met again.
//!
//! Real-time settings ([`RtConfig`], applied by [`apply_realtime`]): SCHED_FIFO priority,
//! CPU pinning, mlockall, 1 ns timer slack, keep-alive. Each is applied only when asked for;
//! each result is reported ([`RtReport`]), with a warning text when the OS refused it.
//!
//! The Ticker's `wait` neither allocates nor panics.

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::sync::Arc;
use std::thread::JoinHandle;

use serde::{Deserialize, Serialize};

use crate::os;

/// How the scan thread waits for its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WakeStrategy {
    /// clock_nanosleep with TIMER_ABSTIME on CLOCK_MONOTONIC.
    #[default]
    AbsoluteSleep,
    /// Absolute sleep to `deadline − spin_us`, then poll the clock to the deadline.
    AbsoluteSleepThenSpin {
        /// Spin window before the deadline (µs).
        spin_us: u32,
    },
}

/// What happens to deadlines that passed while a scan overran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverrunPolicy {
    /// Drop deadlines whose window has closed, count them as missed, and resume the schedule.
    #[default]
    Skip,
    /// Run every deadline, late, until caught up.
    CatchUp,
}

/// One wake-up of the [`Ticker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tick {
    /// The deadline this scan belongs to (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When the thread woke (CLOCK_MONOTONIC ns).
    pub woke_ns: u64,
    /// `woke_ns − deadline_ns` (0 if woken before, which absolute sleep never does).
    pub lateness_ns: u64,
    /// Deadlines skipped before this one (Skip policy).
    pub missed: u64,
    /// The previous scan finished after this deadline.
    pub overrun: bool,
}

/// Absolute-deadline cycle timer.
#[derive(Debug, Clone)]
pub struct Ticker {
    period_ns: u64,
    next_ns: u64,
    strategy: WakeStrategy,
    policy: OverrunPolicy,
    first: bool,
}

impl Ticker {
    /// A ticker whose first deadline is one period from now.
    pub fn new(period: Duration, strategy: WakeStrategy, policy: OverrunPolicy) -> Self {
        let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX).max(1);
        Ticker::starting_at(
            os::monotonic_ns().saturating_add(period_ns),
            period,
            strategy,
            policy,
        )
    }

    /// A ticker whose first deadline is `first_deadline_ns` (CLOCK_MONOTONIC).
    pub fn starting_at(
        first_deadline_ns: u64,
        period: Duration,
        strategy: WakeStrategy,
        policy: OverrunPolicy,
    ) -> Self {
        Ticker {
            period_ns: u64::try_from(period.as_nanos()).unwrap_or(u64::MAX).max(1),
            next_ns: first_deadline_ns,
            strategy,
            policy,
            first: true,
        }
    }

    /// The period (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The next deadline (CLOCK_MONOTONIC ns).
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }

    /// Wait for the next deadline according to the strategy and the overrun policy.
    pub fn wait(&mut self) -> Tick {
        let now = os::monotonic_ns();
        let overrun = !self.first && now > self.next_ns;
        self.first = false;
        let (deadline, missed) = schedule(now, self.next_ns, self.period_ns, self.policy);
        if now < deadline {
            match self.strategy {
                WakeStrategy::AbsoluteSleep => os::sleep_until_ns(deadline),
                WakeStrategy::AbsoluteSleepThenSpin { spin_us } => {
                    // At most half the period: never pure spinning, whatever was asked.
                    let spin_ns = (u64::from(spin_us) * 1000).min(self.period_ns / 2);
                    let wake = deadline.saturating_sub(spin_ns);
                    if now < wake {
                        os::sleep_until_ns(wake);
                    }
                    // Bounded spin (≤ spin_us): plain clock polls, no PAUSE instruction, which
                    // a hypervisor may treat as a reason to deschedule the vCPU.
                    while os::monotonic_ns() < deadline {}
                }
            }
        }
        let woke = os::monotonic_ns();
        self.next_ns = deadline.saturating_add(self.period_ns);
        Tick {
            deadline_ns: deadline,
            woke_ns: woke,
            lateness_ns: woke.saturating_sub(deadline),
            missed,
            overrun,
        }
    }
}

/// The deadline to run for, and the deadlines skipped, when the loop arrives at `now_ns`
/// for its next deadline `deadline_ns` (the overrun policy's arithmetic, see the module
/// header). Under `Skip`, deadlines whose whole period has passed are skipped: the result is
/// the latest deadline not after `now_ns`, or `deadline_ns` itself if it is still ahead.
pub fn schedule(
    now_ns: u64,
    deadline_ns: u64,
    period_ns: u64,
    policy: OverrunPolicy,
) -> (u64, u64) {
    let period_ns = period_ns.max(1);
    if policy == OverrunPolicy::Skip && now_ns >= deadline_ns.saturating_add(period_ns) {
        let missed = (now_ns - deadline_ns) / period_ns;
        (
            deadline_ns.saturating_add(missed.saturating_mul(period_ns)),
            missed,
        )
    } else {
        (deadline_ns, 0)
    }
}

/// Real-time settings of the scan thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtConfig {
    /// SCHED_FIFO priority (1..=99) for the scan thread; None = ordinary scheduling.
    pub fifo_priority: Option<u8>,
    /// Pin the scan thread (and the keep-alive) to this CPU.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub lock_memory: bool,
    /// Timer slack of the scan thread (ns), e.g. 1.
    pub timer_slack_ns: Option<u64>,
    /// Run a SCHED_IDLE keep-alive thread on the scan CPU (needs `cpu`).
    pub keep_alive: bool,
}

impl RtConfig {
    /// The settings measured best on this kind of machine: FIFO 80, pinned to the last CPU,
    /// memory locked, 1 ns slack, keep-alive on.
    pub fn measured_best() -> Self {
        RtConfig {
            fifo_priority: Some(80),
            cpu: Some(os::online_cpus().saturating_sub(1)),
            lock_memory: true,
            timer_slack_ns: Some(1),
            keep_alive: true,
        }
    }
}

/// Outcome of one real-time setting.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Setting {
    /// Not asked for.
    #[default]
    NotRequested,
    /// Applied as asked.
    Applied,
    /// Refused by the OS: the warning says what, why and what it costs.
    Failed {
        /// Human-readable warning.
        warning: String,
    },
}

impl Setting {
    fn from(result: Result<(), nix::errno::Errno>, what: &str, cost: &str) -> Setting {
        match result {
            Ok(()) => Setting::Applied,
            Err(e) => Setting::Failed {
                warning: format!("{what} not applied: {e}; {cost}"),
            },
        }
    }

    /// The warning, if it failed.
    pub fn warning(&self) -> Option<&str> {
        match self {
            Setting::Failed { warning } => Some(warning),
            _ => None,
        }
    }
}

/// What [`apply_realtime`] managed to apply.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct RtReport {
    /// SCHED_FIFO priority.
    pub fifo_priority: Setting,
    /// CPU pinning.
    pub cpu: Setting,
    /// mlockall.
    pub lock_memory: Setting,
    /// Timer slack.
    pub timer_slack: Setting,
    /// Keep-alive thread.
    pub keep_alive: Setting,
}

impl RtReport {
    /// The warnings of every setting that was refused.
    pub fn warnings(&self) -> impl Iterator<Item = &str> {
        [
            &self.fifo_priority,
            &self.cpu,
            &self.lock_memory,
            &self.timer_slack,
            &self.keep_alive,
        ]
        .into_iter()
        .filter_map(Setting::warning)
    }
}

/// A SCHED_IDLE thread that keeps the scan CPU from halting between scans; stopped and
/// joined on drop.
#[derive(Debug)]
pub struct KeepAlive {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl KeepAlive {
    /// Start a keep-alive pinned to `cpu`.
    pub fn start(cpu: usize) -> Result<KeepAlive, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("ecoscan-keepalive".into())
            .spawn(move || {
                let setup = os::pin_current_thread(cpu)
                    .map_err(|e| format!("pinning to CPU {cpu}: {e}"))
                    .and_then(|()| os::set_idle_policy().map_err(|e| format!("SCHED_IDLE: {e}")));
                let ok = setup.is_ok();
                let _ = tx.send(setup);
                if !ok {
                    return;
                }
                // Busy loop at the lowest priority: runs only when the CPU would otherwise
                // halt. A plain load, no PAUSE (see Ticker::wait).
                while !flag.load(Ordering::Relaxed) {}
            })
            .map_err(|e| format!("spawning the keep-alive thread: {e}"))?;
        let mut ka = KeepAlive {
            stop,
            thread: Some(thread),
        };
        match rx.recv() {
            Ok(Ok(())) => Ok(ka),
            Ok(Err(e)) => {
                ka.stop_now();
                Err(e)
            }
            Err(_) => {
                ka.stop_now();
                Err("the keep-alive thread ended during setup".into())
            }
        }
    }

    fn stop_now(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for KeepAlive {
    fn drop(&mut self) {
        self.stop_now();
    }
}

/// Apply `config` to the calling thread (call it from the scan thread before the loop).
///
/// Returns what was applied and, when asked for and possible, the keep-alive thread (keep it
/// alive for the duration of the loop). Never fails: refusals are reported.
pub fn apply_realtime(config: &RtConfig) -> (RtReport, Option<KeepAlive>) {
    let mut report = RtReport::default();
    if config.lock_memory {
        report.lock_memory = Setting::from(
            os::lock_memory(),
            "mlockall",
            "pages may fault inside the scan (raise RLIMIT_MEMLOCK or run with CAP_IPC_LOCK)",
        );
    }
    if let Some(cpu) = config.cpu {
        report.cpu = Setting::from(
            os::pin_current_thread(cpu),
            &format!("pinning the scan thread to CPU {cpu}"),
            "the scan may migrate between CPUs",
        );
    }
    if let Some(slack) = config.timer_slack_ns {
        report.timer_slack = Setting::from(
            os::set_timer_slack_ns(slack),
            &format!("timer slack {slack} ns"),
            "wake-ups may be late by the default slack (50 µs)",
        );
    }
    if let Some(prio) = config.fifo_priority {
        report.fifo_priority = Setting::from(
            os::set_fifo_priority(prio),
            &format!("SCHED_FIFO priority {prio}"),
            "the scan runs under ordinary scheduling and other load delays it \
             (needs CAP_SYS_NICE or an RLIMIT_RTPRIO limit)",
        );
    }
    let mut keep_alive = None;
    if config.keep_alive {
        report.keep_alive = match config.cpu {
            None => Setting::Failed {
                warning: "keep-alive not started: it needs a scan CPU (`cpu`) to sit on".into(),
            },
            Some(cpu) => match KeepAlive::start(cpu) {
                Ok(ka) => {
                    keep_alive = Some(ka);
                    Setting::Applied
                }
                Err(e) => Setting::Failed {
                    warning: format!(
                        "keep-alive not started: {e}; a halted vCPU may add ≈30 µs per wake-up"
                    ),
                },
            },
        };
    }
    (report, keep_alive)
}

/// Nanoseconds of a [`Duration`], saturating.
pub fn duration_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// CLOCK_MONOTONIC now (ns): the clock every scan timestamp is taken on.
#[inline]
pub fn now_ns() -> u64 {
    os::monotonic_ns()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrun_policy_arithmetic() {
        const P: u64 = 1_000_000; // 1 ms
        // (now, deadline, policy) -> (deadline to run, missed)
        let cases = [
            (500_000, 1_000_000, OverrunPolicy::Skip, (1_000_000, 0)), // early: sleep to it
            (1_000_000, 1_000_000, OverrunPolicy::Skip, (1_000_000, 0)), // on time
            (1_999_999, 1_000_000, OverrunPolicy::Skip, (1_000_000, 0)), // late, same window
            (2_000_000, 1_000_000, OverrunPolicy::Skip, (2_000_000, 1)), // one window closed
            (5_300_000, 1_000_000, OverrunPolicy::Skip, (5_000_000, 4)),
            (5_300_000, 1_000_000, OverrunPolicy::CatchUp, (1_000_000, 0)),
            (
                u64::MAX,
                1_000_000,
                OverrunPolicy::Skip,
                (
                    u64::MAX - (u64::MAX - 1_000_000) % P,
                    (u64::MAX - 1_000_000) / P,
                ),
            ),
        ];
        for (now, deadline, policy, want) in cases {
            assert_eq!(
                schedule(now, deadline, P, policy),
                want,
                "now {now} {policy:?}"
            );
        }
    }

    #[test]
    fn refused_settings_are_reported_with_a_warning() {
        // A CPU that does not exist and an invalid priority: refused, nothing changes.
        let config = RtConfig {
            fifo_priority: Some(0),
            cpu: Some(100_000),
            lock_memory: false,
            timer_slack_ns: None,
            keep_alive: true,
        };
        let (report, keep_alive) = apply_realtime(&config);
        assert!(keep_alive.is_none());
        assert_eq!(report.lock_memory, Setting::NotRequested);
        assert_eq!(report.timer_slack, Setting::NotRequested);
        let warnings: Vec<&str> = report.warnings().collect();
        assert_eq!(warnings.len(), 3, "{warnings:?}");
        assert!(
            warnings[0].starts_with("SCHED_FIFO priority 0 not applied: EINVAL"),
            "{}",
            warnings[0]
        );
        assert!(
            warnings[1].starts_with("pinning the scan thread to CPU 100000 not applied"),
            "{}",
            warnings[1]
        );
        assert!(
            warnings[2].starts_with("keep-alive not started: pinning to CPU 100000"),
            "{}",
            warnings[2]
        );
        let (report, _) = apply_realtime(&RtConfig {
            keep_alive: true,
            ..RtConfig::default()
        });
        assert_eq!(
            report.keep_alive.warning(),
            Some("keep-alive not started: it needs a scan CPU (`cpu`) to sit on")
        );
    }
}
