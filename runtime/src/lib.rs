//! `runtime`: the soft-PLC. It reads and writes a Modbus TCP device through an I/O map, runs
//! the control program (controllers, pump sequences, interlocks) in a fixed-period scan, and
//! accounts the run from the device's own meters.
//!
//! Modules, from the wire up:
//!
//! - [`modbus`]: the Modbus spec itself (tables, function and exception codes, quantity
//!   limits, 0-based addresses and the 1-based notation), the leaf under everything below.
//! - [`transport`]: block reads and writes of one Modbus table, over TCP ([`transport::ModbusTcp`],
//!   bounded timeouts, reconnect with capped backoff) or an in-memory register bank.
//! - [`io_map`]: `io_map.toml`, every signal by name (table, address, type, scale, access)
//!   and the plant's constants (`[plant]`, [`io_map::PlantConstants`]), validated with
//!   file:line:key errors.
//! - [`plan`]: the map's signals coalesced into the fewest requests per scan, within the
//!   Modbus spec's quantity limits, per device (a map may declare several).
//! - [`image`]: the I/O image, a tag (value, raw, quality, time) per signal, exchanged
//!   through the plan.
//! - [`process`]: the control program's process image, described once: every signal it
//!   requires, can use or only reports; decoding of the image into
//!   [`process::ProcessInputs`] and typed output handles; which energy and air meters a map
//!   has ([`process::metering`]); an optional signal never good for an episode read as
//!   unmapped from then on ([`process::Fallback`]).
//! - [`episode`]: the run's account from the device's energy meters and the volumes the
//!   control program measured (run totals, episodes of 15 s of plant time) and the reward of
//!   eq. 35.
//! - [`control`]: the control program as pure logic over the process inputs: controllers
//!   ([`control::ControllerKind`]), pump sequences, interlocks, feedback monitoring
//!   ([`control::discrepancy`]: actuators that do not obey their command), eq. 35's volume
//!   terms and the pump cycles measured from the sensors ([`control::volumes`],
//!   [`control::PumpCycle`]).
//! - [`metering`]: the split of a module meter between the drives it serves (and, re-exported,
//!   the map's metering).
//! - [`report`]: what a run reports ([`report::RunReport`], the safe state, the plant-clock
//!   fault): plain data below both `events` and `scan`.
//! - [`events`]: the run's changes of state (link lost and restored, connection attempts,
//!   refused requests, the device's watchdog, interlocks' first trips, discrepancy alarms,
//!   the safe state) as `Copy` events in a bounded queue to a thread outside the scan, and a
//!   live status; what makes a finished run a failure.
//! - [`snapshot`]: the scan's live state (tags, devices, interlocks, controller, scan
//!   statistics) published at the end of every scan into an all-atomic seqlock that other
//!   threads (an OPC UA server) read without making the scan wait.
//! - [`scan`]: the scan loop and its clocks (realtime, lockstep, virtual), ending in the safe
//!   state; which clock a device runs (read from its status word at start) and the device's
//!   plant clock against the steps it confirmed.
//! - [`timing`] (absolute deadlines, wake-up strategies, real-time settings), [`os`] (the
//!   Linux calls behind them, the crate's only `unsafe`), [`stats`] (allocation-free
//!   histograms of the scan's phases).
//! - [`retain`]: the retain file that keeps a learner's weights across runs; [`fsio`]: the
//!   one atomic file write (temp file, fsync, rename, fsync of the directory).
//!
//! One scan ([`scan::Scanner::scan`]), data flow:
//!
//! ```text
//! deadline (timing) -> [stepping clock: write `step`] -> read requests (plan, transport)
//!   -> image: tags with quality -> process::Binding::decode -> ProcessInputs
//!   -> [comm lost (every device): ProcessInputs::distrust; one of several: its tags only]
//!   -> [metered per module: metering::ModuleSplit, the pumps' shares of their modules]
//!   -> control::ControlProgram: controller every K scans -> sequence -> interlocks
//!   -> Commands -> typed outputs + heartbeat -> write requests -> device
//!   (and: energy meters + control::volumes estimates -> episode::EpisodeAccount -> episode
//!   records, RunReport)
//! ```
//!
//! Guarantees: a scan allocates nothing, logs nothing and never panics on outside input;
//! logic never reads the wall clock (plant time is the scan count, or in a run that steps the
//! device the count of steps it confirmed, times the plant cycle).
//! Everything a run needs is allocated when its [`scan::Scanner`] is built.
#![deny(unsafe_code)]
#![deny(missing_docs)]

pub mod control;
pub mod episode;
pub mod events;
pub mod fsio;
pub mod image;
pub mod io_map;
pub mod metering;
pub mod modbus;
pub mod os;
pub mod plan;
pub mod process;
pub mod report;
pub mod retain;
pub mod scan;
pub mod snapshot;
pub mod stats;
pub mod timing;
pub mod transport;
