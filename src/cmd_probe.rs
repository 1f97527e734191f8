//! `ecoscan probe`: read every signal of an io_map.toml once from a live device and show it.
//!
//! For commissioning: before the scan loop ever writes an output, an engineer sees each
//! mapped signal as the device answers it — name, table, 0-based protocol address and 1-based
//! notation (Modbus Application Protocol Specification V1.1b3 section 4.4), raw value,
//! engineering value (raw × scale + offset, the runtime's own decoding:
//! [`runtime::image::decode_registers`]), unit, quality, and the response time.
//!
//! Every signal is read on its own, outputs too (coils with FC 1, holding registers with
//! FC 3: the values the device holds now), so a refusal is attributed to exactly one signal.
//! Nothing is ever written. Then the scan's own coalesced input reads ([`Image`] and its
//! plan) are made once: a device that answers every signal but refuses a read that bridges
//! unmapped addresses (`[device] max_gap`) fails here, not in the scan.
//!
//! Quality is the image's: Good; Bad (the device answered with an exception, or the value is
//! not finite or outside the signal's `min`/`max`); CommLost (no answer: refused connection,
//! timeout, I/O error). A signal whose exchange failed for lack of communication is retried
//! once after a reconnect. The exit status is non-zero when any signal is not Good, and the
//! error names every such signal with the reason. `--watch` repeats until Ctrl-C.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context as _, anyhow, bail};
use clap::Args;
use runtime::image::{Image, Quality, decode_registers};
use runtime::io_map::{DataType, DeviceId, IoMap, Signal, Table};
use runtime::timing;
use runtime::transport::{
    BitTable, Link, ModbusTcp, RegisterTable, TcpConfig, Transport, TransportError,
};

use crate::cli_support::{DeviceAddr, set_device_addrs, stop_on_shutdown_signal};

/// Arguments of `ecoscan probe`.
#[derive(Debug, Args)]
pub struct ProbeArgs {
    /// The I/O map.
    #[arg(long, default_value = "io_map.toml")]
    map: PathBuf,
    /// Override a device's host and port: HOST:PORT for a map of one device, NAME=HOST:PORT
    /// for the device of that name (repeatable).
    #[arg(long)]
    device: Vec<DeviceAddr>,
    /// Bound of each exchange (ms); default: the map's [device] timeout_ms.
    #[arg(long)]
    timeout_ms: Option<u32>,
    /// Repeat every --interval-ms until Ctrl-C (the exit status is the last pass's).
    #[arg(long)]
    watch: bool,
    /// Print one JSON object per pass (signals with raw, words, value, quality, error)
    /// instead of the table.
    #[arg(long)]
    json: bool,
    /// Refresh period of --watch (ms).
    #[arg(long, default_value_t = 1000)]
    interval_ms: u64,
}

/// One signal as read.
#[derive(Debug, Clone)]
struct Reading {
    raw: String,
    value: String,
    quality: Quality,
    why: Option<String>,
    time_us: f64,
    /// Raw value and the words read, when the device answered.
    answer: Option<(u32, Vec<u16>, f64)>,
}

/// One signal in `--json` output.
#[derive(Debug, serde::Serialize)]
struct JsonSignal<'a> {
    name: &'a str,
    table: &'a str,
    address: u16,
    notation: String,
    #[serde(rename = "type")]
    data_type: &'a str,
    access: &'a str,
    raw: Option<u32>,
    words: Option<&'a [u16]>,
    value: Option<f64>,
    unit: &'a str,
    quality: &'static str,
    error: Option<&'a str>,
    time_us: f64,
}

/// One pass in `--json` output.
#[derive(Debug, serde::Serialize)]
struct JsonPass<'a> {
    file: &'a str,
    device_name: &'a str,
    device: String,
    unit_id: u8,
    timeout_ms: u128,
    link_error: Option<&'a str>,
    plan_reads: usize,
    plan_error: Option<String>,
    signals: Vec<JsonSignal<'a>>,
}

