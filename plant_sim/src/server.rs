//! The Modbus TCP server (tokio-modbus 0.17) in front of a [`SharedDevice`], and
//! [`run_sim`], the simulator's whole life cycle as the CLI runs it.
//!
//! # What a client gets (Modbus Application Protocol V1.1b3, Messaging on TCP/IP V1.0b)
//! - FC 1, 2, 3, 4, 5, 6, 15, 16, decoded and answered by the [`Device`] request API (same
//!   checks as in-process: 03 for quantity 0 / over the limits, 02 for unmapped addresses or
//!   read-only targets, 03 for STEP in realtime);
//! - every other function code, including 0x2B (encapsulated interface), 0x17, 0x16, 0x11,
//!   user-defined ones and codes >= 0x80: exception 01 (IllegalFunction);
//! - a unit identifier other than the configured one (default 1): exception 0x0B
//!   (Gateway Target Device Failed to Respond), the code the Messaging on TCP/IP guide gives a
//!   gateway whose addressed unit does not answer. We answer rather than stay silent so that a
//!   client with the wrong unit id learns it at once instead of running into its timeout
//!   (and a test can assert it without waiting);
//! - several clients at once: one task per connection; the device sits behind a std `Mutex`
//!   that is held for exactly one request, never across an `.await`. A STEP write of more
//!   than 1000 steps runs on tokio's blocking pool so it never stalls a worker.
//!
//! # The frame guard (why there is a layer below tokio-modbus's codec)
//! tokio-modbus 0.17's server codec turns some requests the spec answers with an exception
//! into a decode *error*, which drops the connection, and one into a panic of the connection
//! task: FC 15 with fewer data bytes than its quantity indexes out of bounds; FC 16 with a
//! quantity > 123 makes a PDU > 253 bytes ("request PDU size exceeded"); FC 5 with a value
//! other than 0x0000/0xFF00, FC 15/16 whose byte count disagrees with the quantity, any PDU of
//! the wrong length, and 0x2B with another MEI type are all decode errors. [`FrameGuard`]
//! reads each MBAP frame before the codec, checks the function code, the PDU length, the
//! FC 5 value and the FC 15/16 quantity and byte count (spec 6.5, 6.11, 6.12), and replaces a
//! frame that must be refused with a 3-byte request of the reserved user-defined function
//! [`GUARD_FUNCTION_CODE`] carrying (original function, exception code), which the service
//! answers with the exception PDU `function | 0x80, code` under the original transaction and
//! unit id. A genuine request with that function code is itself refused with 01, so the
//! marker cannot be forged. Frames whose MBAP header is malformed (protocol id not 0, length
//! < 2 or larger than any legal PDU) close the connection, as there is nothing to answer.
//!
//! # Panics
//! None on any input from the network.

use std::future::Future;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio_modbus::bytes::Bytes;
use tokio_modbus::server::Service;
use tokio_modbus::server::tcp::Server;
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use crate::clock::{ClockError, RealtimeClock};
use crate::device::{
    self, ClockMode, Device, DeviceConfig, Exception, MAX_READ_BITS, MAX_READ_REGISTERS,
    SharedDevice,
};
use crate::layout::{Table, holding_register as hr};
use crate::modules::{self, ModuleGate};
use crate::scenario::{Scenario, ScenarioError};

/// The reserved user-defined function code (spec section 5: 65-72 are user-defined) the
/// [`FrameGuard`] uses to carry a refused request to the service.
pub const GUARD_FUNCTION_CODE: u8 = 0x41;
/// Default unit identifier.
pub const DEFAULT_UNIT_ID: u8 = 1;
/// Default bind address of `ecoscan sim`.
pub const DEFAULT_BIND: SocketAddr =
    SocketAddr::new(IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 5020);

impl From<Exception> for ExceptionCode {
    fn from(e: Exception) -> Self {
        match e {
            Exception::IllegalFunction => ExceptionCode::IllegalFunction,
            Exception::IllegalDataAddress => ExceptionCode::IllegalDataAddress,
            Exception::IllegalDataValue => ExceptionCode::IllegalDataValue,
            Exception::ServerDeviceFailure => ExceptionCode::ServerDeviceFailure,
        }
    }
}

