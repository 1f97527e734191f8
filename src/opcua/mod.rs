//! `ecoscan run --opcua ADDR`: the running soft-PLC as an OPC UA server (async-opcua, server
//! side only), for HMIs, SCADA, historians and tools such as UaExpert.
//!
//! - [`bind`] takes the TCP port before the first scan, so a port in use ends the run
//!   before it starts, with the address in the message.
//! - [`Listener::serve`] builds the address space from the map (`space`) and serves it on a
//!   thread of its own (`opcua`, a current-thread tokio runtime), apart from the scan.
//! - The scan publishes a [`Snapshot`] at the end of each scan (atomics, no allocation, no
//!   waiting); the server's updater (`update`) reads it once per scan period and pushes
//!   what changed, with status codes and timestamps from `values`.
//! - Security: one endpoint, SecurityPolicy None, anonymous only; every variable is
//!   CurrentRead only, so a client's write is refused by the stack (BadUserAccessDenied)
//!   and never reaches the scan.
//! - [`Serving::shutdown`] cancels the server and joins its thread.
//!
//! The stack wants a PKI directory even without certificates: a directory of this process
//! in the system's temporary directory, removed at shutdown.
//!
//! Built only with the cargo feature `opcua` (on by default); without it [`bind`] refuses
//! ([`OpcUaError::NotBuilt`]) and nothing else can be reached. Nothing here panics.

#[cfg(feature = "opcua")]
mod server;
#[cfg(feature = "opcua")]
mod space;
#[cfg(feature = "opcua")]
mod update;
#[cfg(feature = "opcua")]
mod values;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use runtime::io_map::IoMap;
use runtime::snapshot::Snapshot;

/// The namespace of ecoscan's nodes.
#[cfg(feature = "opcua")]
pub const NAMESPACE_URI: &str = "urn:ecoscan:plc";

/// Why the OPC UA server cannot serve.
#[derive(Debug, thiserror::Error)]
pub enum OpcUaError {
    /// This ecoscan was built without the server.
    #[cfg(not(feature = "opcua"))]
    #[error(
        "--opcua {addr}: this ecoscan was built without the opcua feature (build it with `cargo build --features opcua`)"
    )]
    NotBuilt {
        /// The address asked for.
        addr: SocketAddr,
    },
    /// Another process listens on the address.
    #[cfg(feature = "opcua")]
    #[error("--opcua {addr}: the port is in use (another OPC UA server? choose another port)")]
    InUse {
        /// The address asked for.
        addr: SocketAddr,
    },
    /// The address cannot be bound for another reason.
    #[cfg(feature = "opcua")]
    #[error("--opcua {addr}: cannot listen: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The listener could not be handed to the server's runtime.
    #[cfg(feature = "opcua")]
    #[error("OPC UA server: the listener: {0}")]
    Listener(std::io::Error),
    /// The server's thread or runtime could not be started.
    #[cfg(feature = "opcua")]
    #[error("OPC UA server: cannot start its thread: {0}")]
    Thread(std::io::Error),
    /// The stack refused the configuration.
    #[cfg(feature = "opcua")]
    #[error("OPC UA server: {0}")]
    Build(String),
    /// The stack stopped serving with an error.
    #[cfg(feature = "opcua")]
    #[error("OPC UA server stopped: {0}")]
    Serve(String),
    /// The updater could not write a variable (a node of the address space is missing).
    #[cfg(feature = "opcua")]
    #[error("OPC UA server stopped: updating the variables failed: {0}")]
    Update(opcua::types::StatusCode),
    /// The server's thread panicked.
    #[cfg(feature = "opcua")]
    #[error("OPC UA server: its thread panicked")]
    Panicked,
}

/// The server's TCP port, bound ([`bind`]) and not yet served.
pub struct Listener {
    #[cfg(feature = "opcua")]
    inner: std::net::TcpListener,
    #[cfg(not(feature = "opcua"))]
    never: std::convert::Infallible,
}

/// Listen on `addr` for the server (before the first scan).
pub fn bind(addr: SocketAddr) -> Result<Listener, OpcUaError> {
    #[cfg(feature = "opcua")]
    return server::bind(addr).map(|inner| Listener { inner });
    #[cfg(not(feature = "opcua"))]
    Err(OpcUaError::NotBuilt { addr })
}

impl Listener {
    /// Serve `map`'s address space, kept current from `snapshot` every `period` (the scan's
    /// period in wall time); `controller` is the controller's name. Returns once the
    /// address space is built and the server accepts connections.
    pub fn serve(
        self,
        map: &IoMap,
        controller: &str,
        snapshot: Arc<Snapshot>,
        period: Duration,
    ) -> Result<Serving, OpcUaError> {
        #[cfg(feature = "opcua")]
        return server::OpcUaServer::start(self.inner, map, controller, snapshot, period)
            .map(|inner| Serving { inner });
        #[cfg(not(feature = "opcua"))]
        {
            let _ = (map, controller, snapshot, period);
            match self.never {}
        }
    }
}

/// The server, running.
pub struct Serving {
    #[cfg(feature = "opcua")]
    inner: server::OpcUaServer,
    #[cfg(not(feature = "opcua"))]
    never: std::convert::Infallible,
}

impl Serving {
    /// The endpoint's URL, e.g. `opc.tcp://127.0.0.1:4840/`.
    pub fn url(&self) -> &str {
        #[cfg(feature = "opcua")]
        return self.inner.url();
        #[cfg(not(feature = "opcua"))]
        match self.never {}
    }

    /// Stop serving (clients are disconnected) and join the server's thread.
    pub fn shutdown(self) -> Result<(), OpcUaError> {
        #[cfg(feature = "opcua")]
        return self.inner.shutdown();
        #[cfg(not(feature = "opcua"))]
        match self.never {}
    }
}
