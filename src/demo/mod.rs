//! The main job (`ecoscan` without arguments, or `ecoscan demo`): the plant simulator as a
//! separate process, the real scan loop against it over Modbus TCP, every controller on the
//! nominal plant and then on the drifted one, then a short realtime phase.
//!
//! Phases:
//! 1. **lockstep over TCP, nominal then drift**: one fresh simulator process per controller
//!    (same seed, same initial plant), each with the drift scenario
//!    ([`Scenario::drift_at`], written to `<out>/scenario-<controller>.toml`) whose change
//!    comes right after the controller's nominal episodes: `paper-baseline` and `rule` keep
//!    their tuning through the change, `learner` keeps learning on-line inside the scan, one
//!    learner run spanning both plants. The scan runs on [`Clock::Virtual`]: each scan writes
//!    the device's step register and then reads, as fast as the two processes can exchange,
//!    reproducible from the seed. This is [`Scanner::run`]'s virtual-clock loop, driven here
//!    one scan at a time so the progress bar can show each finished episode.
//! 2. **reference**: the same plant and episodes co-simulated in-process by `ecoscan train`'s
//!    jobs ([`ecoscan::train::run_jobs`], one seed, its 100 ms device step), whose stock is
//!    the simulator's ground truth: the fixed programs' exact figures, so the line under each
//!    table can say how much any controller could save against them (the TCP figures carry
//!    the bound of the stock the device cannot show).
//! 3. **realtime**: a simulator stepping on its own clock at `--speed` (default 10 plant
//!    seconds per wall second), the scan on [`Clock::Realtime`] with the runtime's measured
//!    real-time settings ([`RtConfig::measured_best`]: SCHED_FIFO 80 on the last CPU), the
//!    simulator pinned to CPU 0 at SCHED_FIFO 70 (it stands in for a device on its own
//!    hardware); its lateness figures are those of a live loop. Its controller is a fresh
//!    learner, learning from scratch: the phase is there for the loop's timing with the
//!    learner's computation inside the scan, not for its energy figures.
//!
//! The lockstep phase scans at the training cycle of `ecoscan train` (100 ms of plant time,
//! ten 10 ms simulator steps per scan), so its learner is the one the README's Results
//! measure. The comparison table is over the last `--window` episodes of each controller
//! before the change and the last `--window` of the run (the learner's after learning, the
//! baselines' after their start-up), on the basis of `train`'s summary: the device's total
//! energy per episode, the same corrected for the change of the stock the level sensors show
//! (valued at the stages' best J/L of the nominal plant, as `train` values it), energy per
//! litre and its ratio to the limit of the plant in force (nominal, drifted), volume, spill,
//! shortfall, and the reduction per litre against `paper-baseline`
//! ([`ecoscan::eval::WindowMeans`]).
//!
//! - [`sim_child`]: the simulator processes and the signal watcher that stops them.
//! - [`table`]: the two comparison tables, the interlock trips and the scan statistics.
//! - [`picture`]: the picture `learning_curves.svg`, the learning curves across the change.
//! - [`timeline`]: the picture `actuator_timelines.svg`, the last episode of each controller
//!   scan by scan.

mod picture;
mod sim_child;
mod table;
mod timeline;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context as _, anyhow, bail};
use clap::Args;
use ecoscan::eval::{OperatingPoint, SensedStock, StageValues, Stock, WindowMeans, j_per_l};
use ecoscan::train::{
    ScenarioSummary, TrainConfig, TrainOptions, TrainScan, TrainScenario, run_jobs, summarize,
};
use indicatif::{ProgressBar, ProgressStyle};
use plant_sim::plant::EnergyLimit;
use plant_sim::scenario::Scenario;
use runtime::control::{ControlConfig, ControllerKind};
use runtime::io_map::IoMap;
use runtime::process::required_signals;
use runtime::scan::{Clock, RunReport, ScanConfig, Scanner};
use runtime::timing::{self, RtConfig, RtReport};
use runtime::transport::{ModbusTcp, TcpConfig};
use serde::Serialize;

use crate::cli_support::{Machine, write_json};
use sim_child::{Registry, SimChild, watch_signals};

