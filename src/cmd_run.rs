//! `ecoscan run`: the scan loop against the Modbus TCP device named by an io_map.toml.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context as _, bail};
use clap::{Args, ValueEnum};
use runtime::control::Controller;
use runtime::control::retained::RetainedLearner;
use runtime::control::{ControlConfig, ControllerKind, default_learner};
use runtime::process::required_signals;
use runtime::scan::{
    Clock, DeviceClock, RunReport, ScanConfig, Scanner, check_clock, clock_device, device_clock,
};
use runtime::snapshot::Snapshot;
use runtime::timing::{RtConfig, WakeStrategy};
use runtime::transport::{ModbusTcp, TcpConfig};

use crate::cli_support::{DeviceAddr, set_device_addrs, stop_on_shutdown_signal, write_json};
use crate::run_events::{init_logging, run_with_events, status_line_wanted};

/// The scan's clock on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// Lockstep when the device's status word says it waits for steps, realtime otherwise
    /// (a device without a `status` signal in the map, as a real plant); when the status
    /// cannot be read, lockstep if the map has a `step` signal.
    Auto,
    /// The device steps on its own; the scan keeps wall-clock deadlines.
    Realtime,
    /// Each scan writes the device's step register, then reads: reproducible over TCP.
    Lockstep,
}

/// Arguments of `ecoscan run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The I/O map.
    #[arg(long, default_value = "io_map.toml")]
    map: PathBuf,
    /// Override a device's host and port: HOST:PORT for a map of one device, NAME=HOST:PORT
    /// for the device of that name (repeatable).
    #[arg(long)]
    device: Vec<DeviceAddr>,
    /// Controller: paper-baseline, rule or learner.
    #[arg(long, default_value = "rule")]
    controller: ControllerKind,
    /// Learner only: its retain file. Loaded at start when it exists (a corrupt or foreign
    /// file is refused and the run does not start), written every --retain-every episodes
    /// from a background thread and at shutdown, always atomically.
    #[arg(long)]
    retain: Option<PathBuf>,
    /// Learner only: episodes between retain saves.
    #[arg(long, default_value_t = 10)]
    retain_every: u32,
    /// Learner only: seed of its exploration when it starts from scratch.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scan period in plant time (ms).
    #[arg(long, default_value_t = 10.0)]
    cycle_ms: f64,
    /// The device's integration step (ms); lockstep writes cycle / step steps per scan.
    #[arg(long, default_value_t = 10.0)]
    device_step_ms: f64,
    /// Clock.
    #[arg(long, value_enum, default_value = "auto")]
    clock: ClockArg,
    /// Plant seconds per wall second (the device's --speed in realtime; pacing in lockstep).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Run length in plant seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Write the run report as JSON to this file.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Sleep to the deadline minus this many µs, then spin (0 = pure absolute sleep).
    #[arg(long, default_value_t = 0)]
    spin_us: u32,
    /// Apply the real-time settings measured best on 2-vCPU VMs (SCHED_FIFO 80, pinning to
    /// the last CPU, mlockall, 1 ns timer slack, keep-alive thread); each is reported.
    #[arg(long)]
    rt: bool,
    /// No status line (it is drawn at most once a second, only when stderr is a terminal).
    /// Events are logged either way.
    #[arg(long)]
    quiet: bool,
    /// Serve the running soft-PLC as an OPC UA server on HOST:PORT (e.g. 127.0.0.1:4840):
    /// anonymous and read-only; an address that is not loopback is served with a warning.
    /// Its endpoint URL is printed at start.
    #[arg(long, value_name = "HOST:PORT")]
    opcua: Option<SocketAddr>,
}

