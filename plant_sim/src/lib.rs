//! Simulator of the laboratory bulk-good testbed (reference paper section 5), served as a
//! Modbus TCP device ([`server`]) or as one device per module ([`modules`]).
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod clock;
pub mod device;
pub mod layout;
pub mod modules;
pub mod params;
pub mod plant;
pub mod scenario;
pub mod server;

pub use layout::device_manual_table;
