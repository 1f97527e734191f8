//! The main job (`ecoscan` without arguments, or `ecoscan demo`): the plant simulator as a
//! separate process, the real scan loop against it over Modbus TCP, every controller, then
//! a short realtime phase.
//!
//! Phases:
//! 1. **lockstep over TCP**, one fresh simulator process per controller (same seed, same
//!    initial plant): `paper-baseline`, `rule` and `learner`
//!    ([`runtime::control::ControllerKind::ALL`]), which learns on-line inside the scan. The
//!    scan runs on [`Clock::Virtual`]: each scan writes the device's step register and then
//!    reads, as fast as the two processes can exchange, reproducible from the seed. This is
//!    [`Scanner::run`]'s virtual-clock loop, driven here one scan at a time so the progress
//!    bar can show each finished episode.
//! 2. **realtime**: a simulator stepping on its own clock at `--speed` (default 10 plant
//!    seconds per wall second), the scan on [`Clock::Realtime`] with the runtime's measured
//!    real-time settings ([`RtConfig::measured_best`]: SCHED_FIFO 80 on the last CPU), the
//!    simulator pinned to CPU 0 at SCHED_FIFO 70 (it stands in for a device on its own
//!    hardware); its lateness figures are those of a live loop. Its controller is a fresh
//!    learner, learning from scratch: the phase is there for the loop's timing with the
//!    learner's computation inside the scan, not for its energy figures.
//!
//! The lockstep phase scans at the training cycle of `ecoscan train` (100 ms of plant time,
//! ten 10 ms simulator steps per scan), so its learner is the one the README's Results
//! measure. The comparison table is over the last `--window` episodes of each controller (the
//! learner's after learning, the baselines' after their start-up), on the basis of `train`'s
//! summary: the device's total energy per episode, the same corrected for the change of the
//! stock the level sensors show (valued at the stages' best J/L), energy per litre and its
//! ratio to the plant's energy limit, volume, spill, shortfall, and the reduction per litre
//! against `paper-baseline`.
//!
//! Every simulator is a [`SimChild`]: killed and reaped on drop, so success, error and
//! unwinding all stop it; a signal watcher turns SIGINT/SIGTERM into a stop of the scan (which
//! then writes the safe state), and kills the simulators itself if the main thread has not
//! finished 2 s later. The simulators also watch their standard input
//! (`--exit-on-stdin-eof`), so even a SIGKILL of this process takes them down.

use std::io::{BufRead as _, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context as _, anyhow, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use runtime::control::{ControlConfig, ControllerKind, PlantConstants};
use runtime::episode::EpisodeRecord;
use runtime::io_map::{IoMap, SignalId};
use runtime::process::required_signals;
use runtime::scan::{Clock, RunReport, ScanConfig, Scanner};
use runtime::timing::{self, RtConfig, RtReport};
use runtime::transport::{ModbusTcp, TcpConfig};
use serde::Serialize;

/// Episode length (s of plant time), the paper's 15 s (section 5.4).
const EPISODE_S: f64 = 15.0;
/// Scan period (s of plant time).
const CYCLE_S: f64 = 0.010;
/// Scan cycle of the lockstep comparison (plant time): the training cycle of `ecoscan train`
/// (`TrainScan::default`), so the demo's learner is the one the Results section measures.
const LOCKSTEP_CYCLE_S: f64 = 0.1;

/// Arguments of `ecoscan demo` (all defaulted: `ecoscan` alone runs the defaults).
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Episodes (15 s of plant time each) the learner learns on-line (450: the horizon of
    /// the paper's learning curves, Fig. 4-6).
    #[arg(long, default_value_t = 450)]
    episodes: u32,
    /// Episodes each baseline runs (their cycles are longer than an episode: the buffers
    /// fill and drain over minutes, so short runs would average part of a cycle).
    #[arg(long, default_value_t = 100)]
    baseline_episodes: u32,
    /// Episodes at the end of each run that the comparison table averages (the first ones
    /// hold the start-up from the initial buffer levels).
    #[arg(long, default_value_t = 50)]
    window: u32,
    /// Wall seconds of the realtime phase (0 = skip it).
    #[arg(long, default_value_t = 10.0)]
    realtime_s: f64,
    /// Plant seconds per wall second in the realtime phase.
    #[arg(long, default_value_t = 10.0)]
    speed: f64,
    /// Seed of the plant's measurement noise (the same for every controller).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The I/O map (the simulator's address is filled in per phase).
    #[arg(long, default_value = "io_map.toml")]
    map: PathBuf,
    /// Directory for the report, the pictures and the simulators' logs.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
}

impl DemoArgs {
    /// The defaults, as `ecoscan demo` with no options parses them.
    pub fn defaults() -> DemoArgs {
        #[derive(clap::Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: DemoArgs,
        }
        <Wrapper as clap::Parser>::parse_from(["ecoscan-demo"]).args
    }
}