/// Server options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServerConfig {
    /// The unit identifier the device answers to (others get exception 0x0B).
    pub unit_id: u8,
    /// If set, only these client IP addresses may connect (others are closed on accept).
    pub allowed_clients: Option<Vec<IpAddr>>,
    /// Most connections served at once; further ones are closed on accept (like the
    /// connection limit of a real Modbus TCP device, and so that file descriptors stay bounded).
    pub max_connections: usize,
}

/// Default [`ServerConfig::max_connections`].
pub const DEFAULT_MAX_CONNECTIONS: usize = 16;

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            unit_id: DEFAULT_UNIT_ID,
            allowed_clients: None,
            max_connections: DEFAULT_MAX_CONNECTIONS,
        }
    }
}

/// One of [`ServerConfig::max_connections`], given back when the connection's transport is
/// dropped (that is, when tokio-modbus ends the connection's task).
struct ConnectionSlot(Arc<AtomicUsize>);

impl ConnectionSlot {
    fn take(active: &Arc<AtomicUsize>, max: usize) -> Option<ConnectionSlot> {
        active
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < max).then_some(n + 1)
            })
            .ok()
            .map(|_| ConnectionSlot(Arc::clone(active)))
    }
}

impl Drop for ConnectionSlot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The server stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// Accepting connections failed.
    #[error("accepting Modbus TCP connections failed: {0}")]
    Accept(#[source] io::Error),
}

/// Serve `device` on `listener` until `shutdown` completes (then all connections are closed)
/// or accepting fails (tokio-modbus's accept loop ends on an accept error; with the
/// connection limit, the usual cause, running out of file descriptors, cannot come from us).
pub async fn serve<F>(
    listener: TcpListener,
    device: SharedDevice,
    config: ServerConfig,
    shutdown: F,
) -> Result<(), ServerError>
where
    F: Future<Output = ()>,
{
    serve_module(listener, device, config, None, shutdown).await
}

/// One module's device ([`crate::modules`]): its number and its gate.
#[derive(Debug, Clone)]
pub struct ModuleAccess {
    /// The module (1, 2 or 3): requests for addresses of another module get exception 02.
    pub module: u8,
    /// Takes its connections down.
    pub gate: Arc<ModuleGate>,
}

/// [`serve`] as one module's device (`None`: the whole plant): only requests within the
/// module's addresses are answered, and every connection fails at its next request once
/// the module's gate moved on ([`ModuleGate::drop_connections`]).
pub async fn serve_module<F>(
    listener: TcpListener,
    device: SharedDevice,
    config: ServerConfig,
    module: Option<ModuleAccess>,
    shutdown: F,
) -> Result<(), ServerError>
where
    F: Future<Output = ()>,
{
    let service = Arc::new(DeviceService {
        device,
        unit_id: config.unit_id,
        module: module.as_ref().map(|m| m.module),
    });
    let gate = module.map(|m| m.gate);
    let allowed: Option<Vec<IpAddr>> = config
        .allowed_clients
        .map(|list| list.into_iter().map(|ip| ip.to_canonical()).collect());
    let active = Arc::new(AtomicUsize::new(0));
    let max_connections = config.max_connections;
    let on_connected = move |stream: TcpStream, peer: SocketAddr| {
        let admitted = allowed
            .as_ref()
            .is_none_or(|list| list.contains(&peer.ip().to_canonical()));
        let slot = if admitted {
            ConnectionSlot::take(&active, max_connections)
        } else {
            None
        };
        let service = Arc::clone(&service);
        let gate = gate.as_ref().map(|g| (Arc::clone(g), g.generation()));
        async move {
            if !admitted {
                tracing::warn!(%peer, "Modbus client refused: not in the allow-list");
                return Ok(None);
            }
            let Some(slot) = slot else {
                tracing::warn!(%peer, max_connections, "Modbus client refused: connection limit");
                return Ok(None);
            };
            tracing::debug!(%peer, "Modbus client connected");
            if let Err(err) = stream.set_nodelay(true) {
                tracing::debug!(%peer, %err, "TCP_NODELAY not set");
            }
            let mut transport = FrameGuard::new(stream);
            transport.slot = Some(slot);
            transport.gate = gate;
            Ok(Some((service, transport)))
        }
    };
    let on_process_error = |err: io::Error| {
        tracing::debug!(%err, "Modbus connection closed on error");
    };
    let server = Server::new(listener);
    tokio::select! {
        result = server.serve(&on_connected, on_process_error) => result.map_err(ServerError::Accept),
        () = shutdown => Ok(()),
    }
}

