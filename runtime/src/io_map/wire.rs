//! What a validated map configures in the wire layer below it: the Modbus TCP client's
//! settings from `[device]` ([`TcpConfig::from_device`]) and an in-memory bank sized for the
//! map's signals ([`MemoryBank::for_map`]).
//!
//! They live here, not in [`crate::transport`], so that the transports know nothing of the
//! map: the dependency points from the configuration down to the wire. Nothing here panics.

use std::time::Duration;

use super::{Device, IoMap};
use crate::modbus::Table;
use crate::transport::{MemoryBank, TcpConfig};

impl TcpConfig {
    /// The configuration of a map's `[device]` section.
    pub fn from_device(device: &Device) -> Self {
        TcpConfig {
            addr: device.socket_addr(),
            unit_id: device.unit_id,
            timeout: Duration::from_millis(u64::from(device.timeout_ms)),
            reconnect_base: Duration::from_millis(u64::from(device.reconnect_base_ms)),
            reconnect_cap: Duration::from_millis(u64::from(device.reconnect_cap_ms)),
        }
    }
}

impl MemoryBank {
    /// A bank just large enough for every signal of `map`: each table up to the end of its
    /// last signal's span.
    pub fn for_map(map: &IoMap) -> Self {
        let len = |table: Table| {
            map.signals()
                .iter()
                .filter(|s| s.table == table)
                .map(|s| s.span().end as usize)
                .max()
                .unwrap_or(0)
        };
        MemoryBank::new(
            len(Table::Coil),
            len(Table::DiscreteInput),
            len(Table::InputRegister),
            len(Table::HoldingRegister),
        )
    }
}