/// Process ids of the running simulators, for the signal watcher.
type Registry = Arc<Mutex<Vec<u32>>>;

/// A simulator process; killed and reaped on drop.
pub struct SimChild {
    child: Child,
    addr: SocketAddr,
    registry: Registry,
    _stdout: BufReader<ChildStdout>,
}

impl SimChild {
    /// Start `<this exe> sim --bind 127.0.0.1:0 <args>` with its stderr in `log`, its CPU
    /// affinity set to CPU 0 (inherited from a short-lived spawning thread pinned there, so
    /// every thread of the simulator is on CPU 0 from its first instruction), and wait for
    /// its `listening ADDR` line.
    /// With `fifo_priority`, the spawning thread also takes SCHED_FIFO at that priority,
    /// which the child inherits (a refusal is reported and the child runs ordinarily).
    pub fn spawn(
        args: &[String],
        log: &Path,
        registry: &Registry,
        fifo_priority: Option<u8>,
    ) -> anyhow::Result<SimChild> {
        let exe = std::env::current_exe().context("cannot find this executable")?;
        let log_file = std::fs::File::create(log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let args = args.to_vec();
        let reg = Arc::clone(registry);
        // Spawn and register under the registry lock, so the signal watcher sees the pid as
        // soon as it exists.
        let mut child = std::thread::scope(|s| {
            s.spawn(move || {
                if runtime::os::online_cpus() > 1 {
                    let _ = runtime::os::pin_current_thread(0);
                }
                if let Some(p) = fifo_priority
                    && let Err(e) = runtime::os::set_fifo_priority(p)
                {
                    eprintln!("warning: simulator at ordinary priority (SCHED_FIFO {p}: {e})");
                }
                let mut pids = reg.lock().unwrap_or_else(|e| e.into_inner());
                let child = Command::new(exe)
                    .arg("sim")
                    .args(["--bind", "127.0.0.1:0"])
                    .args(&args)
                    .arg("--exit-on-stdin-eof")
                    .stdin(Stdio::piped())
                    .stdout(Stdio::piped())
                    .stderr(log_file)
                    .spawn();
                if let Ok(c) = &child {
                    pids.push(c.id());
                }
                child
            })
            .join()
            .map_err(|_| anyhow!("the spawning thread panicked"))
        })?
        .context("cannot start the simulator process")?;
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            let _ = child.wait();
            bail!("the simulator's stdout is not piped");
        };
        // From here on, the guard owns the child.
        let mut guard = SimChild {
            child,
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            registry: Arc::clone(registry),
            _stdout: BufReader::new(stdout),
        };
        let mut line = String::new();
        guard
            ._stdout
            .read_line(&mut line)
            .context("cannot read the simulator's first line")?;
        guard.addr = line
            .trim()
            .strip_prefix("listening ")
            .and_then(|a| a.parse().ok())
            .ok_or_else(|| {
                anyhow!(
                    "the simulator did not report its address (first line {:?}; see {})",
                    line.trim(),
                    log.display()
                )
            })?;
        Ok(guard)
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for SimChild {
    fn drop(&mut self) {
        let pid = self.child.id();
        let _ = self.child.kill();
        let _ = self.child.wait();
        let mut pids = self.registry.lock().unwrap_or_else(|e| e.into_inner());
        pids.retain(|&p| p != pid);
    }
}

/// SIGINT/SIGTERM: set `stop`; if the main thread has not ended 2 s later, kill every
/// registered simulator and exit with 130.
fn watch_signals(stop: Arc<AtomicBool>, registry: Registry) {
    crate::cmd_sim::on_shutdown_signal(move || {
        // Say so before the main thread can see `stop` (and end the process).
        eprintln!("\necoscan: stopping (signal received)");
        stop.store(true, Ordering::Relaxed);
        std::thread::sleep(Duration::from_secs(2));
        let pids = registry.lock().unwrap_or_else(|e| e.into_inner()).clone();
        for pid in pids {
            let pid = nix::unistd::Pid::from_raw(pid as i32);
            let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL);
        }
        std::process::exit(130);
    });
}

/// One controller's lockstep run.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerRun {
    /// The run's report (scan statistics, totals, every episode).
    pub report: RunReport,
    /// Means over the comparison window.
    pub window: WindowMeans,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// Means per episode over the last episodes of a run, on the basis of `ecoscan train`'s
/// summary: the device's total energy (every actuator, the rotary feeder included, electrical
/// and instrument air), and energy per litre corrected for the change of stock over the
/// window (stock valued at the stages' best J/L), against the plant's energy limit.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct WindowMeans {
    /// Episodes averaged.
    pub episodes: usize,
    /// Total energy per episode, all actuators (kJ).
    pub energy_kj: f64,
    /// Total energy per episode corrected for the change of visible stock (kJ).
    pub energy_corrected_kj: f64,
    /// Volume delivered per episode (L).
    pub volume_l: f64,
    /// Spill per episode (L).
    pub spill_l: f64,
    /// Shortfall per episode (L).
    pub shortfall_l: f64,
    /// Corrected energy per litre delivered (J/L).
    pub energy_j_per_l: f64,
    /// `energy_j_per_l` over the plant's energy limit.
    pub vs_limit: f64,
    /// Bound of the correction's error (fraction of `energy_j_per_l`): the vacuum pumps'
    /// containers, which no sensor shows, full at one end of the window and empty at the other.
    pub unseen_stock_bound: f64,
    /// Reward per episode (eq. 35).
    pub reward: f64,
}