type ServiceFuture = Pin<Box<dyn Future<Output = Result<Response, ExceptionCode>> + Send>>;

/// One connection's view of the device.
struct DeviceService {
    device: SharedDevice,
    unit_id: u8,
    /// A module's device answers only its module's addresses.
    module: Option<u8>,
}

impl Service for DeviceService {
    type Request = SlaveRequest<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = ServiceFuture;

    fn call(&self, req: Self::Request) -> Self::Future {
        if req.slave != self.unit_id {
            return Box::pin(std::future::ready(Err(ExceptionCode::GatewayTargetDevice)));
        }
        let request = req.request;
        if let Some(module) = self.module
            && request_span(&request).is_some_and(|(table, address, quantity)| {
                !modules::owns(module, table, address, quantity)
            })
        {
            return Box::pin(std::future::ready(Err(ExceptionCode::IllegalDataAddress)));
        }
        if requested_steps(&request).is_some_and(|n| n > INLINE_STEPS) {
            let device = Arc::clone(&self.device);
            return Box::pin(async move {
                tokio::task::spawn_blocking(move || handle(&device, request))
                    .await
                    .unwrap_or(Err(ExceptionCode::ServerDeviceFailure))
            });
        }
        Box::pin(std::future::ready(handle(&self.device, request)))
    }
}

/// STEP writes of up to this many steps run inline on the connection's task (well under a
/// millisecond); longer ones move to tokio's blocking pool so no worker stalls.
const INLINE_STEPS: u16 = 1000;

/// The table and address range a request touches (None: it touches no table).
fn request_span(request: &Request<'_>) -> Option<(Table, u16, u16)> {
    let len = |n: usize| u16::try_from(n).unwrap_or(u16::MAX);
    Some(match request {
        Request::ReadCoils(a, q) => (Table::Coil, *a, *q),
        Request::ReadDiscreteInputs(a, q) => (Table::DiscreteInput, *a, *q),
        Request::ReadHoldingRegisters(a, q) => (Table::HoldingRegister, *a, *q),
        Request::ReadInputRegisters(a, q) => (Table::InputRegister, *a, *q),
        Request::WriteSingleCoil(a, _) => (Table::Coil, *a, 1),
        Request::WriteMultipleCoils(a, v) => (Table::Coil, *a, len(v.len())),
        Request::WriteSingleRegister(a, _) => (Table::HoldingRegister, *a, 1),
        Request::WriteMultipleRegisters(a, v) => (Table::HoldingRegister, *a, len(v.len())),
        _ => return None,
    })
}

/// The step count a request writes to the STEP register, if it writes it.
fn requested_steps(request: &Request<'_>) -> Option<u16> {
    match request {
        Request::WriteSingleRegister(address, value) => (*address == hr::STEP).then_some(*value),
        Request::WriteMultipleRegisters(address, values) => hr::STEP
            .checked_sub(*address)
            .and_then(|offset| values.get(usize::from(offset)))
            .copied(),
        _ => None,
    }
}