/// Run `ecoscan run`.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    if !(args.cycle_ms.is_finite() && args.cycle_ms > 0.0) {
        bail!("--cycle-ms {}: must be a positive number", args.cycle_ms);
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed {}: must be a positive number", args.speed);
    }
    let stepping = args.clock == ClockArg::Lockstep;
    let mut map = runtime::io_map::IoMap::load(&args.map, required_signals(stepping))
        .map_err(|errors| anyhow::anyhow!("{errors}"))?;
    set_device_addrs(&mut map, &args.device)?;
    // Bound before the device is probed and before the first scan: a port in use ends the
    // run here.
    let opcua = match args.opcua {
        Some(addr) => {
            if !addr.ip().is_loopback() {
                eprintln!(
                    "warning: --opcua {addr} is not loopback: anonymous read access for anyone who can reach it"
                );
            }
            Some(crate::opcua::bind(addr)?)
        }
        None => None,
    };
    let clock = choose_clock(&map, args.clock, args.speed)?;
    let plant = *map.plant();
    if args.retain.is_some() && args.controller != ControllerKind::Learner {
        bail!(
            "--retain: only the learner controller has weights to retain, not {}",
            args.controller
        );
    }
    if args.retain_every == 0 {
        bail!("--retain-every 0: must be at least 1 episode");
    }
    let config = ScanConfig {
        plant_cycle_s: args.cycle_ms / 1000.0,
        device_step_s: args.device_step_ms / 1000.0,
        clock,
        duration_s: args.duration,
        control: ControlConfig {
            plant,
            ..ControlConfig::default()
        },
        wake: if args.spin_us == 0 {
            WakeStrategy::AbsoluteSleep
        } else {
            WakeStrategy::AbsoluteSleepThenSpin {
                spin_us: args.spin_us,
            }
        },
        realtime: if args.rt {
            RtConfig::measured_best()
        } else {
            RtConfig::default()
        },
        ..ScanConfig::default()
    };
    // One transport per device, each with its own timeout and reconnect.
    let mut transports = map
        .devices()
        .iter()
        .map(|d| ModbusTcp::new(TcpConfig::from_device(d)))
        .collect::<Result<Vec<_>, _>>()
        .context("cannot start the Modbus TCP client")?;
    let mut transports: Vec<&mut ModbusTcp> = transports.iter_mut().collect();
    init_logging();
    let stop = Arc::new(AtomicBool::new(false));
    stop_on_shutdown_signal(Arc::clone(&stop));
    let against: Vec<String> = map
        .devices()
        .iter()
        .map(|d| match map.devices().len() {
            1 => d.socket_addr().to_string(),
            _ => format!("{} {}", d.name, d.socket_addr()),
        })
        .collect();
    eprintln!(
        "ecoscan run: {} against {} ({} clock, cycle {} ms)",
        args.controller,
        against.join(", "),
        clock.name(),
        args.cycle_ms
    );
    let snapshot = Arc::new(Snapshot::new(&map));
    let serving = match opcua {
        Some(listener) => {
            let period = std::time::Duration::from_secs_f64(args.cycle_ms / 1000.0 / args.speed);
            let name = args.controller.name();
            let serving = listener.serve(&map, name, Arc::clone(&snapshot), period)?;
            eprintln!("OPC UA server: {} (anonymous, read-only)", serving.url());
            Some(serving)
        }
        None => None,
    };
    let live = serving.as_ref().map(|_| snapshot);
    let report = match &args.retain {
        Some(file) => run_retained(&map, &args, file, &mut transports, config, &stop, live),
        None => args
            .controller
            .build(&plant, args.seed)
            .map_err(anyhow::Error::from)
            .and_then(|controller| {
                let mut scanner = Scanner::new(&map, controller, config)?;
                run_scanner(&mut scanner, &map, &mut transports, &stop, args.quiet, live)
            }),
    };
    if let Some(Err(e)) = serving.map(crate::opcua::Serving::shutdown) {
        eprintln!("warning: {e}");
    }
    let report = report?;
    for line in report.realtime.warnings() {
        eprintln!("warning: {line}");
    }
    for fault in &report.counter_faults {
        eprintln!("warning: {fault}");
    }
    print_summary(&report);
    if let Some(path) = &args.report {
        write_json(path, &report)?;
        eprintln!("report written to {}", path.display());
    }
    let problems = report.problems();
    if problems.is_empty() {
        return Ok(());
    }
    let why: Vec<String> = problems.iter().map(ToString::to_string).collect();
    bail!("the run failed: {}", why.join("; "))
}

