//! Modbus TCP client transport on tokio-modbus 0.17, driven synchronously.
//!
//! [`ModbusTcp`] owns a current-thread tokio runtime and blocks on one exchange at a time, so
//! the scan thread stays a plain thread. Guarantees:
//! - every exchange and every connection attempt is bounded by `timeout` (`[device]
//!   timeout_ms`) through `tokio::time::timeout`; tokio's timer has millisecond resolution,
//!   so a timeout fires between `timeout` and `timeout + 1 ms`;
//! - on a timeout, an I/O error or a mismatching response the connection is dropped at
//!   once: a late answer can then never be taken for the answer to a later request (the MBAP
//!   transaction identifier is checked by tokio-modbus as well, Modbus Messaging on TCP/IP
//!   Implementation Guide V1.0b section 3.1.3);
//! - while down, requests fail at once with [`TransportError::Disconnected`] (nothing blocks)
//!   and [`Transport::poll_reconnect`] makes at most one attempt when it is due. Attempts
//!   follow a capped exponential backoff: the first comes at the first poll after a drop of a
//!   link that had carried a successful exchange, then after `reconnect_base`,
//!   `2 × reconnect_base`, … up to `reconnect_cap`. A successful exchange resets the backoff,
//!   so a device that accepts and then drops connections is retried with growing pauses.
//!
//! Times are the caller's (`now_ns` of `poll_reconnect`); this module reads no clock besides
//! the runtime's timer for the timeouts. TCP_NODELAY is set on every connection: requests are
//! single small segments and must not wait for Nagle's algorithm.
//!
//! Allocation: the runtime's own code allocates nothing per exchange; tokio-modbus allocates
//! the response's `Vec` and its frame buffers for every exchange (its API offers no way to
//! read into a caller's buffer).

use std::fmt;
use std::net::SocketAddr;
use std::time::Duration;

use tokio::net::TcpStream;
use tokio_modbus::Slave;
use tokio_modbus::client::{Context, Reader, Writer};

use super::{
    BitTable, ConnectFailure, ExceptionCode, FunctionCode, Link, RegisterTable, Transport,
    TransportCounters, TransportError, check_request,
};

/// Where and how to connect. [`TcpConfig::from_device`] (with the I/O map in
/// [`crate::io_map`]) makes one from a map's `[device]` section.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TcpConfig {
    /// Server address.
    pub addr: SocketAddr,
    /// Modbus unit identifier.
    pub unit_id: u8,
    /// Bound of every exchange and connection attempt.
    pub timeout: Duration,
    /// First reconnect backoff.
    pub reconnect_base: Duration,
    /// Largest reconnect backoff.
    pub reconnect_cap: Duration,
}

/// One exchange bounded by the timeout: `exchange!(self, function, |ctx| ctx.call(..))`.
macro_rules! exchange {
    ($self:ident, $function:expr, |$ctx:ident| $call:expr) => {{
        let function = $function;
        let Some($ctx) = $self.ctx.as_mut() else {
            return Err(TransportError::Disconnected { function });
        };
        $self.counters.requests += 1;
        let timeout = $self.config.timeout;
        // The timer must be created inside the runtime's context, hence the async block.
        let result = $self
            .rt
            .block_on(async { tokio::time::timeout(timeout, $call).await });
        $self.finish(function, result)
    }};
}

/// Modbus TCP client. See the module documentation.
pub struct ModbusTcp {
    rt: tokio::runtime::Runtime,
    ctx: Option<Context>,
    config: TcpConfig,
    counters: TransportCounters,
    ever_connected: bool,
    /// Whether the current connection has carried a successful exchange.
    proven: bool,
    /// `None`: attempt at the next poll.
    next_attempt_ns: Option<u64>,
    backoff_ns: u64,
    last_poll_ns: u64,
    last_connect_failure: Option<ConnectFailure>,
}

