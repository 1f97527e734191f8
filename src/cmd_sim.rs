//! `ecoscan sim`: the plant simulator as a Modbus TCP device, until SIGINT or SIGTERM; with
//! `--per-module`, as one device per module ([`plant_sim::modules`]), each taken down and
//! up by `down N` / `up N` lines on standard input.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use plant_sim::device::ClockMode;
use plant_sim::modules::{ModuleCommand, ModuleEvent, device_name, run_modules_async};
use plant_sim::server::{SimConfig, run_sim_async};

use crate::cli_support::ShutdownSignals;

/// Arguments of `ecoscan sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Address to listen on; port 0 picks a free port. Loopback unless --allow-non-loopback.
    #[arg(long, default_value = "127.0.0.1:5020")]
    bind: SocketAddr,
    /// How plant time advances: realtime (speed x wall time) or lockstep (a client writes
    /// the step register).
    #[arg(long, default_value = "realtime")]
    clock: ClockMode,
    /// Realtime speed: plant seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Seed of the plant's measurement noise (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Scenario file (TOML) overriding the nominal plant.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Modbus unit identifier the device answers to.
    #[arg(long, default_value_t = 1)]
    unit_id: u8,
    /// Heartbeat watchdog time in ms of plant time (0 = off; default 500 in realtime, off in
    /// lockstep).
    #[arg(long)]
    watchdog_ms: Option<u32>,
    /// Permit binding an address that is not loopback (prints a warning).
    #[arg(long)]
    allow_non_loopback: bool,
    /// Accept connections only from this client address (repeatable).
    #[arg(long = "allow-client")]
    allow_clients: Vec<IpAddr>,
    /// Print the device manual (register layout) and exit.
    #[arg(long)]
    print_registers: bool,
    /// Keep this CPU from halting while the simulator waits for requests (a SCHED_IDLE
    /// thread pinned to it, as the scan loop's keep-alive): on a VM a halted vCPU costs tens
    /// of µs per wake-up, twice per Modbus exchange; a device on its own hardware does not.
    #[arg(long, value_name = "CPU")]
    keep_alive_cpu: Option<usize>,
    /// Stop when standard input reaches end of file: a parent that pipes our stdin and
    /// keeps the pipe open takes the simulator with it however it dies (even SIGKILL).
    #[arg(long)]
    exit_on_stdin_eof: bool,
    /// One Modbus TCP device per plant module, each on its own port (--bind's port and the
    /// next two; all kernel-picked for port 0), printing `listening module_N ADDR` each.
    /// Standard input takes `down N` (close module N's listener and connections, printing
    /// `module_N down ADDR`) and `up N` (listen on the same address again).
    #[arg(long)]
    per_module: bool,
}

/// Run `ecoscan sim`.
pub fn run(args: SimArgs) -> anyhow::Result<()> {
    if args.print_registers {
        print!("{}", plant_sim::device_manual_table());
        return Ok(());
    }
    init_logging();
    let config = SimConfig {
        bind: args.bind,
        clock: args.clock,
        speed: args.speed,
        seed: args.seed,
        scenario: args.scenario,
        unit_id: args.unit_id,
        watchdog_ms: args.watchdog_ms,
        allow_non_loopback: args.allow_non_loopback,
        allowed_clients: (!args.allow_clients.is_empty()).then_some(args.allow_clients),
    };
    let _keep_alive = match args.keep_alive_cpu {
        Some(cpu) => Some(
            runtime::timing::KeepAlive::start(cpu)
                .map_err(|e| anyhow::anyhow!("--keep-alive-cpu {cpu}: {e}"))?,
        ),
        None => None,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .thread_name("plant-sim")
        .build()
        .context("cannot start the async runtime")?;
    if args.per_module {
        return runtime.block_on(run_per_module(config, args.exit_on_stdin_eof));
    }
    let stdin_eof = args.exit_on_stdin_eof.then(stdin_eof);
    runtime.block_on(async move {
        // Handlers first: a parent may send SIGTERM as soon as it reads "listening".
        let signals = ShutdownSignals::register()?;
        let shutdown = async move {
            match stdin_eof {
                Some(eof) => {
                    tokio::select! {
                        () = signals.recv() => {}
                        _ = eof => {}
                    }
                }
                None => signals.recv().await,
            }
        };
        run_sim_async(config, shutdown, |addr| {
            // One machine-readable line on stdout, so a parent process (the demo, the
            // tests) learns the port it asked the kernel to pick.
            println!("listening {addr}");
        })
        .await
        .context("plant simulator")
    })
}

/// `ecoscan sim --per-module`: one device per module, commands from standard input, one
/// machine-readable line on stdout per listener change.
async fn run_per_module(config: SimConfig, exit_on_stdin_eof: bool) -> anyhow::Result<()> {
    let signals = ShutdownSignals::register()?;
    let (commands, eof) = stdin_commands();
    let shutdown = async move {
        if exit_on_stdin_eof {
            tokio::select! {
                () = signals.recv() => {}
                _ = eof => {}
            }
        } else {
            signals.recv().await;
        }
    };
    run_modules_async(config, commands, shutdown, |event| match event {
        ModuleEvent::Listening { module, addr } => {
            println!("listening {} {addr}", device_name(module));
        }
        ModuleEvent::Down { module, addr } => println!("{} down {addr}", device_name(module)),
        ModuleEvent::Refused { module, why } => {
            eprintln!("{}: command refused: {why}", device_name(module));
        }
    })
    .await
    .context("plant simulator")
}

/// Module commands read from standard input, one a line, on a thread of their own (an
/// unreadable line is named on stderr and skipped); the receiver fires at end of file.
fn stdin_commands() -> (
    tokio::sync::mpsc::Receiver<ModuleCommand>,
    tokio::sync::oneshot::Receiver<()>,
) {
    let (tx, rx) = tokio::sync::mpsc::channel(16);
    let (eof_tx, eof_rx) = tokio::sync::oneshot::channel();
    std::thread::spawn(move || {
        use std::io::BufRead as _;
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if line.trim().is_empty() {
                continue;
            }
            match line.parse::<ModuleCommand>() {
                Ok(command) => {
                    if tx.blocking_send(command).is_err() {
                        break;
                    }
                }
                Err(why) => eprintln!("ecoscan sim: {why}"),
            }
        }
        let _ = eof_tx.send(());
    });
    (rx, eof_rx)
}

/// Completes when standard input reaches end of file (or fails). The blocking read runs
/// on its own thread; the process exits after shutdown, so the thread needs no joining.
fn stdin_eof() -> tokio::sync::oneshot::Receiver<()> {
    let (tx, rx) = tokio::sync::oneshot::channel();
    std::thread::spawn(move || {
        use std::io::Read as _;
        let mut buf = [0u8; 64];
        let mut stdin = std::io::stdin();
        while matches!(stdin.read(&mut buf), Ok(n) if n > 0) {}
        let _ = tx.send(());
    });
    rx
}

/// Log to stderr (stdout carries the machine-readable lines).
fn init_logging() {
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_max_level(tracing::Level::INFO)
        .try_init();
}