/// Run `scanner` with its events logged, publishing into `live` when given (the OPC UA
/// server's snapshot).
fn run_scanner<C: Controller>(
    scanner: &mut Scanner<C>,
    map: &runtime::io_map::IoMap,
    transports: &mut [&mut ModbusTcp],
    stop: &AtomicBool,
    quiet: bool,
    live: Option<Arc<Snapshot>>,
) -> anyhow::Result<RunReport> {
    if let Some(snapshot) = live {
        scanner.attach_snapshot(snapshot)?;
    }
    run_with_events(scanner, map, transports, stop, status_line_wanted(quiet))
}

/// The longest the start-up read of the device's clock waits for an answer.
const CLOCK_PROBE_TIMEOUT: std::time::Duration = std::time::Duration::from_millis(500);

/// The clock of the run: the one asked for, checked against what the device's status word
/// says (read once, on a connection of its own to the device of `status`, or of `step`,
/// with several devices), or the one the device runs (`auto`).
fn choose_clock(map: &runtime::io_map::IoMap, arg: ClockArg, speed: f64) -> anyhow::Result<Clock> {
    let device = map
        .device_by_id(clock_device(map))
        .unwrap_or_else(|| map.device());
    // Once, before the first scan: no cycle to keep, so a slow first answer (a loaded host,
    // a device still starting) is waited for up to CLOCK_PROBE_TIMEOUT rather than read as
    // "no status".
    let mut config = TcpConfig::from_device(device);
    config.timeout = config.timeout.max(CLOCK_PROBE_TIMEOUT);
    let mut probe = ModbusTcp::new(config).context("cannot start the Modbus TCP client")?;
    let device = device_clock(map, &mut probe, runtime::timing::now_ns())?;
    if let DeviceClock::Unknown { error, .. } = device {
        let why = error.map_or_else(|| "no answer".to_owned(), |e| e.to_string());
        eprintln!("warning: the device's clock could not be read from its status word ({why})");
    }
    let steps = match arg {
        ClockArg::Auto => device.auto_steps(),
        ClockArg::Lockstep => true,
        ClockArg::Realtime => false,
    };
    let clock = if steps {
        Clock::Lockstep { speed }
    } else {
        Clock::Realtime { speed }
    };
    if let Err(mismatch) = check_clock(clock, device) {
        bail!(
            "--clock {}: {mismatch}: use --clock {} (or --clock auto)",
            clock.name(),
            mismatch.wanted()
        );
    }
    Ok(clock)
}

/// The learner with its retain file: loaded first, saved in the background while it runs
/// and once more when the run ends (also on Ctrl-C / SIGTERM, which end the run normally).
fn run_retained(
    map: &runtime::io_map::IoMap,
    args: &RunArgs,
    file: &Path,
    transports: &mut [&mut ModbusTcp],
    config: ScanConfig,
    stop: &AtomicBool,
    live: Option<Arc<Snapshot>>,
) -> anyhow::Result<RunReport> {
    let (retained, loaded) = RetainedLearner::open(
        default_learner(map.plant(), args.seed)?,
        file,
        args.retain_every,
    )?;
    match loaded {
        Some(n) => eprintln!("retain: {} loaded ({n} episodes learned)", file.display()),
        None => eprintln!(
            "retain: {} not found, learning from scratch (seed {})",
            file.display(),
            args.seed
        ),
    }
    let mut scanner = Scanner::new(map, retained, config)?;
    let report = run_scanner(&mut scanner, map, transports, stop, args.quiet, live)?;
    let counts = scanner.controller_mut().finish()?;
    eprintln!(
        "retain: {} written ({} episodes learned; {} background saves, {} skipped)",
        file.display(),
        counts.episodes,
        counts.background_saves,
        counts.skipped
    );
    Ok(report)
}