/// Episode length (s of plant time), the paper's 15 s (section 5.4).
const EPISODE_S: f64 = 15.0;
/// Scan period of the realtime phase (s of plant time); the lockstep phases scan at
/// [`TrainScan`]'s cycle.
const CYCLE_S: f64 = 0.010;

/// Arguments of `ecoscan demo` (all defaulted: `ecoscan` alone runs the defaults).
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Episodes (15 s of plant time each) the learner learns on-line (450: the horizon of
    /// the paper's learning curves, Fig. 4-6).
    #[arg(long, default_value_t = 450)]
    episodes: u32,
    /// Episodes every controller runs after the plant's change (the drift: vacuum pump 1
    /// conveys 30 % faster, pump 2 30 % slower, the demand is 20 % higher); 150, as
    /// `ecoscan train --scenario drift`.
    #[arg(long, default_value_t = 150)]
    drift_episodes: u32,
    /// Episodes each baseline runs before the change (their cycles are longer than an episode: the buffers
    /// fill and drain over minutes, so short runs would average part of a cycle).
    #[arg(long, default_value_t = 100)]
    baseline_episodes: u32,
    /// Episodes at the end of each phase (nominal, drifted) that its table averages (the
    /// first ones hold the start-up from the initial buffer levels, or from the change).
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

/// One controller's lockstep run across the change.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerRun {
    /// The run's report (scan statistics, totals, every episode).
    pub report: RunReport,
    /// Episodes before the change (the nominal plant).
    pub change_after_episodes: u32,
    /// Means over the comparison window before the change, against the nominal limit.
    pub nominal: WindowMeans,
    /// Means over the last episodes of the run, against the drifted plant's limit.
    pub drift: WindowMeans,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// The run's last episode, scan by scan.
    pub last_episode: timeline::Recorder,
}

/// The nominal plant's energy limit at the nominal demand (instrument air counted, as the
/// simulator's default scenario counts it). Evaluation only: no controller is told it.
fn nominal_limit() -> EnergyLimit {
    let s = Scenario::nominal();
    OperatingPoint::initial(&s).limit(s.count_air)
}

/// The drifted plant's energy limit at its demand (after [`Scenario::drift`]'s change).
fn drift_limit() -> EnergyLimit {
    let s = Scenario::drift();
    OperatingPoint::after_changes(&s).limit(s.count_air)
}

/// The in-process reference of the same plant and episodes, ground-truth stock: `ecoscan
/// train`'s summaries of the nominal part and of the whole run across the change.
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    /// Before the change.
    pub nominal: ScenarioSummary,
    /// After the change.
    pub drift: ScenarioSummary,
}

/// The JSON written to `<out>/report.json`.
#[derive(Debug, Serialize)]
struct DemoReport<'a> {
    seed: u64,
    controllers: &'a [ControllerRun],
    reference: &'a Reference,
    realtime: Option<&'a RunReport>,
    machine: Machine,
}

