//! Transports: block reads and writes of one Modbus table at a time.
//!
//! A [`Transport`] is what the I/O image talks to: read a run of bits or registers, write a
//! run of coils or holding registers. Every call is synchronous and bounded: the scan is a
//! hard-real-time thread, so an implementation returns within its own timeout (for
//! [`ModbusTcp`], `[device] timeout_ms`) and never retries inside a call.
//!
//! Errors keep the device's answer apart from the wire's: [`TransportError::Exception`] is a
//! Modbus exception response (the device is there and refused, Modbus Application Protocol
//! Specification V1.1b3 section 7); every other variant means no valid answer arrived
//! ([`TransportError::is_comm_failure`]).
//!
//! Quantity limits (spec section 6, [`FunctionCode::checked_quantity`]): read coils / discrete
//! inputs 1..=2000 (FC 1, 2), read registers 1..=125 (FC 3, 4), write multiple coils 1..=1968
//! (FC 15), write multiple registers 1..=123 (FC 16), and never past address 65535.
//! Implementations refuse requests outside them with [`TransportError::InvalidRequest`] before
//! anything goes on the wire.
//!
//! The protocol's own vocabulary (tables, function and exception codes) lives in
//! [`crate::modbus`] and is re-exported here, as the trait's signatures use it; this module
//! knows nothing of the I/O map.
//!
//! The trait is object safe (`&mut dyn Transport` works) so the root package can implement it
//! for the simulator's in-process device.

use std::io;

mod failures;
mod memory;
mod modbus_tcp;

pub use crate::modbus::{BitTable, ExceptionCode, FunctionCode, RegisterTable};
pub use failures::{FailureCounts, KindName};
pub use memory::MemoryBank;
pub use modbus_tcp::{ModbusTcp, TcpConfig};

/// Why an exchange failed. `Copy` and allocation-free, so the scan can keep the last one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TransportError {
    /// The device answered with an exception response: it is there, it refused.
    #[error("{function}: device exception {code}")]
    Exception {
        /// The request's function.
        function: FunctionCode,
        /// The device's exception code.
        code: ExceptionCode,
    },
    /// No answer within the timeout; the connection was dropped.
    #[error("{function}: no response within {timeout_ms} ms")]
    Timeout {
        /// The request's function.
        function: FunctionCode,
        /// The bound that elapsed.
        timeout_ms: u32,
    },
    /// Not connected (a reconnect is pending); nothing was sent.
    #[error("{function}: not connected")]
    Disconnected {
        /// The request's function.
        function: FunctionCode,
    },
    /// The socket failed; the connection was dropped.
    #[error("{function}: I/O error: {kind}")]
    Io {
        /// The request's function.
        function: FunctionCode,
        /// What the OS said.
        kind: io::ErrorKind,
    },
    /// The answer did not match the request (header, function or length); the connection was
    /// dropped.
    #[error("{function}: response does not match the request")]
    Protocol {
        /// The request's function.
        function: FunctionCode,
    },
    /// The request itself is outside the spec's limits (quantity 0 or above the limit, or the
    /// address range past 65535); nothing was sent.
    #[error("{function}: invalid request: address {address}, quantity {quantity}")]
    InvalidRequest {
        /// The request's function.
        function: FunctionCode,
        /// First address.
        address: u16,
        /// Quantity asked for.
        quantity: usize,
    },
}

impl TransportError {
    /// The function of the failed request.
    pub const fn function(&self) -> FunctionCode {
        match *self {
            TransportError::Exception { function, .. }
            | TransportError::Timeout { function, .. }
            | TransportError::Disconnected { function }
            | TransportError::Io { function, .. }
            | TransportError::Protocol { function }
            | TransportError::InvalidRequest { function, .. } => function,
        }
    }

    /// Whether no valid answer came (everything but an exception or an invalid request).
    pub const fn is_comm_failure(&self) -> bool {
        matches!(
            self,
            TransportError::Timeout { .. }
                | TransportError::Disconnected { .. }
                | TransportError::Io { .. }
                | TransportError::Protocol { .. }
        )
    }
}

/// Counters kept by a transport since its creation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TransportCounters {
    /// Requests put on the wire (or served, for in-memory transports).
    pub requests: u64,
    /// Requests that timed out.
    pub timeouts: u64,
    /// Exception responses.
    pub exceptions: u64,
    /// I/O and protocol errors.
    pub io_errors: u64,
    /// Connections dropped (after a timeout or an error).
    pub disconnects: u64,
    /// Connection attempts after the first.
    pub reconnect_attempts: u64,
    /// Successful connections after the first.
    pub reconnects: u64,
    /// Connection attempts that failed (the first one included); the last one's cause is
    /// [`Transport::last_connect_failure`].
    pub connect_failures: u64,
}