/// Decode one request into a [`Device`] call.
fn handle(device: &Mutex<Device>, request: Request<'_>) -> Result<Response, ExceptionCode> {
    let lock = || {
        device
            .lock()
            .map_err(|_| ExceptionCode::ServerDeviceFailure)
    };
    match request {
        Request::ReadCoils(address, quantity) => {
            let mut out =
                vec![false; usize::from(device::checked_quantity(quantity.into(), MAX_READ_BITS)?)];
            lock()?.read_coils(address, &mut out)?;
            Ok(Response::ReadCoils(out))
        }
        Request::ReadDiscreteInputs(address, quantity) => {
            let mut out =
                vec![false; usize::from(device::checked_quantity(quantity.into(), MAX_READ_BITS)?)];
            lock()?.read_discrete_inputs(address, &mut out)?;
            Ok(Response::ReadDiscreteInputs(out))
        }
        Request::ReadHoldingRegisters(address, quantity) => {
            let mut out = vec![
                0;
                usize::from(device::checked_quantity(
                    quantity.into(),
                    MAX_READ_REGISTERS
                )?)
            ];
            lock()?.read_holding_registers(address, &mut out)?;
            Ok(Response::ReadHoldingRegisters(out))
        }
        Request::ReadInputRegisters(address, quantity) => {
            let mut out = vec![
                0;
                usize::from(device::checked_quantity(
                    quantity.into(),
                    MAX_READ_REGISTERS
                )?)
            ];
            lock()?.read_input_registers(address, &mut out)?;
            Ok(Response::ReadInputRegisters(out))
        }
        Request::WriteSingleCoil(address, value) => {
            lock()?.write_single_coil(address, value)?;
            Ok(Response::WriteSingleCoil(address, value))
        }
        Request::WriteMultipleCoils(address, values) => {
            lock()?.write_multiple_coils(address, &values)?;
            // The device accepted the quantity, so it fits a u16.
            Ok(Response::WriteMultipleCoils(address, values.len() as u16))
        }
        Request::WriteSingleRegister(address, value) => {
            lock()?.write_single_register(address, value)?;
            Ok(Response::WriteSingleRegister(address, value))
        }
        Request::WriteMultipleRegisters(address, values) => {
            lock()?.write_multiple_registers(address, &values)?;
            Ok(Response::WriteMultipleRegisters(
                address,
                values.len() as u16,
            ))
        }
        Request::Custom(GUARD_FUNCTION_CODE, data) if data.len() == 2 => Ok(Response::Custom(
            data[0] | 0x80,
            Bytes::copy_from_slice(&data[1..2]),
        )),
        _ => Err(ExceptionCode::IllegalFunction),
    }
}

// ----- frame guard -----

const MBAP_HEADER_LEN: usize = 7;
/// FC 15/16 header (function, address, quantity, byte count) plus the largest byte count:
/// the longest PDU the guard needs to see whole to refuse it properly.
const MAX_GUARDED_PDU: usize = 6 + 255;
const FRAME_CAP: usize = MBAP_HEADER_LEN + MAX_GUARDED_PDU;

/// A transport wrapper that checks each inbound MBAP frame before tokio-modbus's codec sees
/// it (see the module docs). Writes pass straight through. Fixed buffers; no allocation.
pub struct FrameGuard<T> {
    inner: T,
    slot: Option<ConnectionSlot>,
    /// A module's connection: its gate and the generation it was accepted in.
    gate: Option<(Arc<ModuleGate>, u64)>,
    inbound: [u8; FRAME_CAP],
    inbound_len: usize,
    ready: [u8; FRAME_CAP],
    ready_pos: usize,
    ready_len: usize,
}

impl<T> FrameGuard<T> {
    /// Guard `inner`.
    pub fn new(inner: T) -> FrameGuard<T> {
        FrameGuard {
            inner,
            slot: None,
            gate: None,
            inbound: [0; FRAME_CAP],
            inbound_len: 0,
            ready: [0; FRAME_CAP],
            ready_pos: 0,
            ready_len: 0,
        }
    }
}

