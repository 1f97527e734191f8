//! The server proper: the stack's configuration, its thread and runtime, start and
//! shutdown. Nothing here panics; the stack's builder does when the process's current
//! directory is gone (its default configuration reads it), on the server's thread, which
//! [`OpcUaServer::start`] then reports as [`OpcUaError::Panicked`].

use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use opcua::server::diagnostics::NamespaceMetadata;
use opcua::server::node_manager::memory::{SimpleNodeManager, simple_node_manager};
use opcua::server::{ServerBuilder, ServerHandle};
use runtime::io_map::IoMap;
use runtime::snapshot::Snapshot;

use super::update::Updater;
use super::values::WallClock;
use super::{NAMESPACE_URI, OpcUaError, space};

/// Listen on `addr` for the server (before the first scan).
pub fn bind(addr: SocketAddr) -> Result<TcpListener, OpcUaError> {
    let listener = TcpListener::bind(addr).map_err(|source| match source.kind() {
        std::io::ErrorKind::AddrInUse => OpcUaError::InUse { addr },
        _ => OpcUaError::Bind { addr, source },
    })?;
    listener
        .set_nonblocking(true)
        .map_err(OpcUaError::Listener)?;
    Ok(listener)
}

/// The server, running on its own thread.
pub struct OpcUaServer {
    handle: ServerHandle,
    thread: JoinHandle<Result<(), OpcUaError>>,
    url: String,
    pki: PathBuf,
}

impl OpcUaServer {
    /// Serve `map`'s address space on `listener` (from [`bind`]), kept current from
    /// `snapshot` every `period` (the scan's period in wall time); `controller` is the
    /// controller's name. Returns once the address space is built and the server accepts
    /// connections.
    pub fn start(
        listener: TcpListener,
        map: &IoMap,
        controller: &str,
        snapshot: Arc<Snapshot>,
        period: Duration,
    ) -> Result<OpcUaServer, OpcUaError> {
        let local = listener.local_addr().map_err(OpcUaError::Listener)?;
        let url = format!("opc.tcp://{local}/");
        let pki = std::env::temp_dir().join(format!("ecoscan-opcua-pki-{}", std::process::id()));
        let config = Config {
            local,
            pki: pki.clone(),
            map: map.clone(),
            controller: controller.to_owned(),
            period,
        };
        let (ready, started) = mpsc::sync_channel(1);
        let thread = std::thread::Builder::new()
            .name("opcua".to_owned())
            .spawn(move || serve(listener, config, snapshot, &ready))
            .map_err(OpcUaError::Thread)?;
        match started.recv() {
            Ok(handle) => Ok(OpcUaServer {
                handle,
                thread,
                url,
                pki,
            }),
            // The thread ended before it was ready: its result says why.
            Err(mpsc::RecvError) => {
                // Best effort, as in `shutdown`.
                let _ = std::fs::remove_dir_all(&pki);
                Err(match thread.join() {
                    Ok(Err(e)) => e,
                    Ok(Ok(())) => OpcUaError::Serve("ended before it served".to_owned()),
                    Err(_) => OpcUaError::Panicked,
                })
            }
        }
    }

    /// The endpoint's URL, e.g. `opc.tcp://127.0.0.1:4840/`.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Stop serving (clients are disconnected), join the thread, remove the PKI directory.
    pub fn shutdown(self) -> Result<(), OpcUaError> {
        self.handle.cancel();
        let served = self.thread.join().unwrap_or(Err(OpcUaError::Panicked));
        // Best effort: it holds two empty directories, and a failure to remove them is no
        // failure of the run.
        let _ = std::fs::remove_dir_all(&self.pki);
        served
    }
}

/// What the server thread needs.
struct Config {
    local: SocketAddr,
    pki: PathBuf,
    map: IoMap,
    controller: String,
    period: Duration,
}

/// The server thread: build, report ready, serve until cancelled.
fn serve(
    listener: TcpListener,
    config: Config,
    snapshot: Arc<Snapshot>,
    ready: &mpsc::SyncSender<ServerHandle>,
) -> Result<(), OpcUaError> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(OpcUaError::Thread)?;
    runtime.block_on(async move {
        // Sampling and publishing as fast as the scan, never faster than 1 ms.
        let period = config.period.max(Duration::from_millis(1));
        let period_ms = period.as_secs_f64() * 1000.0;
        let mut builder = ServerBuilder::new_anonymous("ecoscan")
            .application_uri("urn:ecoscan")
            .product_uri("urn:ecoscan")
            .host(config.local.ip().to_string())
            .port(config.local.port())
            .pki_dir(&config.pki)
            .create_sample_keypair(false)
            .diagnostics_enabled(false)
            .subscription_poll_interval_ms(period.as_millis().max(1) as u64)
            .with_node_manager(simple_node_manager(
                NamespaceMetadata {
                    namespace_uri: NAMESPACE_URI.to_owned(),
                    ..NamespaceMetadata::default()
                },
                "ecoscan",
            ));
        builder.limits_mut().subscriptions.min_sampling_interval_ms = period_ms;
        builder
            .limits_mut()
            .subscriptions
            .min_publishing_interval_ms = period_ms;
        let (server, handle) = builder.build().map_err(OpcUaError::Build)?;
        let nodes = handle
            .node_managers()
            .get_of_type::<SimpleNodeManager>()
            .ok_or_else(|| OpcUaError::Build("no node manager".to_owned()))?;
        let ns = handle
            .get_namespace_index(NAMESPACE_URI)
            .ok_or_else(|| OpcUaError::Build(format!("no namespace {NAMESPACE_URI}")))?;
        let published = {
            let mut space = nodes.address_space().write();
            space::build(&mut space, ns, &config.map, &config.controller, period_ms)
        };
        let updater = Updater::new(published, snapshot, WallClock::anchor());
        let listener = tokio::net::TcpListener::from_std(listener).map_err(OpcUaError::Listener)?;
        // The receiver waits in `start`; if it is gone there is nobody to serve for.
        if ready.send(handle.clone()).is_err() {
            return Ok(());
        }
        let subscriptions = Arc::clone(handle.subscriptions());
        tokio::select! {
            served = server.run_with(listener) => served.map_err(|e| {
                // Said when it happens, not only at the end of the run.
                tracing::error!("OPC UA server stopped serving: {e}");
                OpcUaError::Serve(e)
            }),
            failed = updater.run(nodes, subscriptions, period) => {
                tracing::error!("OPC UA server: updating the variables failed: {failed}");
                Err(OpcUaError::Update(failed))
            }
        }
    })
}
