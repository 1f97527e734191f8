//! Soft-PLC runtime (skeleton; see issue 4).
#![deny(unsafe_code)]
#![deny(missing_docs)]

pub mod control;
pub mod episode;
pub mod fsio;
pub mod image;
pub mod io_map;
pub mod modbus;
pub mod os;
pub mod plan;
pub mod retain;
pub mod scan;
pub mod stats;
pub mod timing;
pub mod transport;