fn invalid(msg: &'static str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

/// Length of the complete frame at the start of `bytes`, `None` if more bytes are needed.
fn frame_len(bytes: &[u8]) -> io::Result<Option<usize>> {
    if bytes.len() < MBAP_HEADER_LEN {
        return Ok(None);
    }
    if u16::from_be_bytes([bytes[2], bytes[3]]) != 0 {
        return Err(invalid("MBAP protocol identifier is not 0 (Modbus)"));
    }
    let length = usize::from(u16::from_be_bytes([bytes[4], bytes[5]]));
    if length < 2 {
        return Err(invalid("MBAP length leaves no function code"));
    }
    let total = 6 + length;
    if total > FRAME_CAP {
        return Err(invalid("MBAP length exceeds any Modbus PDU"));
    }
    Ok((bytes.len() >= total).then_some(total))
}

/// Check a request PDU (function code first); `Err(code)` = answer with that exception.
fn check_pdu(pdu: &[u8]) -> Result<(), u8> {
    const ILLEGAL_FUNCTION: u8 = 0x01;
    const ILLEGAL_DATA_VALUE: u8 = 0x03;
    let word = |i: usize| u16::from_be_bytes([pdu[i], pdu[i + 1]]);
    match pdu[0] {
        0x01..=0x04 | 0x06 if pdu.len() == 5 => Ok(()),
        0x05 if pdu.len() == 5 && matches!(word(3), 0x0000 | 0xFF00) => Ok(()),
        0x0F if pdu.len() >= 6 => {
            let quantity = usize::from(word(3));
            let byte_count = usize::from(pdu[5]);
            let ok = (1..=usize::from(device::MAX_WRITE_COILS)).contains(&quantity)
                && byte_count == quantity.div_ceil(8)
                && pdu.len() == 6 + byte_count;
            if ok { Ok(()) } else { Err(ILLEGAL_DATA_VALUE) }
        }
        0x10 if pdu.len() >= 6 => {
            let quantity = usize::from(word(3));
            let byte_count = usize::from(pdu[5]);
            let ok = (1..=usize::from(device::MAX_WRITE_REGISTERS)).contains(&quantity)
                && byte_count == 2 * quantity
                && pdu.len() == 6 + byte_count;
            if ok { Ok(()) } else { Err(ILLEGAL_DATA_VALUE) }
        }
        0x01..=0x06 | 0x0F | 0x10 => Err(ILLEGAL_DATA_VALUE),
        _ => Err(ILLEGAL_FUNCTION),
    }
}

/// Copy `frame` into `out`, or its refusal marker; returns the bytes written.
fn guard_frame(frame: &[u8], out: &mut [u8; FRAME_CAP]) -> usize {
    let pdu = &frame[MBAP_HEADER_LEN..];
    match check_pdu(pdu) {
        Ok(()) => {
            out[..frame.len()].copy_from_slice(frame);
            frame.len()
        }
        Err(code) => {
            out[..4].copy_from_slice(&frame[..4]); // transaction id, protocol id
            out[4..6].copy_from_slice(&4u16.to_be_bytes()); // unit id + 3 PDU bytes
            out[6] = frame[6]; // unit id
            out[7] = GUARD_FUNCTION_CODE;
            out[8] = pdu[0];
            out[9] = code;
            10
        }
    }
}

impl<T> FrameGuard<T> {
    /// A connection of a module taken down since it was accepted fails.
    fn check_gate(&self) -> io::Result<()> {
        match &self.gate {
            Some((gate, generation)) if gate.generation() != *generation => Err(io::Error::new(
                io::ErrorKind::ConnectionAborted,
                "the module's device was taken down",
            )),
            _ => Ok(()),
        }
    }
}

impl<T: AsyncRead + Unpin> AsyncRead for FrameGuard<T> {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        this.check_gate()?;
        loop {
            if this.ready_pos < this.ready_len {
                let n = buf.remaining().min(this.ready_len - this.ready_pos);
                buf.put_slice(&this.ready[this.ready_pos..this.ready_pos + n]);
                this.ready_pos += n;
                return Poll::Ready(Ok(()));
            }
            if let Some(len) = frame_len(&this.inbound[..this.inbound_len])? {
                this.ready_len = guard_frame(&this.inbound[..len], &mut this.ready);
                this.ready_pos = 0;
                this.inbound.copy_within(len..this.inbound_len, 0);
                this.inbound_len -= len;
                continue;
            }
            let mut rb = ReadBuf::new(&mut this.inbound[this.inbound_len..]);
            match Pin::new(&mut this.inner).poll_read(cx, &mut rb) {
                Poll::Pending => return Poll::Pending,
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Ready(Ok(())) => {
                    let n = rb.filled().len();
                    if n == 0 {
                        // End of stream; an incomplete trailing frame is dropped.
                        return Poll::Ready(Ok(()));
                    }
                    this.inbound_len += n;
                }
            }
        }
    }
}

