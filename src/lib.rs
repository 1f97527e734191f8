//! The `ecoscan` package's library half: what the CLI (`src/main.rs`) wires together, shared
//! with the end-to-end tests in `tests/`.
//!
//! - [`cosim`]: the simulator's in-process device as a runtime transport (co-simulation
//!   without sockets, same decoding, control program and interlocks as over TCP).
//! - [`eval`]: the evaluation of runs: energy limits, stock valuation, window statistics;
//!   the one place the figures of `ecoscan train` and the demo are computed.
//! - [`plot`]: pictures through plotters (SVG and PNG, written atomically), the bundled
//!   font and the shared chart frame.
//! - [`train`]: `ecoscan train`: co-simulated learning of every controller on many seeds,
//!   `episodes.csv`, `summary.json`'s figures and paper fig. 4–6.
//!
//! Data flow of a training run: [`train::jobs`] runs each (controller, seed) through the
//! runtime's scanner on a [`cosim::InProcess`] device ([`train::sim`]), samples the plant's
//! stock at each episode end, and turns episodes into lines with [`eval`]'s stock
//! valuation; [`train::summary`] reduces them over the evaluation window with [`eval`]'s
//! statistics and limits; [`train::plot`] draws them with [`plot`]. The CLI writes the
//! results (every file through `runtime::fsio::write_atomic`).
//!
//! The CLI's command modules (`src/cmd_*.rs`, `src/demo/`) are leaves: what they share lives
//! in `src/cli_support.rs` or here.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod cosim;
pub mod eval;
pub mod plot;
pub mod train;