fn quality_name(q: Quality) -> &'static str {
    match q {
        Quality::Good => "good",
        Quality::Stale => "stale",
        Quality::Bad => "bad",
        Quality::CommLost => "comm-lost",
    }
}

fn raw_text(signal: &Signal, raw: u32, words: &[u16]) -> String {
    let hex: Vec<String> = words.iter().map(|w| format!("0x{w:04x}")).collect();
    let value = match signal.data_type {
        DataType::Bool if signal.table.is_bit() => return raw.to_string(),
        // A bit of a register: the bit, then the register it was taken from.
        DataType::Bool => raw.to_string(),
        DataType::I16 => (raw as u16 as i16).to_string(),
        DataType::I32 => (raw as i32).to_string(),
        DataType::F32 => f32::from_bits(raw).to_string(),
        DataType::U16 | DataType::U32 => raw.to_string(),
    };
    format!("{value} [{}]", hex.join(" "))
}

/// Read one signal (one request), retrying once after a reconnect on a comm failure.
fn read_signal(transport: &mut ModbusTcp, signal: &Signal) -> Reading {
    let mut attempt = 0;
    loop {
        attempt += 1;
        transport.poll_reconnect(timing::now_ns());
        let t0 = Instant::now();
        let mut words = [0u16; 2];
        let width = usize::from(signal.data_type.width());
        let result = match signal.table {
            Table::Coil | Table::DiscreteInput => {
                let table = if signal.table == Table::Coil {
                    BitTable::Coil
                } else {
                    BitTable::DiscreteInput
                };
                let mut bit = [false];
                transport
                    .read_bits(table, signal.address, &mut bit)
                    .map(|()| {
                        let raw = u32::from(bit[0]);
                        (raw, f64::from(raw), Quality::Good)
                    })
            }
            Table::InputRegister | Table::HoldingRegister => {
                let table = if signal.table == Table::InputRegister {
                    RegisterTable::InputRegister
                } else {
                    RegisterTable::HoldingRegister
                };
                transport
                    .read_registers(table, signal.address, &mut words[..width])
                    .map(|()| {
                        let d = decode_registers(signal, &words[..width]);
                        (d.raw, d.value, d.quality)
                    })
            }
        };
        let time_us = t0.elapsed().as_secs_f64() * 1e6;
        match result {
            Ok((raw, value, quality)) => {
                let why = (!quality.is_good()).then(|| {
                    if value.is_finite() {
                        format!(
                            "value {} outside the declared range {}..{}",
                            signal.display_value(value),
                            signal.min.map_or(String::new(), |v| v.to_string()),
                            signal.max.map_or(String::new(), |v| v.to_string())
                        )
                    } else {
                        "not a finite number".to_owned()
                    }
                });
                return Reading {
                    raw: raw_text(signal, raw, &words[..width.min(2)]),
                    value: if signal.data_type == DataType::Bool {
                        (raw != 0).to_string()
                    } else {
                        signal.display_value(value)
                    },
                    quality,
                    why,
                    time_us,
                    answer: Some((
                        raw,
                        if signal.table.is_bit() {
                            Vec::new()
                        } else {
                            words[..width.min(2)].to_vec()
                        },
                        value,
                    )),
                };
            }
            Err(e) if e.is_comm_failure() && attempt < 2 => continue,
            Err(e) => {
                return Reading {
                    raw: "-".into(),
                    value: "-".into(),
                    quality: match e {
                        TransportError::Exception { .. }
                        | TransportError::InvalidRequest { .. } => Quality::Bad,
                        _ => Quality::CommLost,
                    },
                    why: Some(e.to_string()),
                    time_us,
                    answer: None,
                };
            }
        }
    }
}

