//! The demo's simulator processes: each one a [`SimChild`], killed and reaped on drop, so
//! success, error and unwinding all stop it; a signal watcher turns SIGINT/SIGTERM into a
//! stop of the scan (which then writes the safe state), and kills the simulators itself if
//! the main thread has not finished 2 s later. The simulators also watch their standard
//! input (`--exit-on-stdin-eof`), so even a SIGKILL of this process takes them down.

use std::io::{BufRead as _, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context as _, anyhow, bail};

use crate::cli_support::on_shutdown_signal;

/// Process ids of the running simulators, for the signal watcher.
pub type Registry = Arc<Mutex<Vec<u32>>>;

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
pub fn watch_signals(stop: Arc<AtomicBool>, registry: Registry) {
    on_shutdown_signal(move || {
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