impl WindowMeans {
    /// `embodied_kj[k]` is the visible stock's embodied energy at the end of episode `k`
    /// (index 0: at the start of the run).
    fn of(records: &[EpisodeRecord], embodied_kj: &[f64], window: usize) -> WindowMeans {
        let first = records.len().saturating_sub(window);
        let tail = &records[first..];
        let n = tail.len().max(1) as f64;
        let sum = |f: fn(&EpisodeRecord) -> f64| tail.iter().map(f).sum::<f64>();
        let energy = sum(|r| r.energy_total_kj);
        let volume = sum(|r| r.volume_l);
        let stock_change_kj = match (embodied_kj.get(first), embodied_kj.get(records.len())) {
            (Some(start), Some(end)) => start - end,
            _ => 0.0,
        };
        let corrected = energy + stock_change_kj;
        let unseen_kj = StockSignals::unseen_bound_kj();
        let j_per_l = if volume > 0.0 {
            corrected * 1000.0 / volume
        } else {
            f64::NAN
        };
        WindowMeans {
            episodes: tail.len(),
            energy_kj: energy / n,
            energy_corrected_kj: corrected / n,
            volume_l: volume / n,
            spill_l: sum(|r| r.spill_l) / n,
            shortfall_l: sum(|r| r.shortfall_l) / n,
            energy_j_per_l: j_per_l,
            vs_limit: j_per_l / nominal_limit().total_j_per_l(),
            unseen_stock_bound: if corrected > 0.0 {
                unseen_kj / corrected
            } else {
                f64::NAN
            },
            reward: sum(|r| r.reward) / n,
        }
    }
}

/// The nominal plant's energy limit at the nominal demand (instrument air counted, as the
/// simulator's default scenario counts it). Evaluation only: no controller is told it.
fn nominal_limit() -> plant_sim::plant::EnergyLimit {
    let s = plant_sim::scenario::Scenario::nominal();
    plant_sim::plant::energy_limit(&s.params, s.demand.at(0.0), s.count_air)
}

/// The level signals that show the plant's stock, read from the scan's image.
struct StockSignals {
    mini_hopper_1: SignalId,
    buffer_2: SignalId,
    mini_hopper_2: SignalId,
    buffer_3_weight: SignalId,
    /// Stage values (J/L): belt conveyor, vacuum pump 1, vibration conveyor, vacuum pump 2.
    values: [f64; 4],
}