/// Run `ecoscan probe`.
pub fn run(args: ProbeArgs) -> anyhow::Result<()> {
    let mut map = IoMap::load(&args.map, &[]).map_err(|errors| anyhow!("{errors}"))?;
    set_device_addrs(&mut map, &args.device)?;
    if args.timeout_ms == Some(0) {
        bail!("--timeout-ms must be at least 1");
    }
    // Each device of the map on its own connection, probed in map order.
    let mut devices = Vec::new();
    for id in map.device_ids() {
        let Some(device) = map.device_by_id(id) else {
            continue;
        };
        let mut tcp = TcpConfig::from_device(device);
        if let Some(ms) = args.timeout_ms {
            tcp.timeout = Duration::from_millis(u64::from(ms));
        }
        let transport = ModbusTcp::new(tcp).context("cannot start the Modbus TCP client")?;
        devices.push((id, tcp, transport));
    }
    let stop = Arc::new(AtomicBool::new(false));
    if args.watch {
        // Ends `--watch` after the current pass.
        stop_on_shutdown_signal(Arc::clone(&stop));
    }
    let mut image = Image::new(&map, &[]).map_err(|e| anyhow!("{}: {e}", map.file()))?;
    loop {
        let started = Instant::now();
        let mut errors = Vec::new();
        for (device, tcp, transport) in &mut devices {
            if let Err(e) = probe_once(&map, *device, transport, &mut image, tcp, &args) {
                errors.push(format!("{e:#}"));
            }
        }
        let result = match errors.len() {
            0 => Ok(()),
            _ => Err(anyhow!("{}", errors.join("\n"))),
        };
        if !args.watch {
            return result;
        }
        // Watching: report each pass's failures on stderr (stdout stays one table or one
        // JSON object per pass) and end, on Ctrl-C, with the last pass's verdict.
        if let Err(e) = &result {
            eprintln!("{e:#}");
        }
        let next = started + Duration::from_millis(args.interval_ms.max(50));
        while Instant::now() < next && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20));
        }
        if stop.load(Ordering::Relaxed) {
            return result;
        }
    }
}

