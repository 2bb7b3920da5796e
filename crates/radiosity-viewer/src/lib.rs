//! `radiosity view`: a live browser viewer of a [`radiosity::Session`]. The server steps the
//! solve in a background thread and streams the mesh and the radiosities to a three.js page as
//! binary WebSocket frames ([`protocol`]); the page walks through the scene, renders views on
//! the server, shows irradiance in false colour, and relights the scene by mixing one solution
//! per light group ([`lights`]). See `docs/viewer.md`.

mod assets;
pub mod lights;
pub mod protocol;
mod server;
mod worker;

use std::future::Future;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;

use radiosity::Session;

/// How the viewer is served.
#[derive(Clone, Debug)]
pub struct ViewerConfig {
    /// The address to listen on; loopback only by default. Any other address needs the token.
    pub listen: Option<IpAddr>,
    /// 0: a free port.
    pub port: u16,
    /// The scene's name, shown on the page.
    pub name: String,
}

/// Why the viewer could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    #[error("cannot listen on {addr}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error("the server failed: {0}")]
    Serve(std::io::Error),
    #[error("cannot start the async runtime: {0}")]
    Runtime(std::io::Error),
}

/// A bound viewer, not yet serving.
pub struct Viewer {
    listener: tokio::net::TcpListener,
    hub: Arc<worker::Hub>,
    app: server::App,
    solver: Option<std::thread::JoinHandle<()>>,
    /// The address bound.
    pub addr: SocketAddr,
    /// The URL to open (with the token where one is needed).
    pub url: String,
    /// The access token, when listening beyond loopback.
    pub token: Option<String>,
}

impl Viewer {
    /// Binds the address and starts the solve thread on `session`.
    pub async fn bind(session: Session, config: &ViewerConfig) -> Result<Viewer, ViewerError> {
        let ip = config.listen.unwrap_or(IpAddr::V4(Ipv4Addr::LOCALHOST));
        let addr = SocketAddr::new(ip, config.port);
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|source| ViewerError::Bind { addr, source })?;
        let addr = listener
            .local_addr()
            .map_err(|source| ViewerError::Bind { addr, source })?;
        // `--listen` given: a token, even on a loopback address (it may be shared).
        let token = config.listen.map(|_| new_token());
        let base = worker::Base {
            description: session.description().clone(),
            settings: *session.settings(),
        };
        let hub = worker::Hub::new(session, config.name.clone());
        worker::publish_mesh(&hub);
        let solver = {
            let hub = hub.clone();
            std::thread::Builder::new()
                .name("radiosity-view-solve".into())
                .spawn(move || worker::run(hub, base))
                .map_err(ViewerError::Runtime)?
        };
        let app = server::App::new(hub.clone(), token.clone(), config.listen.is_none());
        Ok(Viewer {
            listener,
            hub,
            app,
            solver: Some(solver),
            url: server::url(addr, token.as_deref()),
            addr,
            token,
        })
    }

    /// Serves until `shutdown` completes, then stops the solve thread.
    pub async fn run(mut self, shutdown: impl Future<Output = ()> + Send + 'static) -> Result<(), ViewerError> {
        let result = axum::serve(self.listener, server::router(self.app))
            .with_graceful_shutdown(shutdown)
            .await
            .map_err(ViewerError::Serve);
        self.hub.quit();
        if let Some(solver) = self.solver.take() {
            let _ = tokio::task::spawn_blocking(move || solver.join()).await;
        }
        result
    }

    /// The last update frame's size in bytes and the milliseconds it took to build.
    pub fn update_cost(&self) -> (usize, f64) {
        *worker::lock(&self.hub.last_update_cost)
    }
}

/// 128 random bits, hex.
fn new_token() -> String {
    let bits: u128 = rand::random();
    format!("{bits:032x}")
}

/// Serves `session` until `stop` is cancelled (the CLI cancels it on Ctrl-C), calling `ready`
/// with the viewer once it listens (to print the URL and open a browser).
pub fn serve(
    session: Session,
    config: &ViewerConfig,
    stop: radiosity::CancelToken,
    ready: impl FnOnce(&Viewer),
) -> Result<(), ViewerError> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(ViewerError::Runtime)?;
    runtime.block_on(async {
        let viewer = Viewer::bind(session, config).await?;
        ready(&viewer);
        viewer
            .run(async move {
                while !stop.is_cancelled() {
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                }
            })
            .await
    })
}