impl StockSignals {
    fn resolve(map: &IoMap) -> anyhow::Result<StockSignals> {
        let id = |name: &str| {
            map.signal(name)
                .ok_or_else(|| anyhow!("{}: signal \"{name}\" is missing", map.file()))
        };
        let l = nominal_limit();
        let a = l.count_air;
        Ok(StockSignals {
            mini_hopper_1: id("mini_hopper_1_level")?,
            buffer_2: id("buffer_2_level")?,
            mini_hopper_2: id("mini_hopper_2_level")?,
            buffer_3_weight: id("buffer_3_weight")?,
            values: [
                l.belt_conveyor.total_j_per_l(a),
                l.vacuum_pump_1.total_j_per_l(a),
                l.vibration_conveyor.total_j_per_l(a),
                l.vacuum_pump_2.total_j_per_l(a),
            ],
        })
    }

    /// The most energy the pumps' unseen containers can embody (kJ): both full.
    fn unseen_bound_kj() -> f64 {
        let plant = PlantConstants::default();
        let l = nominal_limit();
        let a = l.count_air;
        let (belt, p1, vib, p2) = (
            l.belt_conveyor.total_j_per_l(a),
            l.vacuum_pump_1.total_j_per_l(a),
            l.vibration_conveyor.total_j_per_l(a),
            l.vacuum_pump_2.total_j_per_l(a),
        );
        (plant.vacuum_pump_1.capacity_l * (belt + p1)
            + plant.vacuum_pump_2.capacity_l * (belt + p1 + vib + p2))
            / 1000.0
    }

    /// Energy embodied in the stock the sensors show (kJ): each storage's litres valued at
    /// the best J/L of the stages that moved them there. The vacuum pumps' own containers
    /// are not measured (at most one load each; it shows up in the next storage).
    fn embodied_kj(&self, image: &runtime::image::Image) -> f64 {
        let plant = PlantConstants::default();
        let level = |id, full_l: f64| image.value(id).unwrap_or(0.0) / 100.0 * full_l;
        let mh1 = level(self.mini_hopper_1, plant.mini_hopper_volume_l);
        let b2 = level(self.buffer_2, plant.buffer_volume_l);
        let mh2 = level(self.mini_hopper_2, plant.mini_hopper_volume_l);
        let b3 = image.value(self.buffer_3_weight).unwrap_or(0.0) / plant.bulk_density_kg_per_l;
        let [belt, p1, vib, p2] = self.values;
        (mh1 * belt + b2 * (belt + p1) + mh2 * (belt + p1 + vib) + b3 * (belt + p1 + vib + p2))
            / 1000.0
    }
}

/// The JSON written to `<out>/report.json`.
#[derive(Debug, Serialize)]
struct DemoReport<'a> {
    seed: u64,
    controllers: &'a [ControllerRun],
    realtime: Option<&'a RunReport>,
    machine: crate::cmd_jitter::Machine,
}

fn episode_j_per_l(r: &EpisodeRecord) -> f64 {
    if r.volume_l > 0.0 {
        r.energy_total_kj * 1000.0 / r.volume_l
    } else {
        f64::NAN
    }
}