/// One pass over `device`'s signals: print the table, return an error naming every signal
/// that is not Good (and the device, when the map has several).
fn probe_once(
    map: &IoMap,
    device: DeviceId,
    transport: &mut ModbusTcp,
    image: &mut Image,
    tcp: &TcpConfig,
    args: &ProbeArgs,
) -> anyhow::Result<()> {
    let watch = args.watch;
    use std::io::IsTerminal as _;
    // Why the link is down, in the OS's words (the transport only knows that it is).
    let link_error = match transport.poll_reconnect(timing::now_ns()) {
        Link::Down { .. } => Some(
            match std::net::TcpStream::connect_timeout(&tcp.addr, tcp.timeout) {
                Err(e) => format!("cannot connect to {}: {e}", tcp.addr),
                Ok(_) => format!(
                    "{} accepts connections but the client could not connect",
                    tcp.addr
                ),
            },
        ),
        Link::Up | Link::Reconnected => None,
    };
    let several = map.devices().len() > 1;
    let (name, max_gap) = map
        .device_by_id(device)
        .map_or(("", 0), |d| (d.name.as_str(), d.max_gap));
    let mut order: Vec<&Signal> = map
        .signals()
        .iter()
        .filter(|s| s.device == device)
        .collect();
    order.sort_by_key(|s| (s.table, s.address));
    let readings: Vec<(&Signal, Reading)> = order
        .iter()
        .map(|s| (*s, read_signal(transport, s)))
        .collect();
    let header = [
        "name", "table", "address", "notation", "type", "raw", "value", "unit", "quality", "us",
    ];
    let rows: Vec<[String; 10]> = readings
        .iter()
        .map(|(s, r)| {
            [
                s.name.clone(),
                s.table.name().to_owned(),
                s.address.to_string(),
                s.notation(),
                s.data_type.name().to_owned(),
                r.raw.clone(),
                r.value.clone(),
                s.unit.clone(),
                quality_name(r.quality).to_owned(),
                format!("{:.0}", r.time_us),
            ]
        })
        .collect();
    let mut widths = header.map(str::len);
    for row in &rows {
        for (w, c) in widths.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let right = [
        false, false, true, true, false, true, true, false, false, true,
    ];
    let line = |cells: &[&str]| {
        let mut l = String::new();
        for (i, c) in cells.iter().enumerate() {
            if i > 0 {
                l.push_str("  ");
            }
            let pad = widths[i].saturating_sub(c.chars().count());
            if right[i] {
                l.push_str(&" ".repeat(pad));
                l.push_str(c);
            } else {
                l.push_str(c);
                l.push_str(&" ".repeat(pad));
            }
        }
        l.trim_end().to_owned()
    };
    let mut out = String::new();
    if watch && std::io::stdout().is_terminal() {
        out.push_str("\x1b[2J\x1b[H");
    }
    out.push_str(&format!(
        "{}: device {}{} unit {}, timeout {} ms, {} signals\n",
        map.file(),
        if several {
            format!("{name} ")
        } else {
            String::new()
        },
        tcp.addr,
        tcp.unit_id,
        tcp.timeout.as_millis(),
        order.len()
    ));
    out.push_str(&line(&header));
    out.push('\n');
    for row in &rows {
        out.push_str(&line(&row.iter().map(String::as_str).collect::<Vec<_>>()));
        out.push('\n');
    }
    // The scan's own coalesced input reads, once.
    let plan_reads = image
        .plan()
        .reads()
        .iter()
        .filter(|r| r.device == device)
        .count();
    let report = image.read_device(device, transport, timing::now_ns());
    let plan_error = report.first_error;
    match plan_error {
        None => out.push_str(&format!(
            "scan plan: {plan_reads} coalesced read requests answered (max_gap {max_gap})\n"
        )),
        Some(e) => out.push_str(&format!(
            "scan plan: {} of {plan_reads} coalesced read requests failed: {e}\n",
            report.failed
        )),
    }
    if let Some(e) = &link_error {
        out.push_str(&format!("link: {e}\n"));
    }
    if args.json {
        let pass = JsonPass {
            file: map.file(),
            device_name: name,
            device: tcp.addr.to_string(),
            unit_id: tcp.unit_id,
            timeout_ms: tcp.timeout.as_millis(),
            link_error: link_error.as_deref(),
            plan_reads,
            plan_error: plan_error.map(|e| e.to_string()),
            signals: readings
                .iter()
                .map(|(s, r)| JsonSignal {
                    name: &s.name,
                    table: s.table.name(),
                    address: s.address,
                    notation: s.notation(),
                    data_type: s.data_type.name(),
                    access: s.access.name(),
                    raw: r.answer.as_ref().map(|a| a.0),
                    words: r.answer.as_ref().map(|a| a.1.as_slice()),
                    value: r.answer.as_ref().map(|a| a.2).filter(|v| v.is_finite()),
                    unit: &s.unit,
                    quality: quality_name(r.quality),
                    error: r.why.as_deref(),
                    time_us: r.time_us,
                })
                .collect(),
        };
        println!(
            "{}",
            serde_json::to_string(&pass).context("cannot encode the probe")?
        );
    } else {
        print!("{out}");
    }
    let failed: Vec<String> = readings
        .iter()
        .filter(|(_, r)| !r.quality.is_good())
        .map(|(s, r)| {
            format!(
                "{} ({} {}, {}): {}",
                s.name,
                s.table,
                s.address,
                s.notation(),
                match (&link_error, r.quality) {
                    (Some(link), Quality::CommLost) => link.as_str(),
                    _ => r.why.as_deref().unwrap_or("not good"),
                }
            )
        })
        .collect();
    let of_device = if several {
        format!("device {name}: ")
    } else {
        String::new()
    };
    if !failed.is_empty() {
        bail!(
            "{of_device}{} of {} signals cannot be read:\n  {}",
            failed.len(),
            readings.len(),
            failed.join("\n  ")
        );
    }
    if let Some(e) = plan_error {
        bail!(
            "{of_device}every signal reads, but the scan's coalesced reads fail ({e}); if the \
             device refuses reads of unmapped addresses, set [device] max_gap = 0 in {}",
            map.file()
        );
    }
    Ok(())
}
