//! The event log and status line of `ecoscan run`: a thread outside the scan that turns the
//! scan's queued events ([`runtime::events`]) into `tracing` events on stderr and, when
//! stderr is a terminal and `--quiet` is not given, redraws a one-line status (scans, plant
//! time, link, interlocks active, energy so far) at most once a second.
//!
//! The scan only pushes `Copy` events into a bounded queue and stores a few atomics; this
//! thread formats, allocates and prints. It ends when the scanner's monitor is dropped
//! (the queue closes) after logging what is still queued. Nothing here panics.

use std::io::{IsTerminal as _, Write as _};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use runtime::control::Controller;
use runtime::events::{self, Describer, LiveStatus, Monitor, Received, Severity, Status};
use runtime::io_map::IoMap;
use runtime::scan::{RunReport, Scanner};
use runtime::transport::Transport;
use tracing_subscriber::filter::{LevelFilter, Targets};
use tracing_subscriber::layer::SubscriberExt as _;
use tracing_subscriber::util::SubscriberInitExt as _;

/// Events the queue holds before the scan drops (and counts) new ones.
const QUEUE_CAPACITY: usize = 1024;

/// The status line's period.
const STATUS_PERIOD: Duration = Duration::from_secs(1);

/// Whether `run` may draw a status line: stderr is a terminal and the user did not ask for
/// quiet.
pub fn status_line_wanted(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// Log to stderr through `tracing` (colours only on a terminal): ecoscan's events from
/// INFO up, the OPC UA stack's (targets `opcua*`) errors only, or what `RUST_LOG` asks in
/// `target=level,...` form (e.g. `RUST_LOG=info,opcua_server=debug`).
pub fn init_logging() {
    let filter = match std::env::var("RUST_LOG") {
        Ok(asked) => asked.parse::<Targets>().unwrap_or_else(|e| {
            eprintln!("warning: RUST_LOG={asked}: {e}; logging the default");
            default_filter()
        }),
        Err(_) => default_filter(),
    };
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .with_max_level(tracing::Level::TRACE)
        .finish()
        .with(filter)
        .try_init();
}

/// ecoscan's INFO and up; of the OPC UA stack errors only (its start-up lines and the
/// warnings about the application certificate an unencrypted endpoint does not need would
/// crowd the run's own lines), and nothing of the two modules that report that missing
/// certificate as an error: the certificate store at start, the secure channel at each
/// client's connection (ecoscan serves SecurityPolicy None only: no certificate is used).
fn default_filter() -> Targets {
    Targets::new()
        .with_default(LevelFilter::INFO)
        .with_target("opcua", LevelFilter::ERROR)
        .with_target("opcua_crypto::certificate_store", LevelFilter::OFF)
        .with_target("opcua_core::comms::secure_channel", LevelFilter::OFF)
}

/// Run `scanner` with its events logged by a thread of this module (and the status line
/// when `status_line`); returns its report once every event is logged.
pub fn run_with_events<C: Controller, T: Transport + ?Sized>(
    scanner: &mut Scanner<C>,
    map: &IoMap,
    transports: &mut [&mut T],
    stop: &std::sync::atomic::AtomicBool,
    status_line: bool,
) -> anyhow::Result<RunReport> {
    let (sender, receiver) = events::channel(QUEUE_CAPACITY);
    let live = Arc::new(LiveStatus::default());
    let describer = Describer::new(map.clone(), scanner.image().plan().clone());
    let thread_live = Arc::clone(&live);
    let names: Vec<String> = map.devices().iter().map(|d| d.name.clone()).collect();
    let log: JoinHandle<()> = std::thread::Builder::new()
        .name("event-log".to_owned())
        .spawn(move || log_events(&receiver, &describer, &thread_live, &names, status_line))
        .context("cannot start the event log thread")?;
    scanner.attach_monitor(Monitor::new(sender, live));
    let report = scanner.run_devices(transports, stop);
    // Dropping the monitor closes the queue: the thread logs what is left and ends.
    drop(scanner.detach_monitor());
    if log.join().is_err() {
        eprintln!("warning: the event log thread panicked; events may be missing");
    }
    Ok(report)
}

fn log_events(
    receiver: &events::EventReceiver,
    describer: &Describer,
    live: &LiveStatus,
    names: &[String],
    status_line: bool,
) {
    let mut shown = false;
    let mut next_status = Instant::now() + STATUS_PERIOD;
    loop {
        let wait = next_status.saturating_duration_since(Instant::now());
        match receiver.next(wait) {
            Received::Event(event) => {
                if shown {
                    clear_status();
                    shown = false;
                }
                let (severity, text) = describer.describe(&event);
                match severity {
                    Severity::Info => tracing::info!("{text}"),
                    Severity::Warning => tracing::warn!("{text}"),
                    Severity::Error => tracing::error!("{text}"),
                }
            }
            Received::Timeout => {
                next_status = Instant::now() + STATUS_PERIOD;
                if status_line {
                    draw_status(&live.read(), names);
                    shown = true;
                }
            }
            Received::Closed => break,
        }
    }
    if shown {
        clear_status();
    }
}

/// One status line, e.g. `scan 1200 · 12.0 s plant · link up · interlocks active 1 · 1.234 kJ`;
/// with several devices each device's link by its name (`names`, map order), e.g.
/// `links module_1 up, module_2 LOST`.
fn status_text(s: &Status, names: &[String]) -> String {
    let link = if names.len() > 1 {
        let links: Vec<String> = names
            .iter()
            .zip(s.links)
            .map(|(name, link)| format!("{name} {}", link.name()))
            .collect();
        format!("links {}", links.join(", "))
    } else {
        format!("link {}", s.link().name())
    };
    let mut text = format!(
        "scan {} · {:.1} s plant · {link} · interlocks active {} · {:.3} kJ",
        s.scans, s.plant_time_s, s.interlocks_active, s.energy_kj
    );
    if s.failed_scans > 0 {
        text.push_str(&format!(" · {} scans with failed requests", s.failed_scans));
    }
    if s.events_dropped > 0 {
        text.push_str(&format!(" · {} events dropped", s.events_dropped));
    }
    text
}

fn draw_status(s: &Status, names: &[String]) {
    let mut err = std::io::stderr().lock();
    // Best effort: a status line that cannot be drawn is not worth stopping for.
    let _ = write!(err, "\r\x1b[2K{}", status_text(s, names));
    let _ = err.flush();
}

fn clear_status() {
    let mut err = std::io::stderr().lock();
    let _ = write!(err, "\r\x1b[2K");
    let _ = err.flush();
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::events::LinkState;
    use runtime::io_map::MAX_DEVICES;

    fn status(links: &[LinkState]) -> Status {
        let mut all = [LinkState::Unknown; MAX_DEVICES];
        all[..links.len()].copy_from_slice(links);
        Status {
            scans: 1200,
            plant_time_s: 12.0,
            links: all,
            devices: links.len(),
            interlocks_active: 2,
            energy_kj: 1.2346,
            failed_scans: 3,
            events_dropped: 0,
        }
    }

    #[test]
    fn the_status_line_names_what_matters() {
        let s = status(&[LinkState::Lost]);
        assert_eq!(
            status_text(&s, &["device".to_owned()]),
            "scan 1200 · 12.0 s plant · link LOST · interlocks active 2 · 1.235 kJ · 3 scans with failed requests"
        );
    }

    #[test]
    fn the_status_line_names_each_devices_link() {
        let s = status(&[LinkState::Up, LinkState::Lost, LinkState::Up]);
        let names = ["module_1", "module_2", "module_3"].map(str::to_owned);
        assert_eq!(
            status_text(&s, &names),
            "scan 1200 · 12.0 s plant · links module_1 up, module_2 LOST, module_3 up · interlocks active 2 · 1.235 kJ · 3 scans with failed requests"
        );
    }
}