fn bar_style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// Run the demo.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if args.episodes == 0 || args.baseline_episodes == 0 || args.drift_episodes == 0 {
        bail!("--episodes, --drift-episodes and --baseline-episodes must be at least 1");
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
    crate::cli_support::single_device(&map_realtime, "demo")?;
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
        "ecoscan demo: plant simulator over Modbus TCP (loopback), lockstep scan {} ms of plant \
         time, episodes of {} s; the plant drifts after each controller's nominal episodes; \
         controllers: {}",
        TrainScan::default().cycle_s * 1000.0,
        EPISODE_S,
        controllers
            .iter()
            .map(|(n, e)| format!("{n} ({e} nominal + {} drift episodes)", args.drift_episodes))
            .collect::<Vec<_>>()
            .join(", ")
    );

    let mut runs = Vec::new();
    for &(kind, episodes) in &controllers {
        let run = lockstep_phase(&args, &map_lockstep, kind, episodes, &stop, &registry)?;
        runs.push(run);
    }
    let reference = reference(&args, &map_lockstep)?;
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

    let svg = args.out.join("learning_curves.svg");
    ecoscan::plot::write_svg(
        &svg,
        &picture::LearningCurves::of(
            &runs,
            [
                nominal_limit().total_j_per_l(),
                drift_limit().total_j_per_l(),
            ],
        ),
    )?;
    let timelines = args.out.join("actuator_timelines.svg");
    let plant = map_lockstep.plant();
    ecoscan::plot::write_svg(
        &timelines,
        &timeline::ActuatorTimelines {
            columns: runs
                .iter()
                .map(|r| timeline::Column {
                    name: r.report.controller,
                    episode: r.report.episode_records.len(),
                    samples: &r.last_episode.samples,
                })
                .collect(),
            cycle_s: TrainScan::default().cycle_s,
            belt_max_rpm: plant.belt_conveyor.max_rpm,
            buffer_3_max_l: plant.buffer_volume_l,
        },
    )?;
    let report_path = args.out.join("report.json");
    write_json(
        &report_path,
        &DemoReport {
            seed: args.seed,
            controllers: &runs,
            reference: &reference,
            realtime: realtime.as_ref(),
            machine: Machine::this(),
        },
    )?;

    table::print_results(
        &runs,
        &reference,
        realtime.as_ref().map(|r| (r, args.speed)),
        args.window,
    );
    println!();
    println!("pictures: {}", svg.display());
    println!("          {}", timelines.display());
    println!("report:  {}", report_path.display());
    println!("simulator logs: {}", args.out.join("sim-*.log").display());
    println!("wall time {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// `ecoscan train`'s in-process jobs on the same plant and episodes (learner: `--episodes`
/// then `--drift-episodes`; the change after `--episodes`), summarized before the change
/// and after it. Seconds of CPU: no TCP, no process.
fn reference(args: &DemoArgs, map: &IoMap) -> anyhow::Result<Reference> {
    let options = |episodes: u32, scenario: TrainScenario| TrainOptions {
        episodes,
        seeds: 1,
        config: TrainConfig::default(),
        scenario,
        threads: 0,
        retain_dir: None,
        retain_every: 0,
        resume: false,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        kill_after: None,
    };
    let nominal = options(args.episodes, TrainScenario::nominal());
    let drift = options(
        args.episodes + args.drift_episodes,
        TrainScenario::drift(args.episodes, EPISODE_S),
    );
    eprintln!("reference: the same plant in-process (ground-truth stock), as `ecoscan train`");
    Ok(Reference {
        nominal: summarize(&run_jobs(map, &nominal)?, &nominal, 1, map.plant()),
        drift: summarize(&run_jobs(map, &drift)?, &drift, 1, map.plant()),
    })
}

/// Write the simulator's scenario: [`Scenario::drift_at`] with the change after
/// `episodes` episodes, and check that the file reads back as that scenario.
fn write_drift_scenario(path: &std::path::Path, episodes: u32) -> anyhow::Result<()> {
    let want = Scenario::drift_at(f64::from(episodes) * EPISODE_S);
    let mut text = String::from(
        "# The demo's plant: nominal, then the drift of `Scenario::drift_at` (written by `ecoscan demo`).\n",
    );
    for c in &want.changes {
        let p = &c.params;
        text.push_str(&format!(
            "[[change]]\nat_s = {:?}\n[change.params]\n",
            c.at_s
        ));
        for (key, v) in [
            ("vacuum_pump_1_flow_factor", p.vacuum_pump_1_flow_factor),
            ("vacuum_pump_2_flow_factor", p.vacuum_pump_2_flow_factor),
            ("demand_factor", p.demand_factor),
        ] {
            if let Some(v) = v {
                text.push_str(&format!("{key} = {v:?}\n"));
            }
        }
    }
    let got = Scenario::from_toml_str(&text, &path.display().to_string())?;
    if got != want {
        bail!("the demo's scenario file does not read back as the drift scenario: {text}");
    }
    runtime::fsio::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// One controller over TCP on a fresh lockstep simulator whose plant drifts after
/// `episodes` episodes; `--drift-episodes` more follow.
fn lockstep_phase(
    args: &DemoArgs,
    map: &IoMap,
    kind: ControllerKind,
    episodes: u32,
    stop: &AtomicBool,
    registry: &Registry,
) -> anyhow::Result<ControllerRun> {
    let name = kind.name();
    let started = Instant::now();
    // The training cycle of `ecoscan train`, so the demo's learner is the one the Results
    // section measures.
    let cycle_s = TrainScan::default().cycle_s;
    let scenario = args.out.join(format!("scenario-{name}.toml"));
    write_drift_scenario(&scenario, episodes)?;
    let change_after = episodes;
    let episodes = episodes + args.drift_episodes;
    let sim = SimChild::spawn(
        &[
            "--clock".into(),
            "lockstep".into(),
            "--seed".into(),
            args.seed.to_string(),
            "--scenario".into(),
            scenario.display().to_string(),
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
    let plant = *map.plant();
    let controller = kind.build(&plant, 0)?;
    let config = ScanConfig {
        plant_cycle_s: cycle_s,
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
    let total_scans = (f64::from(episodes) * EPISODE_S / cycle_s).round() as u64 + 1;
    let stock = SensedStock::resolve(&map, plant)?;
    let values = StageValues::of(&nominal_limit());
    // Embodied energy of the visible stock at each episode end (index 0: after the first scan).
    let mut embodied_kj: Vec<f64> = Vec::with_capacity(episodes as usize + 1);
    let bar = ProgressBar::new(u64::from(episodes));
    bar.set_style(bar_style(
        "{prefix:>15} [{bar:30}] episode {pos}/{len} {msg} ({elapsed})",
    ));
    bar.set_prefix(name.to_owned());
    // (energy kJ, volume L) of the episodes so far, for the bar's trailing J/L.
    let mut so_far: Vec<(f64, f64)> = Vec::with_capacity(episodes as usize);
    let mut last_episode = timeline::Recorder::new((EPISODE_S / cycle_s).round() as usize + 1);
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
        if so_far.len() + 1 == episodes as usize {
            last_episode.record(&outcome, scanner.image(), &stock);
        }
        if embodied_kj.is_empty() || outcome.episode.is_some() {
            embodied_kj.push(stock.stock(scanner.image()).embodied_kj(&values));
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
            so_far.push((ep.energy_total_kj, ep.volume_l));
            let phase = if so_far.len() as u32 <= change_after {
                "nominal"
            } else {
                "drift"
            };
            let recent = ecoscan::eval::tail(&so_far, args.window as usize);
            let (kj, l) = recent
                .iter()
                .fold((0.0, 0.0), |(e, v), (de, dv)| (e + de, v + dv));
            bar.set_message(format!(
                "{phase}: {:6.0} J/L over the last {} episodes, spill {:.3} L",
                j_per_l(kj, l),
                recent.len(),
                ep.spill_l
            ));
        }
    }
    if let Err(e) = scanner.write_safe_state(&mut transport, timing::now_ns()) {
        eprintln!("{name}: safe state NOT confirmed by the simulator: {e}");
    }
    let report = scanner.report(&transport, RtReport::default());
    bar.finish();
    for why in report.problems().iter().map(ToString::to_string) {
        eprintln!("{name}: WARNING: {why}");
    }
    for fault in &report.counter_faults {
        eprintln!("{name}: WARNING: {fault}");
    }
    for demoted in &report.demoted_signals {
        eprintln!("{name}: WARNING: {demoted}");
    }
    drop(sim);
    let unseen_kj = Stock::pump_containers_full(&plant).embodied_kj(&values);
    let records = &report.episode_records;
    let before = (change_after as usize).min(records.len());
    let nominal = WindowMeans::of(
        &records[..before],
        &embodied_kj[..(before + 1).min(embodied_kj.len())],
        args.window as usize,
        nominal_limit().total_j_per_l(),
        unseen_kj,
    );
    let drift = WindowMeans::of(
        &records[before..],
        embodied_kj.get(before..).unwrap_or(&[]),
        args.window as usize,
        drift_limit().total_j_per_l(),
        unseen_kj,
    );
    Ok(ControllerRun {
        report,
        change_after_episodes: change_after,
        nominal,
        drift,
        wall_s: started.elapsed().as_secs_f64(),
        last_episode,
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
    let plant = *map.plant();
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