impl fmt::Debug for ModbusTcp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ModbusTcp")
            .field("config", &self.config)
            .field("connected", &self.ctx.is_some())
            .field("counters", &self.counters)
            .field("next_attempt_ns", &self.next_attempt_ns)
            .field("backoff_ns", &self.backoff_ns)
            .finish()
    }
}

fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

impl ModbusTcp {
    /// A client for `config`, not yet connected: the first [`Transport::poll_reconnect`]
    /// connects. Fails only if the tokio runtime cannot be built.
    pub fn new(config: TcpConfig) -> std::io::Result<Self> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()?;
        Ok(ModbusTcp {
            rt,
            ctx: None,
            config,
            counters: TransportCounters::default(),
            ever_connected: false,
            proven: false,
            next_attempt_ns: None,
            backoff_ns: nanos(config.reconnect_base),
            last_poll_ns: 0,
            last_connect_failure: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TcpConfig {
        &self.config
    }

    /// When the next connection attempt is due (`None`: at the next poll, or connected).
    pub fn next_attempt_ns(&self) -> Option<u64> {
        if self.ctx.is_some() {
            None
        } else {
            self.next_attempt_ns
        }
    }

    /// The pause that will follow the next failed attempt, ns.
    pub fn backoff_ns(&self) -> u64 {
        self.backoff_ns
    }

    /// Drop the connection now (e.g. on shutdown); the next poll reconnects.
    pub fn disconnect(&mut self) {
        self.drop_link();
    }

    fn timeout_ms(&self) -> u32 {
        u32::try_from(self.config.timeout.as_millis()).unwrap_or(u32::MAX)
    }

    fn grow_backoff(&mut self) {
        let cap = nanos(self.config.reconnect_cap);
        self.backoff_ns = self.backoff_ns.saturating_mul(2).min(cap);
    }

    fn drop_link(&mut self) {
        if let Some(ctx) = self.ctx.take() {
            // Deregister the socket from the reactor within the runtime's context.
            let _guard = self.rt.enter();
            drop(ctx);
            self.counters.disconnects += 1;
            if self.proven {
                self.next_attempt_ns = None;
            } else {
                self.next_attempt_ns = Some(self.last_poll_ns.saturating_add(self.backoff_ns));
                self.grow_backoff();
            }
            self.proven = false;
        }
    }

    fn try_connect(&mut self) -> bool {
        let TcpConfig {
            addr,
            unit_id,
            timeout,
            ..
        } = self.config;
        let result = self
            .rt
            .block_on(async move { tokio::time::timeout(timeout, TcpStream::connect(addr)).await });
        match result {
            Ok(Ok(stream)) => {
                // Best effort: a socket without TCP_NODELAY still works, only slower.
                let _ = stream.set_nodelay(true);
                let _guard = self.rt.enter();
                self.ctx = Some(tokio_modbus::client::tcp::attach_slave(
                    stream,
                    Slave(unit_id),
                ));
                true
            }
            Ok(Err(e)) => {
                self.fail_connect(ConnectFailure::Io(e.kind()));
                false
            }
            Err(_elapsed) => {
                let timeout_ms = self.timeout_ms();
                self.fail_connect(ConnectFailure::Timeout { timeout_ms });
                false
            }
        }
    }

    fn fail_connect(&mut self, failure: ConnectFailure) {
        self.counters.connect_failures += 1;
        self.last_connect_failure = Some(failure);
    }

    /// Map the outcome of one bounded exchange, dropping the link on a comm failure.
    fn finish<T>(
        &mut self,
        function: FunctionCode,
        result: Result<tokio_modbus::Result<T>, tokio::time::error::Elapsed>,
    ) -> Result<T, TransportError> {
        match result {
            Ok(Ok(Ok(value))) => {
                self.proven = true;
                self.backoff_ns = nanos(self.config.reconnect_base);
                Ok(value)
            }
            Ok(Ok(Err(code))) => {
                self.counters.exceptions += 1;
                Err(TransportError::Exception {
                    function,
                    code: ExceptionCode::from_code(u8::from(code)),
                })
            }
            Ok(Err(tokio_modbus::Error::Transport(e))) => {
                self.counters.io_errors += 1;
                self.drop_link();
                Err(TransportError::Io {
                    function,
                    kind: e.kind(),
                })
            }
            Ok(Err(tokio_modbus::Error::Protocol(_))) => {
                self.counters.io_errors += 1;
                self.drop_link();
                Err(TransportError::Protocol { function })
            }
            Err(_elapsed) => {
                self.counters.timeouts += 1;
                self.drop_link();
                Err(TransportError::Timeout {
                    function,
                    timeout_ms: self.timeout_ms(),
                })
            }
        }
    }

    fn mismatch(&mut self, function: FunctionCode) -> TransportError {
        self.counters.io_errors += 1;
        self.drop_link();
        TransportError::Protocol { function }
    }
}

impl Transport for ModbusTcp {
    fn read_bits(
        &mut self,
        table: BitTable,
        address: u16,
        out: &mut [bool],
    ) -> Result<(), TransportError> {
        let function = FunctionCode::read_bits(table);
        let q = check_request(function, address, out.len())?;
        let bits = match table {
            BitTable::Coil => exchange!(self, function, |c| c.read_coils(address, q))?,
            BitTable::DiscreteInput => {
                exchange!(self, function, |c| c.read_discrete_inputs(address, q))?
            }
        };
        if bits.len() != out.len() {
            return Err(self.mismatch(function));
        }
        out.copy_from_slice(&bits);
        Ok(())
    }

    fn read_registers(
        &mut self,
        table: RegisterTable,
        address: u16,
        out: &mut [u16],
    ) -> Result<(), TransportError> {
        let function = FunctionCode::read_registers(table);
        let q = check_request(function, address, out.len())?;
        let words = match table {
            RegisterTable::InputRegister => {
                exchange!(self, function, |c| c.read_input_registers(address, q))?
            }
            RegisterTable::HoldingRegister => {
                exchange!(self, function, |c| c.read_holding_registers(address, q))?
            }
        };
        if words.len() != out.len() {
            return Err(self.mismatch(function));
        }
        out.copy_from_slice(&words);
        Ok(())
    }

    fn write_coils(&mut self, address: u16, values: &[bool]) -> Result<(), TransportError> {
        let function = FunctionCode::WriteMultipleCoils;
        check_request(function, address, values.len())?;
        exchange!(self, function, |c| c.write_multiple_coils(address, values))
    }

    fn write_registers(&mut self, address: u16, values: &[u16]) -> Result<(), TransportError> {
        let function = FunctionCode::WriteMultipleRegisters;
        check_request(function, address, values.len())?;
        exchange!(self, function, |c| c
            .write_multiple_registers(address, values))
    }

    fn is_connected(&self) -> bool {
        self.ctx.is_some()
    }

    fn poll_reconnect(&mut self, now_ns: u64) -> Link {
        self.last_poll_ns = now_ns;
        if self.ctx.is_some() {
            return Link::Up;
        }
        if let Some(due) = self.next_attempt_ns
            && now_ns < due
        {
            return Link::Down {
                next_attempt_ns: due,
            };
        }
        if self.ever_connected {
            self.counters.reconnect_attempts += 1;
        }
        if self.try_connect() {
            if self.ever_connected {
                self.counters.reconnects += 1;
            }
            self.ever_connected = true;
            self.next_attempt_ns = None;
            Link::Reconnected
        } else {
            let due = now_ns.saturating_add(self.backoff_ns);
            self.next_attempt_ns = Some(due);
            self.grow_backoff();
            Link::Down {
                next_attempt_ns: due,
            }
        }
    }

    fn counters(&self) -> TransportCounters {
        self.counters
    }

    fn last_connect_failure(&self) -> Option<ConnectFailure> {
        self.last_connect_failure
    }
}