impl TransportCounters {
    /// The sum of two transports' counters (a run over several devices).
    pub const fn plus(self, o: TransportCounters) -> TransportCounters {
        TransportCounters {
            requests: self.requests + o.requests,
            timeouts: self.timeouts + o.timeouts,
            exceptions: self.exceptions + o.exceptions,
            io_errors: self.io_errors + o.io_errors,
            disconnects: self.disconnects + o.disconnects,
            reconnect_attempts: self.reconnect_attempts + o.reconnect_attempts,
            reconnects: self.reconnects + o.reconnects,
            connect_failures: self.connect_failures + o.connect_failures,
        }
    }
}

/// The counters of `transports` summed, and the first one's last connection failure among
/// those that have one.
pub fn combined<T: Transport + ?Sized>(
    transports: &[&mut T],
) -> (TransportCounters, Option<ConnectFailure>) {
    transports
        .iter()
        .fold((TransportCounters::default(), None), |(sum, failure), t| {
            (sum.plus(t.counters()), failure.or(t.last_connect_failure()))
        })
}

/// Why a connection attempt failed. `Copy`, so a scan can hand it on without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ConnectFailure {
    /// The OS refused or failed the connection (e.g. `ConnectionRefused`: nothing listens).
    #[error("connect: {0}")]
    Io(io::ErrorKind),
    /// No connection within the timeout.
    #[error("connect: no answer within {timeout_ms} ms")]
    Timeout {
        /// The bound that elapsed.
        timeout_ms: u32,
    },
}

impl serde::Serialize for ConnectFailure {
    /// As its message, e.g. `"connect: connection refused"`.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// State of the link after [`Transport::poll_reconnect`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// Connected before the call.
    Up,
    /// Was down; this call connected.
    Reconnected,
    /// Down; the next attempt is due at `next_attempt_ns` (caller's time base).
    Down {
        /// When [`Transport::poll_reconnect`] will try again.
        next_attempt_ns: u64,
    },
}

/// Block reads and writes per Modbus table. See the module documentation for the contract.
pub trait Transport {
    /// Read `out.len()` bits starting at `address` (FC 1 or 2).
    fn read_bits(
        &mut self,
        table: BitTable,
        address: u16,
        out: &mut [bool],
    ) -> Result<(), TransportError>;

    /// Read `out.len()` registers starting at `address` (FC 3 or 4).
    fn read_registers(
        &mut self,
        table: RegisterTable,
        address: u16,
        out: &mut [u16],
    ) -> Result<(), TransportError>;

    /// Write `values` to coils starting at `address` (FC 15).
    fn write_coils(&mut self, address: u16, values: &[bool]) -> Result<(), TransportError>;

    /// Write `values` to holding registers starting at `address` (FC 16).
    fn write_registers(&mut self, address: u16, values: &[u16]) -> Result<(), TransportError>;

    /// Whether requests can currently go out.
    fn is_connected(&self) -> bool;

    /// If the link is down and an attempt is due at `now_ns`, try to connect once (bounded
    /// by the transport's timeout). Cheap when the link is up.
    fn poll_reconnect(&mut self, now_ns: u64) -> Link;

    /// If the link is down, try to connect once now, whatever backoff is pending: for the
    /// last word of a run (its safe state), after which no scan follows whose attempts the
    /// backoff would spread out.
    fn reconnect_now(&mut self) -> Link {
        // Past any due time: the backoff cannot defer this attempt.
        self.poll_reconnect(u64::MAX)
    }

    /// Counters since creation.
    fn counters(&self) -> TransportCounters;

    /// Why the last failed connection attempt failed (None: none failed, or the transport
    /// has no connections).
    fn last_connect_failure(&self) -> Option<ConnectFailure> {
        None
    }
}

/// Check a request against the spec's quantity limit and the end of the address space.
pub(crate) fn check_request(
    function: FunctionCode,
    address: u16,
    quantity: usize,
) -> Result<u16, TransportError> {
    function
        .checked_quantity(address, quantity)
        .ok_or(TransportError::InvalidRequest {
            function,
            address,
            quantity,
        })
}