impl<T: AsyncWrite + Unpin> AsyncWrite for FrameGuard<T> {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        this.check_gate()?;
        Pin::new(&mut this.inner).poll_write(cx, buf)
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

// ----- the simulator's life cycle -----

/// Everything `ecoscan sim` configures.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Address to listen on (default 127.0.0.1:5020).
    pub bind: SocketAddr,
    /// Clock mode (default realtime).
    pub clock: ClockMode,
    /// Realtime speed: plant seconds per wall second (default 1; ignored in lockstep).
    pub speed: f64,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// Scenario file (TOML); `None` = [`Scenario::nominal`].
    pub scenario: Option<PathBuf>,
    /// Unit identifier (default 1).
    pub unit_id: u8,
    /// Watchdog time in ms of plant time; `None` = the clock's default (500 ms in realtime,
    /// off in lockstep); `Some(0)` = off.
    pub watchdog_ms: Option<u32>,
    /// Permit a bind address that is not loopback (a warning is logged).
    pub allow_non_loopback: bool,
    /// Optional client allow-list.
    pub allowed_clients: Option<Vec<IpAddr>>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            bind: DEFAULT_BIND,
            clock: ClockMode::Realtime,
            speed: 1.0,
            seed: None,
            scenario: None,
            unit_id: DEFAULT_UNIT_ID,
            watchdog_ms: None,
            allow_non_loopback: false,
            allowed_clients: None,
        }
    }
}

impl SimConfig {
    /// The device configuration this sim config implies.
    pub fn device_config(&self) -> DeviceConfig {
        let mut config = DeviceConfig::for_clock(self.clock);
        match self.watchdog_ms {
            Some(0) => config.watchdog_ms = None,
            Some(ms) => config.watchdog_ms = Some(ms),
            None => {}
        }
        config
    }

    /// The scenario: the file's (with the seed override) or the nominal one.
    pub fn load_scenario(&self) -> Result<Scenario, SimError> {
        let mut scenario = match &self.scenario {
            Some(path) => Scenario::load(path)?,
            None => Scenario::nominal(),
        };
        if let Some(seed) = self.seed {
            scenario.seed = seed;
        }
        Ok(scenario)
    }
}