fn bar_style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// Run the demo.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if args.episodes == 0 || args.baseline_episodes == 0 {
        bail!("--episodes and --baseline-episodes must be at least 1");
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!("--speed {}: must be a positive number", args.speed);
    }
    if !(args.realtime_s.is_finite() && args.realtime_s >= 0.0) {
        bail!("--realtime-s {}: must be 0 or more", args.realtime_s);
    }
    let load = |stepping| {
        IoMap::load(&args.map, required_signals(stepping)).map_err(|errors| anyhow!("{errors}"))
    };
    let map_realtime = load(false)?;
    let map_lockstep = load(true)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    let stop = Arc::new(AtomicBool::new(false));
    let registry: Registry = Arc::new(Mutex::new(Vec::new()));
    watch_signals(Arc::clone(&stop), Arc::clone(&registry));

    let controllers = ControllerKind::ALL.map(|k| match k {
        ControllerKind::Learner => (k, args.episodes),
        ControllerKind::PaperBaseline | ControllerKind::Rule => (k, args.baseline_episodes),
    });
    eprintln!(
        "ecoscan demo: plant simulator over Modbus TCP (loopback), scan {} ms, episodes of {} s; \
         controllers: {}",
        CYCLE_S * 1000.0,
        EPISODE_S,
        controllers
            .iter()
            .map(|(n, e)| format!("{n} ({e} episodes)"))
            .collect::<Vec<_>>()
            .join(", ")
    );

    let mut runs = Vec::new();
    for &(kind, episodes) in &controllers {
        let run = lockstep_phase(&args, &map_lockstep, kind, episodes, &stop, &registry)?;
        runs.push(run);
    }
    let realtime = if args.realtime_s > 0.0 {
        Some(realtime_phase(
            &args,
            &map_realtime,
            ControllerKind::Learner,
            &stop,
            &registry,
        )?)
    } else {
        None
    };

    let mut pictures = Vec::new();
    let svg = args.out.join("learning_curves.svg");
    std::fs::write(&svg, learning_curves_svg(&runs))
        .with_context(|| format!("cannot write {}", svg.display()))?;
    pictures.push(svg);
    let report_path = args.out.join("report.json");
    crate::cmd_run::write_json_atomically(
        &report_path,
        &DemoReport {
            seed: args.seed,
            controllers: &runs,
            realtime: realtime.as_ref(),
            machine: crate::cmd_jitter::Machine::this(),
        },
    )?;

    print_results(&runs, realtime.as_ref(), args.window);
    println!();
    for p in &pictures {
        println!("picture: {}", p.display());
    }
    println!("report:  {}", report_path.display());
    println!("simulator logs: {}", args.out.join("sim-*.log").display());
    println!("wall time {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// One controller over TCP on a fresh lockstep simulator.
fn lockstep_phase(
    args: &DemoArgs,
    map: &IoMap,
    kind: ControllerKind,
    episodes: u32,
    stop: &AtomicBool,
    registry: &Registry,
) -> anyhow::Result<ControllerRun> {
    let started = Instant::now();
    let name = kind.name();
    let sim = SimChild::spawn(
        &[
            "--clock".into(),
            "lockstep".into(),
            "--seed".into(),
            args.seed.to_string(),
        ],
        &args.out.join(format!("sim-{name}.log")),
        registry,
        None,
    )?;
    eprintln!(
        "{name}: simulator pid {} at {} (lockstep)",
        sim.pid(),
        sim.addr()
    );
    let mut map = map.clone();
    map.set_device_addr(sim.addr());
    let mut tcp = TcpConfig::from_device(map.device());
    // Lockstep: the device answers the step write when its steps are done; a generous bound
    // keeps a busy machine's scheduling hiccup from being a comm loss.
    tcp.timeout = tcp.timeout.max(Duration::from_secs(1));
    let mut transport = ModbusTcp::new(tcp).context("cannot start the Modbus TCP client")?;
    let plant = PlantConstants::default();
    let controller = kind.build(&plant, 0)?;
    let config = ScanConfig {
        plant_cycle_s: LOCKSTEP_CYCLE_S,
        clock: Clock::Virtual,
        episode_s: EPISODE_S,
        control: ControlConfig {
            plant,
            ..ControlConfig::default()
        },
        ..ScanConfig::default()
    };
    let mut scanner = Scanner::new(&map, controller, config)?;
    // An episode is closed by the first scan at or after its end.
    let total_scans = (f64::from(episodes) * EPISODE_S / LOCKSTEP_CYCLE_S).round() as u64 + 1;
    let stock = StockSignals::resolve(&map)?;
    // Embodied energy of the visible stock at each episode end (index 0: after the first scan).
    let mut embodied_kj: Vec<f64> = Vec::with_capacity(episodes as usize + 1);
    let bar = ProgressBar::new(u64::from(episodes));
    bar.set_style(bar_style(
        "{prefix:>15} [{bar:30}] episode {pos}/{len} {msg} ({elapsed})",
    ));
    bar.set_prefix(name.to_owned());
    let mut lost_in_a_row = 0u32;
    while scanner.scans() < total_scans {
        if stop.load(Ordering::Relaxed) {
            let safe = scanner.write_safe_state(&mut transport, timing::now_ns());
            bar.abandon();
            if let Err(e) = safe {
                bail!("interrupted during {name}; safe state NOT confirmed: {e}");
            }
            bail!("interrupted during {name}");
        }
        let outcome = scanner.scan(&mut transport, timing::now_ns());
        if embodied_kj.is_empty() || outcome.episode.is_some() {
            embodied_kj.push(stock.embodied_kj(scanner.image()));
        }
        if outcome.comm_lost {
            lost_in_a_row += 1;
            if lost_in_a_row >= 1000 {
                bar.abandon();
                bail!(
                    "the simulator at {} stopped answering ({})",
                    sim.addr(),
                    scanner
                        .last_error()
                        .map_or_else(|| "no error recorded".into(), |e| e.to_string())
                );
            }
        } else {
            lost_in_a_row = 0;
        }
        if let Some(ep) = outcome.episode {
            bar.inc(1);
            bar.set_message(format!(
                "{:7.1} J/L  volume {:5.3} L  spill {:.3} L",
                episode_j_per_l(&ep),
                ep.volume_l,
                ep.spill_l
            ));
        }
    }
    if let Err(e) = scanner.write_safe_state(&mut transport, timing::now_ns()) {
        eprintln!("{name}: safe state NOT confirmed by the simulator: {e}");
    }
    let report = scanner.report(&transport, RtReport::default());
    bar.finish();
    drop(sim);
    let window = WindowMeans::of(&report.episode_records, &embodied_kj, args.window as usize);
    Ok(ControllerRun {
        report,
        window,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// A realtime simulator and a realtime scan with the measured real-time settings.
fn realtime_phase(
    args: &DemoArgs,
    map: &IoMap,
    kind: ControllerKind,
    stop: &Arc<AtomicBool>,
    registry: &Registry,
) -> anyhow::Result<RunReport> {
    let name = kind.name();
    let sim = SimChild::spawn(
        &[
            "--clock".into(),
            "realtime".into(),
            "--speed".into(),
            args.speed.to_string(),
            "--seed".into(),
            args.seed.to_string(),
        ],
        &args.out.join("sim-realtime.log"),
        registry,
        // It stands in for a device on its own hardware: the machine's other work must not
        // delay its answers past the map's timeout (the scan thread runs at FIFO 80).
        Some(70),
    )?;
    eprintln!(
        "realtime: simulator pid {} at {} (realtime x{}, CPU 0, SCHED_FIFO 70)",
        sim.pid(),
        sim.addr(),
        args.speed
    );
    let mut map = map.clone();
    map.set_device_addr(sim.addr());
    let plant = PlantConstants::default();
    let controller = kind.build(&plant, 0)?;
    let plant_s = args.realtime_s * args.speed;
    let config = ScanConfig {
        plant_cycle_s: CYCLE_S,
        clock: Clock::Realtime { speed: args.speed },
        duration_s: Some(plant_s),
        episode_s: EPISODE_S,
        control: ControlConfig {
            plant,
            ..ControlConfig::default()
        },
        realtime: RtConfig::measured_best(),
        ..ScanConfig::default()
    };
    let mut scanner = Scanner::new(&map, controller, config)?;
    let tcp = TcpConfig::from_device(map.device());
    let total_ms = (args.realtime_s * 1000.0).round() as u64;
    let bar = ProgressBar::new(total_ms);
    bar.set_style(bar_style(
        "{prefix:>15} [{bar:30}] {msg} ({elapsed}/{duration})",
    ));
    bar.set_prefix("realtime");
    bar.set_message(format!(
        "{name}, x{} speed, {:.2} ms wall cycle",
        args.speed,
        CYCLE_S * 1000.0 / args.speed
    ));
    let started = Instant::now();
    let report = std::thread::scope(|s| -> anyhow::Result<RunReport> {
        let scan = s.spawn(|| -> anyhow::Result<RunReport> {
            let mut transport =
                ModbusTcp::new(tcp).context("cannot start the Modbus TCP client")?;
            Ok(scanner.run(&mut transport, stop))
        });
        while !scan.is_finished() {
            bar.set_position((started.elapsed().as_millis() as u64).min(total_ms));
            std::thread::sleep(Duration::from_millis(100));
        }
        scan.join()
            .map_err(|_| anyhow!("the scan thread panicked"))?
    })?;
    drop(sim);
    if stop.load(Ordering::Relaxed) {
        bar.abandon();
        bail!(
            "interrupted during the realtime phase (safe state {})",
            report.safe_state
        );
    }
    bar.finish();
    if !report.safe_state.is_confirmed() {
        eprintln!("realtime: safe state {}", report.safe_state);
    }
    Ok(report)
}

fn print_results(runs: &[ControllerRun], realtime: Option<&RunReport>, window: u32) {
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

/// Energy per litre over the episodes, one thin line per controller with its trailing mean
/// over the comparison window in bold, and each run's final window mean dashed across the
/// plot, as an SVG document.
fn learning_curves_svg(runs: &[ControllerRun]) -> String {
    use std::fmt::Write as _;
    const W: f64 = 720.0;
    const H: f64 = 360.0;
    const L: f64 = 70.0;
    const R: f64 = 170.0;
    const T: f64 = 30.0;
    const B: f64 = 50.0;
    const COLOURS: [&str; 5] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
    let series: Vec<(&str, Vec<f64>)> = runs
        .iter()
        .map(|r| {
            (
                r.report.controller,
                r.report
                    .episode_records
                    .iter()
                    .map(episode_j_per_l)
                    .collect(),
            )
        })
        .collect();
    let n_max = series
        .iter()
        .map(|(_, v)| v.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let finite = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|v| v.is_finite());
    let (mut lo, mut hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1.0);
    let (lo, hi) = ((lo - pad).max(0.0), hi + pad);
    let x = |i: usize| L + (W - L - R) * i as f64 / (n_max - 1) as f64;
    let y = |v: f64| T + (H - T - B) * (1.0 - (v - lo) / (hi - lo));
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="18" text-anchor="middle" font-size="14">Energy per litre delivered: 15 s episodes (thin), trailing mean (bold), over Modbus TCP</text>"#,
        W / 2.0
    );
    // Axes and ticks.
    let _ = writeln!(
        s,
        r#"<path d="M{L},{T} V{} H{}" stroke="black" fill="none"/>"#,
        H - B,
        W - R
    );
    for k in 0..=5 {
        let v = lo + (hi - lo) * f64::from(k) / 5.0;
        let _ = writeln!(
            s,
            r##"<line x1="{L}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{v:.0}</text>"##,
            W - R,
            L - 6.0,
            y(v) + 4.0,
            y = y(v)
        );
    }
    for k in 0..=5 {
        let i = (n_max - 1) * k / 5;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#,
            x(i),
            H - B + 18.0,
            i + 1
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">episode</text>"#,
        L + (W - L - R) / 2.0,
        H - 10.0
    );
    let _ = writeln!(
        s,
        r#"<text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">J/L</text>"#,
        T + (H - T - B) / 2.0,
        T + (H - T - B) / 2.0
    );
    for (k, (name, v)) in series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let mean = runs[k].window.energy_j_per_l;
        // The episodes themselves (thin), and the run's window mean as a dashed line across
        // the whole plot, so a short baseline run compares with the learner's last episodes.
        let mut d = String::new();
        let mut pen_up = true;
        for (i, &e) in v.iter().enumerate() {
            if !e.is_finite() {
                pen_up = true;
                continue;
            }
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if pen_up { "M" } else { "L" },
                x(i),
                y(e)
            );
            pen_up = false;
        }
        let _ = writeln!(
            s,
            r#"<path d="{d}" stroke="{colour}" stroke-width="1" stroke-opacity="0.35" fill="none"/>"#
        );
        // Trailing mean over the comparison window: an episode is shorter than the plant's
        // fill-and-drain cycles, so single episodes swing; the mean shows the trend.
        let ma = runs[k].window.episodes.max(1);
        let mut d = String::new();
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, &e) in v.iter().enumerate() {
            if e.is_finite() {
                sum += e;
                n += 1;
            }
            if i >= ma
                && let Some(&old) = v.get(i - ma)
                && old.is_finite()
            {
                sum -= old;
                n -= 1;
            }
            if n > 0 {
                let _ = write!(
                    d,
                    "{}{:.1},{:.1} ",
                    if d.is_empty() { "M" } else { "L" },
                    x(i),
                    y(sum / n as f64)
                );
            }
        }
        let _ = writeln!(
            s,
            r#"<path d="{d}" stroke="{colour}" stroke-width="2.5" fill="none"/>"#
        );
        if mean.is_finite() {
            let _ = writeln!(
                s,
                r#"<line x1="{L}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="{colour}" stroke-width="2" stroke-dasharray="6 4"/>"#,
                W - R,
                y = y(mean)
            );
        }
        let ly = T + 20.0 + 34.0 * k as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{}" x2="{}" y1="{ly}" y2="{ly}" stroke="{colour}" stroke-width="3"/><text x="{}" y="{}">{name}</text><text x="{}" y="{}" font-size="10">last {}: {:.0} J/L</text>"#,
            W - R + 15.0,
            W - R + 40.0,
            W - R + 46.0,
            ly + 4.0,
            W - R + 46.0,
            ly + 17.0,
            runs[k].window.episodes,
            mean
        );
    }
    s.push_str("</svg>\n");
    s
}