/// A short human summary of a run.
fn print_summary(r: &RunReport) {
    println!(
        "{}: {} cycles ({:.1} s plant time), {} episodes, overruns {}, missed {}",
        r.controller, r.cycles, r.plant_time_s, r.episodes, r.overruns, r.missed_cycles
    );
    println!(
        "  lateness us p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1}; exec us p50 {:.1} p99 {:.1} max {:.1}",
        r.lateness_us.p50,
        r.lateness_us.p99,
        r.lateness_us.p999,
        r.lateness_us.max,
        r.exec_us.p50,
        r.exec_us.p99,
        r.exec_us.max
    );
    println!(
        "  requests/scan {:.2}, comm-lost cycles {}, reconnects {}, interlock trips {}, safe state {}",
        r.requests_per_cycle,
        r.comm_lost_cycles,
        r.reconnects,
        r.interlock_trips_total,
        r.safe_state
    );
    println!(
        "  good scans {} of {}, scans with a failed request {}; failed requests {}: {}",
        r.good_scans, r.cycles, r.failed_request_scans, r.failed_requests, r.failures
    );
    if let Some(c) = r.last_connect_failure {
        println!(
            "  failed connection attempts {} (last: {c})",
            r.connect_failures
        );
    }
    if r.unconfirmed_steps > 0 || r.plant_clock_max_divergence_s > 0.0 {
        println!(
            "  steps not confirmed by the device {} (plant time counts only confirmed ones); device plant clock divergence max {:.3} s",
            r.unconfirmed_steps, r.plant_clock_max_divergence_s
        );
    }
    if r.devices.len() > 1 {
        for d in &r.devices {
            println!(
                "  device {}: good scans {} of {}, comm-lost scans {}, failed requests {}, reconnects {}, safe state {}",
                d.name,
                d.good_scans,
                r.cycles,
                d.comm_lost_scans,
                d.failed_requests,
                d.reconnects,
                d.safe_state
            );
        }
    }
    if r.uncommanded_scans.total() > 0 {
        println!(
            "  scans with an actuator not commanded (its output device lost; its watchdog must hold it safe): {}",
            nonzero(&r.uncommanded_scans)
        );
    }
    if r.discrepancy_alarms.total() > 0 {
        println!(
            "  discrepancy alarms (feedback disagreed with the command): {}",
            nonzero(&r.discrepancy_alarms)
        );
    }
    for demoted in &r.demoted_signals {
        println!("  {demoted}");
    }
    if r.events_dropped > 0 {
        println!("  events dropped (queue full): {}", r.events_dropped);
    }
    println!(
        "  energy {:.3} kJ (supply stations), {:.3} kJ (device total), {:.3} kJ (own meters); measured: delivered {:.3} L, spilled {:.3} L, shortfall {:.3} L, {} overflow events, {} overflow risks",
        r.energy_kj,
        r.energy_total_kj,
        r.energy_metered_kj,
        r.volume_l,
        r.spill_l,
        r.shortfall_l,
        r.overflow_events,
        r.overflow_risks
    );
    if let Some(d) = &r.device {
        println!(
            "  as the device reported (evaluation only): delivered {:.3} L, spilled {:.3} L, shortfall {:.3} L",
            d.volume_l, d.spill_l, d.shortfall_l
        );
    }
    println!("  metering: {}", r.metering);
    if r.split_blind_intervals != [0, 0] {
        println!(
            "  pump shares of the module meters not estimable in {} (pump 1) and {} (pump 2) scan intervals: their periods not learned from",
            r.split_blind_intervals[0], r.split_blind_intervals[1]
        );
    }
    for (k, p) in r.pump_cycles.iter().enumerate() {
        let opt = |v: Option<f64>, digits: usize| {
            v.map_or_else(|| "-".to_owned(), |x| format!("{x:.digits$}"))
        };
        println!(
            "  vacuum pump {}: {} cycles ({} cut short by interlocks, {} not measured), mean on-time {} s, {} J/L",
            k + 1,
            p.cycles,
            p.cut_short,
            p.not_good,
            opt(p.mean_on_s(), 2),
            opt(p.j_per_l(), 0)
        );
    }
}

/// The actuators with a count, e.g. `vacuum_pump_1 12, vibration_conveyor 12`.
fn nonzero(counts: &runtime::control::ActuatorCounts) -> String {
    let named: Vec<String> = runtime::control::Actuator::ALL
        .into_iter()
        .filter(|&a| counts.get(a) > 0)
        .map(|a| format!("{} {}", a.name(), counts.get(a)))
        .collect();
    named.join(", ")
}