/// Why the simulator could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario file is bad (the error names file, line and key).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A non-loopback bind address without `allow_non_loopback`.
    #[error(
        "refusing to bind {0}: not a loopback address (allow it explicitly to expose the simulator)"
    )]
    NonLoopbackBind(SocketAddr),
    /// The realtime clock could not start (bad speed, no thread).
    #[error(transparent)]
    Clock(#[from] ClockError),
    /// Binding the listener failed.
    #[error("cannot bind {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The cause.
        source: io::Error,
    },
    /// The async runtime could not be built.
    #[error("cannot start the async runtime: {0}")]
    Runtime(#[source] io::Error),
    /// The server failed while running.
    #[error(transparent)]
    Server(#[from] ServerError),
}

/// Run the simulator until `shutdown` completes: load the scenario, build the device, bind,
/// start the realtime clock (if realtime), call `on_listening` with the bound address (the
/// port the kernel picked for port 0), serve, then stop the clock. Builds its own tokio
/// runtime; call it from synchronous code (the CLI's `main`). `shutdown` is polled inside
/// that runtime, so it may use `tokio::signal`.
pub fn run_sim<F, L>(config: SimConfig, shutdown: F, on_listening: L) -> Result<(), SimError>
where
    F: Future<Output = ()>,
    L: FnOnce(SocketAddr),
{
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .thread_name("plant-sim")
        .build()
        .map_err(SimError::Runtime)?;
    runtime.block_on(run_sim_async(config, shutdown, on_listening))
}

/// What every way of running the simulator does first: refuse a non-loopback bind unless
/// allowed (warn when allowed), load the scenario and build the device.
pub(crate) fn prepare(config: &SimConfig) -> Result<(Scenario, SharedDevice), SimError> {
    if !config.bind.ip().is_loopback() {
        if !config.allow_non_loopback {
            return Err(SimError::NonLoopbackBind(config.bind));
        }
        tracing::warn!(
            bind = %config.bind,
            "the simulator listens on a non-loopback address: any host that can reach it can drive the plant"
        );
    }
    let scenario = config.load_scenario()?;
    let device = Device::new(&scenario, config.device_config()).into_shared();
    Ok((scenario, device))
}

/// Start the realtime clock of `device` when `config` runs one.
pub(crate) fn start_clock(
    config: &SimConfig,
    device: &SharedDevice,
) -> Result<Option<RealtimeClock>, SimError> {
    Ok(match config.clock {
        ClockMode::Realtime => Some(RealtimeClock::start(Arc::clone(device), config.speed)?),
        ClockMode::Lockstep => None,
    })
}

/// The server options `config` implies.
pub(crate) fn server_config(config: &SimConfig) -> ServerConfig {
    ServerConfig {
        unit_id: config.unit_id,
        allowed_clients: config.allowed_clients.clone(),
        ..ServerConfig::default()
    }
}

/// [`run_sim`] on the caller's tokio runtime (multi- or current-thread).
pub async fn run_sim_async<F, L>(
    config: SimConfig,
    shutdown: F,
    on_listening: L,
) -> Result<(), SimError>
where
    F: Future<Output = ()>,
    L: FnOnce(SocketAddr),
{
    let (scenario, device) = prepare(&config)?;
    let listener = TcpListener::bind(config.bind)
        .await
        .map_err(|source| SimError::Bind {
            addr: config.bind,
            source,
        })?;
    let local = listener.local_addr().unwrap_or(config.bind);
    let clock = start_clock(&config, &device)?;
    tracing::info!(
        addr = %local,
        clock = config.clock.name(),
        speed = config.speed,
        unit_id = config.unit_id,
        seed = scenario.seed,
        "plant simulator listening"
    );
    on_listening(local);
    let result = serve(listener, device, server_config(&config), shutdown).await;
    if let Some(clock) = clock {
        clock.stop();
    }
    tracing::info!("plant simulator stopped");
    Ok(result?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guard_passes_good_frames_and_marks_bad_ones() {
        // (pdu, expected: None = passed unchanged, Some(code) = refused with that code)
        let cases: [(&[u8], Option<u8>); 16] = [
            (&[0x01, 0, 0, 0, 3], None),
            (&[0x04, 0, 0, 0, 0], None), // quantity 0 is the device's 03
            (&[0x03, 0, 0, 0, 1, 9], Some(3)),
            (&[0x05, 0, 0, 0xFF, 0x00], None),
            (&[0x05, 0, 0, 0x00, 0x01], Some(3)),
            (&[0x06, 0, 1, 0x12, 0x34], None),
            (&[0x0F, 0, 0, 0, 3, 1, 0b101], None),
            (&[0x0F, 0, 0, 0, 9, 1, 0xFF], Some(3)), // 9 coils need 2 bytes
            (&[0x0F, 0, 0, 0, 0, 0], Some(3)),
            (&[0x10, 0, 0, 0, 1, 2, 0, 7], None),
            (&[0x10, 0, 0, 0, 2, 2, 0, 7], Some(3)),
            (&[0x10, 0, 0, 0, 124, 248], Some(3)),
            (&[0x2B, 0x0E, 1, 0], Some(1)),
            (&[0x17, 0, 0, 0, 1, 0, 0, 0, 1, 2, 0, 0], Some(1)),
            (&[GUARD_FUNCTION_CODE, 0x03, 0x02], Some(1)),
            (&[0x81, 0], Some(1)),
        ];
        for (pdu, expected) in cases {
            let mut frame = vec![0x12, 0x34, 0, 0];
            frame.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
            frame.push(7);
            frame.extend_from_slice(pdu);
            assert_eq!(frame_len(&frame).unwrap(), Some(frame.len()), "{pdu:?}");
            let mut out = [0; FRAME_CAP];
            let n = guard_frame(&frame, &mut out);
            match expected {
                None => assert_eq!(&out[..n], &frame[..], "{pdu:?}"),
                Some(code) => assert_eq!(
                    &out[..n],
                    &[0x12, 0x34, 0, 0, 0, 4, 7, GUARD_FUNCTION_CODE, pdu[0], code],
                    "{pdu:?}"
                ),
            }
        }
    }

    #[test]
    fn malformed_mbap_headers_close_the_connection() {
        assert!(
            frame_len(&[0, 1, 0, 1, 0, 6, 1, 3, 0, 0, 0, 1]).is_err(),
            "protocol id"
        );
        assert!(
            frame_len(&[0, 1, 0, 0, 0, 1, 1]).is_err(),
            "no function code"
        );
        assert!(frame_len(&[0, 1, 0, 0, 0x01, 0x08, 1]).is_err(), "too long");
        assert_eq!(
            frame_len(&[0, 1, 0, 0, 0, 6, 1, 3]).unwrap(),
            None,
            "incomplete"
        );
    }

    #[test]
    fn step_detection_covers_ranges() {
        let cases = [
            (Request::WriteSingleRegister(hr::STEP, 5), Some(5)),
            (Request::WriteSingleRegister(hr::HEARTBEAT, 5), None),
            (
                Request::WriteMultipleRegisters(0, vec![1, 2, 3].into()),
                Some(3),
            ),
            (Request::WriteMultipleRegisters(2, vec![9].into()), Some(9)),
            (Request::WriteMultipleRegisters(0, vec![1, 2].into()), None),
            (
                Request::WriteMultipleRegisters(u16::MAX, vec![1, 2].into()),
                None,
            ),
            (Request::ReadHoldingRegisters(hr::STEP, 1), None),
        ];
        for (request, expected) in cases {
            assert_eq!(requested_steps(&request), expected, "{request:?}");
        }
    }

    use proptest::prelude::*;

    /// PDUs near the shape of the supported functions (and some arbitrary ones).
    fn pdu() -> impl Strategy<Value = Vec<u8>> {
        let function = prop_oneof![
            Just(0x01u8),
            Just(0x02),
            Just(0x03),
            Just(0x04),
            Just(0x05),
            Just(0x06),
            Just(0x0F),
            Just(0x10),
            any::<u8>(),
        ];
        (
            function,
            any::<u16>(),
            0u16..300,
            prop::option::of(any::<u8>()),
            prop::collection::vec(any::<u8>(), 0..260),
        )
            .prop_map(|(fc, address, quantity, byte_count, data)| {
                let mut pdu = vec![fc];
                pdu.extend_from_slice(&address.to_be_bytes());
                pdu.extend_from_slice(&quantity.to_be_bytes());
                let natural = match fc {
                    0x0F => Some(usize::from(quantity).div_ceil(8)),
                    0x10 => Some(2 * usize::from(quantity)),
                    _ => None,
                };
                if let Some(n) = natural {
                    let n = byte_count.map_or(n, usize::from).min(255);
                    pdu.push(n as u8);
                    pdu.extend(data.iter().copied().cycle().take(n));
                } else if let Some(extra) = byte_count.filter(|b| b % 4 == 0) {
                    pdu.push(extra);
                }
                pdu.truncate(MAX_GUARDED_PDU);
                pdu
            })
    }

    proptest! {
        /// Whatever the guard lets through, tokio-modbus's codec decodes (no error, no
        /// panic); whatever it refuses becomes the 10-byte marker frame.
        #[test]
        fn guarded_frames_always_decode(pdu in pdu(), transaction in any::<u16>(), unit in any::<u8>()) {
            let mut frame = transaction.to_be_bytes().to_vec();
            frame.extend_from_slice(&[0, 0]);
            frame.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
            frame.push(unit);
            frame.extend_from_slice(&pdu);
            let len = frame_len(&frame).unwrap().unwrap();
            prop_assert_eq!(len, frame.len());
            let mut out = [0; FRAME_CAP];
            let n = guard_frame(&frame, &mut out);
            let decoded = Request::try_from(Bytes::copy_from_slice(&out[MBAP_HEADER_LEN..n]));
            prop_assert!(decoded.is_ok(), "{:02X?} -> {:?}", pdu, decoded);
            if n != frame.len() || out[..n] != frame[..] {
                prop_assert_eq!(n, 10);
                prop_assert_eq!(out[7], GUARD_FUNCTION_CODE);
                prop_assert_eq!(out[8], pdu[0]);
            }
        }

        /// Arbitrary byte streams never panic the header parser.
        #[test]
        fn frame_len_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
            if let Ok(Some(len)) = frame_len(&bytes) {
                prop_assert!(len <= bytes.len() && (MBAP_HEADER_LEN + 1..=FRAME_CAP).contains(&len));
            }
        }
    }
}
