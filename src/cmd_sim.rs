//! `ecoscan sim`: the plant simulator as a Modbus TCP device, until SIGINT or SIGTERM.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use plant_sim::device::ClockMode;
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
    let stdin_eof = args.exit_on_stdin_eof.then(stdin_eof);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .thread_name("plant-sim")
        .build()
        .context("cannot start the async runtime")?;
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
