//! `ecoscan map check|table FILE`: validate an io_map.toml, or print the register table an
//! engineer hands to a PLC programmer (text, or CSV for PLC tooling). `ecoscan map signals`:
//! the signals the control program reads and writes, with their class, from the one
//! description ([`runtime::process::SIGNALS`]).

use std::path::PathBuf;

use anyhow::anyhow;
use clap::Subcommand;
use runtime::io_map::{IoMap, plant_listing, register_table, register_table_csv};
use runtime::process::{Binding, Class, SIGNALS, SignalKind, SignalSpec};

/// Subcommands of `ecoscan map`.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// Validate FILE against the schema and the control program's needs; exit non-zero
    /// with every error (file, line, key) when it is not valid, else print how it meters
    /// energy and air, the plant the control program will know (`[plant]`, defaults
    /// filled in, with units) and its signals by class: each optional one mapped with what
    /// it adds, or unmapped with what the program does without it.
    Check {
        /// The io_map.toml to check.
        file: PathBuf,
    },
    /// Print the register table of FILE (0-based protocol address and 1-based notation).
    Table {
        /// The io_map.toml to print.
        file: PathBuf,
        /// Print CSV instead of an aligned text table.
        #[arg(long)]
        csv: bool,
    },
    /// List the signals the control program knows by name: required (a map without them
    /// is refused), optional (used when mapped), reported (evaluation only) and lockstep
    /// (required by the stepping clocks), with what the map must declare for each.
    Signals,
}

/// Run `ecoscan map ...`.
pub fn run(cmd: MapCommand) -> anyhow::Result<()> {
    match cmd {
        MapCommand::Check { file } => {
            let map = load(&file)?;
            // Binding checks what loading cannot: the metering set, and the kind and
            // direction of every optional signal that is mapped.
            let binding = Binding::bind(&map, false).map_err(|e| anyhow!("{e}"))?;
            if let [device] = map.devices() {
                println!(
                    "{}: ok, {} signals, device {}",
                    map.file(),
                    map.len(),
                    device.socket_addr()
                );
            } else {
                println!(
                    "{}: ok, {} signals, {} devices",
                    map.file(),
                    map.len(),
                    map.devices().len()
                );
                for (id, d) in map.device_ids().zip(map.devices()) {
                    let signals = map.signals().iter().filter(|s| s.device == id).count();
                    println!(
                        "device \"{}\": {} unit {}, {signals} signals",
                        d.name,
                        d.socket_addr(),
                        d.unit_id
                    );
                }
            }
            println!("metering: {}", binding.metering());
            print!("{}", plant_listing(map.plant()));
            for line in resolution_lines(&map) {
                println!("{line}");
            }
            print!("{}", class_listing(&map));
        }
        MapCommand::Table { file, csv } => {
            let map = load(&file)?;
            if csv {
                print!("{}", register_table_csv(&map));
            } else {
                print!("{}", register_table(&map));
            }
        }
        MapCommand::Signals => print!("{}", signal_table()),
    }
    Ok(())
}

/// [`SIGNALS`] as an aligned table, by class (required, optional, reported, lockstep), in
/// description order within a class: class, io_map name, what the map must declare, the
/// program's access, the doc.
pub fn signal_table() -> String {
    const CLASSES: [Class; 4] = [
        Class::Required,
        Class::Optional,
        Class::Reported,
        Class::Lockstep,
    ];
    let rows: Vec<[String; 5]> = CLASSES
        .iter()
        .flat_map(|&class| SIGNALS.iter().filter(move |s| s.class == class))
        .map(|s| {
            let declare = match s.kind {
                SignalKind::Bit => "bool".to_owned(),
                SignalKind::Number => "number".to_owned(),
                SignalKind::Counter => "int or f32 counter".to_owned(),
                SignalKind::StatusBit(n) => format!("number (bit {n} used)"),
            };
            [
                s.class.name().to_owned(),
                s.name.to_owned(),
                declare,
                s.access.name().to_owned(),
                s.doc().split_whitespace().collect::<Vec<_>>().join(" "),
            ]
        })
        .collect();
    let header = ["class", "signal", "map declares", "access", "meaning"];
    let mut widths = header.map(str::len);
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: [&str; 5]| {
        let mut l = String::new();
        for (i, cell) in cells.iter().enumerate() {
            if i > 0 {
                l.push_str("  ");
            }
            l.push_str(cell);
            l.extend(std::iter::repeat_n(' ', widths[i] - cell.chars().count()));
        }
        format!("{}\n", l.trim_end())
    };
    let mut out = line(header);
    out.push_str(&line(
        widths.map(|w| "-".repeat(w)).each_ref().map(String::as_str),
    ));
    for row in &rows {
        out.push_str(&line(row.each_ref().map(String::as_str)));
    }
    out
}

