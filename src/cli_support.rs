//! What several commands share: shutdown signals, the machine description of reports, and
//! writing reports. Command modules use this module and never each other.
//!
//! - SIGINT/SIGTERM: [`ShutdownSignals`] inside a tokio runtime (the simulator),
//!   [`on_shutdown_signal`] / [`stop_on_shutdown_signal`] on a watcher thread for the
//!   blocking loops (scan, probe, demo). The watcher installs the handlers when its thread
//!   starts: a signal before that, or one the OS refuses to let us handle, takes the default
//!   action (the process ends).
//! - [`Machine`]: CPUs and kernel, in every timing report.
//! - [`write_json`]: pretty JSON plus a newline, written with
//!   [`runtime::fsio::write_atomic`] (the old file or the new one, never a mix).
//!
//! - [`single_device`]: the commands that talk to one device (`train`, `demo`) refuse a map
//!   with several before any connection.
//! - [`DeviceAddr`], [`set_device_addrs`]: `--device HOST:PORT` (a map of one device) or
//!   `--device NAME=HOST:PORT` (any device of the map, by name; repeatable).
//!
//! Nothing here panics.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;
use serde::Serialize;

/// SIGINT and SIGTERM handlers, installed when registered (so no signal that arrives after
/// [`ShutdownSignals::register`] can take the default action and kill the process).
pub struct ShutdownSignals {
    interrupt: tokio::signal::unix::Signal,
    terminate: tokio::signal::unix::Signal,
}

impl ShutdownSignals {
    /// Install the handlers; call inside a tokio runtime.
    pub fn register() -> std::io::Result<Self> {
        use tokio::signal::unix::{SignalKind, signal};
        Ok(ShutdownSignals {
            interrupt: signal(SignalKind::interrupt())?,
            terminate: signal(SignalKind::terminate())?,
        })
    }

    /// Completes at the first SIGINT or SIGTERM.
    pub async fn recv(mut self) {
        tokio::select! {
            _ = self.interrupt.recv() => {}
            _ = self.terminate.recv() => {}
        }
    }
}

/// Run `action` on a watcher thread at the first SIGINT or SIGTERM (the CLI's long-running
/// commands use it to stop their loops cleanly).
pub fn on_shutdown_signal(action: impl FnOnce() + Send + 'static) {
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async {
            match ShutdownSignals::register() {
                Ok(signals) => signals.recv().await,
                // Without signal handlers the process still dies on the default action.
                Err(_) => std::future::pending::<()>().await,
            }
        });
        action();
    });
}

/// Set `stop` at the first SIGINT or SIGTERM (a loop polling it then ends normally: the
/// scan writes the safe state and reports).
pub fn stop_on_shutdown_signal(stop: Arc<AtomicBool>) {
    on_shutdown_signal(move || stop.store(true, Ordering::Relaxed));
}

/// The machine a measurement was made on.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPUs this process may run on.
    pub nproc: usize,
    /// `uname -r`.
    pub kernel_release: String,
    /// `uname -v` (shows PREEMPT, PREEMPT_DYNAMIC or PREEMPT_RT).
    pub kernel_version: String,
    /// Whether the kernel is PREEMPT_RT (`/sys/kernel/realtime` is 1, or `uname -v` says so).
    pub preempt_rt: bool,
}

impl Machine {
    /// Read the machine's description from /proc and /sys (empty strings where unreadable).
    pub fn this() -> Machine {
        let read = |p: &str| {
            std::fs::read_to_string(p)
                .map(|s| s.trim().to_owned())
                .unwrap_or_default()
        };
        let kernel_version = read("/proc/sys/kernel/version");
        let preempt_rt =
            read("/sys/kernel/realtime") == "1" || kernel_version.contains("PREEMPT_RT");
        Machine {
            nproc: runtime::os::online_cpus(),
            kernel_release: read("/proc/sys/kernel/osrelease"),
            kernel_version,
            preempt_rt,
        }
    }

    /// One line for humans.
    pub fn line(&self) -> String {
        format!(
            "{} CPUs, Linux {} ({}), PREEMPT_RT {}",
            self.nproc,
            self.kernel_release,
            self.kernel_version,
            if self.preempt_rt { "yes" } else { "no" }
        )
    }
}

/// Write `value` to `path` as pretty JSON with a final newline, atomically.
///
/// # Errors
/// Encoding, or the path and step that failed ([`runtime::fsio::WriteError`]).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(value)
        .with_context(|| format!("{}: cannot encode the report", path.display()))?;
    text.push('\n');
    runtime::fsio::write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// A `--device` argument: `HOST:PORT` (the map's only device) or `NAME=HOST:PORT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceAddr {
    /// The device's name in the map; None: the only device.
    pub name: Option<String>,
    /// Its address.
    pub addr: std::net::SocketAddr,
}

impl std::str::FromStr for DeviceAddr {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, addr) = match s.split_once('=') {
            Some((name, addr)) => (Some(name.trim().to_owned()), addr),
            None => (None, s),
        };
        let addr = addr
            .trim()
            .parse()
            .map_err(|e| format!("{addr:?}: {e} (expected HOST:PORT or NAME=HOST:PORT)"))?;
        Ok(DeviceAddr { name, addr })
    }
}

/// Apply `--device` arguments to `map`: a nameless one only to a map of one device, a
/// named one to the device of that name (an unknown name is an error listing the names).
pub fn set_device_addrs(
    map: &mut runtime::io_map::IoMap,
    addrs: &[DeviceAddr],
) -> anyhow::Result<()> {
    for a in addrs {
        let device = match &a.name {
            None if map.devices().len() == 1 => runtime::io_map::DeviceId::FIRST,
            None => anyhow::bail!(
                "--device {}: {} declares {} devices; name one: --device NAME={}",
                a.addr,
                map.file(),
                map.devices().len(),
                a.addr
            ),
            Some(name) => map.device_named(name).ok_or_else(|| {
                let names: Vec<&str> = map.devices().iter().map(|d| d.name.as_str()).collect();
                anyhow::anyhow!(
                    "--device {name}={}: {} has no device {name:?} (its devices: {})",
                    a.addr,
                    map.file(),
                    names.join(", ")
                )
            })?,
        };
        map.set_addr_of(device, a.addr);
    }
    Ok(())
}

/// Refuse a map with several devices for `command`, which starts its own simulator and
/// talks to it as one device (`ecoscan run` and `ecoscan probe` take maps of several).
pub fn single_device(map: &runtime::io_map::IoMap, command: &str) -> anyhow::Result<()> {
    match map.devices().len() {
        1 => Ok(()),
        n => anyhow::bail!(
            "{}: the map declares {n} devices; `ecoscan {command}` drives the simulator it starts as one device: use a map of one device (run a map of several with `ecoscan run`)",
            map.file()
        ),
    }
}
