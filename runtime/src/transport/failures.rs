//! Failed requests tallied by kind, for the run's summary: "the device is not there"
//! (connection refused, not connected), "the link broke" (reset, timeout), "the answer was
//! not an answer" (protocol mismatch, e.g. another unit id or transaction id, Modbus
//! Messaging on TCP/IP Implementation Guide V1.0b section 3.1.3) and "the device refused"
//! (exceptions by code, Modbus Application Protocol Specification V1.1b3 section 7).
//!
//! `Copy` and allocation-free: the I/O image counts every failed request of a scan in it.
//! Never panics.

use std::io;

use serde::Serialize;
use serde::ser::SerializeMap as _;

use super::{ExceptionCode, TransportError};

/// Exception codes counted one by one (0x01..=0x0F); any other code is counted at index 0.
const EXCEPTION_SLOTS: usize = 16;

/// Failed requests by kind. Serialized as an object of the non-zero kinds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FailureCounts {
    /// No answer within the timeout.
    pub timeouts: u64,
    /// The OS refused the connection (nothing listens at the address).
    pub connection_refused: u64,
    /// The connection was reset, aborted or closed by the device.
    pub connection_reset: u64,
    /// Any other I/O error.
    pub other_io: u64,
    /// The answer did not match the request (header, unit id, function or length).
    pub protocol_mismatches: u64,
    /// Not sent: the link was down (a reconnect was pending).
    pub not_connected: u64,
    /// Not sent: outside the spec's limits.
    pub invalid_requests: u64,
    /// Exception answers, by code (index 0: codes above 0x0F).
    exceptions: [u64; EXCEPTION_SLOTS],
}

impl FailureCounts {
    /// Count one failed request.
    pub fn record(&mut self, error: &TransportError) {
        let n = match *error {
            TransportError::Timeout { .. } => &mut self.timeouts,
            TransportError::Io { kind, .. } => match kind {
                io::ErrorKind::ConnectionRefused => &mut self.connection_refused,
                io::ErrorKind::ConnectionReset
                | io::ErrorKind::ConnectionAborted
                | io::ErrorKind::BrokenPipe
                | io::ErrorKind::UnexpectedEof => &mut self.connection_reset,
                _ => &mut self.other_io,
            },
            TransportError::Protocol { .. } => &mut self.protocol_mismatches,
            TransportError::Disconnected { .. } => &mut self.not_connected,
            TransportError::InvalidRequest { .. } => &mut self.invalid_requests,
            TransportError::Exception { code, .. } => {
                let slot = usize::from(code.code());
                let slot = if slot < EXCEPTION_SLOTS { slot } else { 0 };
                &mut self.exceptions[slot]
            }
        };
        *n += 1;
    }

    /// Exception answers with `code`.
    pub fn exceptions(&self, code: ExceptionCode) -> u64 {
        let slot = usize::from(code.code());
        self.exceptions[if slot < EXCEPTION_SLOTS { slot } else { 0 }]
    }

    /// Every failed request.
    pub fn total(&self) -> u64 {
        self.kinds().map(|(_, n)| n).sum()
    }

    /// The non-zero kinds with their counts, exceptions named by code
    /// (e.g. `"exception 0x02 IllegalDataAddress"`).
    pub fn kinds(&self) -> impl Iterator<Item = (KindName, u64)> + '_ {
        let plain = [
            ("timeout", self.timeouts),
            ("connection refused", self.connection_refused),
            ("connection reset", self.connection_reset),
            ("other I/O error", self.other_io),
            ("protocol mismatch", self.protocol_mismatches),
            ("not connected", self.not_connected),
            ("invalid request", self.invalid_requests),
        ]
        .into_iter()
        .map(|(name, n)| (KindName::Plain(name), n));
        let exceptions = self
            .exceptions
            .iter()
            .enumerate()
            .map(|(slot, &n)| (KindName::Exception(slot as u8), n));
        plain.chain(exceptions).filter(|&(_, n)| n > 0)
    }
}

/// The name of one kind of failure (see [`FailureCounts::kinds`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KindName {
    /// A kind without a code.
    Plain(&'static str),
    /// An exception; 0 stands for any code above 0x0F.
    Exception(u8),
}

impl core::fmt::Display for KindName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            KindName::Plain(name) => f.write_str(name),
            KindName::Exception(0) => f.write_str("exception above 0x0f"),
            KindName::Exception(code) => {
                write!(f, "exception {}", ExceptionCode::from_code(code))
            }
        }
    }
}

impl core::fmt::Display for FailureCounts {
    /// `"none"`, or e.g. `"1200 not connected, 2 connection refused"`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut first = true;
        for (kind, n) in self.kinds() {
            if !first {
                f.write_str(", ")?;
            }
            first = false;
            write!(f, "{n} {kind}")?;
        }
        if first {
            f.write_str("none")?;
        }
        Ok(())
    }
}

impl Serialize for FailureCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        for (kind, n) in self.kinds() {
            map.serialize_entry(&kind.to_string(), &n)?;
        }
        map.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::modbus::FunctionCode;

    #[test]
    fn every_kind_is_counted_and_named() {
        let f = FunctionCode::ReadInputRegisters;
        let mut c = FailureCounts::default();
        assert_eq!(c.to_string(), "none");
        c.record(&TransportError::Io {
            function: f,
            kind: io::ErrorKind::ConnectionRefused,
        });
        c.record(&TransportError::Disconnected { function: f });
        c.record(&TransportError::Disconnected { function: f });
        c.record(&TransportError::Exception {
            function: f,
            code: ExceptionCode::IllegalDataAddress,
        });
        c.record(&TransportError::Exception {
            function: f,
            code: ExceptionCode::Other(0x42),
        });
        assert_eq!(c.total(), 5);
        assert_eq!(c.exceptions(ExceptionCode::IllegalDataAddress), 1);
        assert_eq!(
            c.to_string(),
            "1 connection refused, 2 not connected, 1 exception above 0x0f, \
             1 exception 0x02 IllegalDataAddress"
        );
    }
}