/// What the control program gets from `map`, by class: the required signals (all there,
/// or the map was refused), each optional signal mapped with what it adds and each unmapped
/// with what the program does without it, the reported (evaluation only) and lockstep
/// signals mapped and not.
pub fn class_listing(map: &IoMap) -> String {
    let mapped = |s: &&SignalSpec| map.signal(s.name).is_some();
    let of = |class: Class| SIGNALS.iter().filter(move |s| s.class == class);
    let names = |class: Class, want: bool| {
        let list: Vec<&str> = of(class)
            .filter(|s| mapped(s) == want)
            .map(|s| s.name)
            .collect();
        if list.is_empty() {
            "none".to_owned()
        } else {
            list.join(", ")
        }
    };
    let one_line = |text: &str| text.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut out = String::from("\nsignals of the control program:\n");
    out.push_str(&format!(
        "required: {} of {} mapped (a map without one is refused)\n",
        of(Class::Required).filter(mapped).count(),
        of(Class::Required).count()
    ));
    let optional: Vec<&SignalSpec> = of(Class::Optional).collect();
    let width = optional.iter().map(|s| s.name.len()).max().unwrap_or(0);
    for (want, heading) in [
        (true, "optional, mapped (what each adds):"),
        (
            false,
            "optional, not mapped (what the program does without it):",
        ),
    ] {
        out.push_str(heading);
        out.push('\n');
        let rows: Vec<_> = optional.iter().filter(|s| mapped(s) == want).collect();
        if rows.is_empty() {
            out.push_str("  none\n");
        }
        for s in rows {
            let text = if want {
                s.adds()
            } else {
                s.without().unwrap_or(
                    "a member of a counter group: the group's metering above says what is done without it",
                )
            };
            out.push_str(&format!("  {:width$}  {}\n", s.name, one_line(text)));
        }
    }
    out.push_str(&format!(
        "reported (evaluation only, never a reason to distrust a scan): mapped {}; not mapped {}\n",
        names(Class::Reported, true),
        names(Class::Reported, false)
    ));
    out.push_str(&format!(
        "lockstep (needed by --clock lockstep): mapped {}; not mapped {}\n",
        names(Class::Lockstep, true),
        names(Class::Lockstep, false)
    ));
    out.push_str(
        "a mapped optional signal not good for a whole episode is read as unmapped for the rest of the run, and reported\n",
    );
    out
}

/// One line per absolute `f32` counter: its resolution at full scale, a warning when that
/// is coarser than one count ([`runtime::io_map::FloatResolution`]).
pub fn resolution_lines(map: &IoMap) -> Vec<String> {
    map.signals()
        .iter()
        .filter_map(|s| Some((s, s.float_resolution()?)))
        .map(|(s, r)| {
            let u = &s.unit;
            let head = format!(
                "signal \"{}\": absolute f32 counter: resolution {} {u} at full scale {} {u}",
                s.name, r.step, r.full_scale
            );
            if r.coarse() {
                format!(
                    "warning: {head}, coarser than one count ({} {u}): an f32 holds every count only up to 2^24 counts ({} {u}); rescale the meter or map it as an integer counter",
                    r.bound, r.exact_up_to
                )
            } else {
                head
            }
        })
        .collect()
}

/// Load and validate a map with every signal the control program needs.
pub fn load(file: &PathBuf) -> anyhow::Result<IoMap> {
    IoMap::load(file, runtime::process::required_signals(false))
        .map_err(|errors| anyhow!("{errors}"))
}
