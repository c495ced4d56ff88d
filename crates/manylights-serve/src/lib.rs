//! The manylights render service (`manylights serve`): scenes uploaded over HTTP, rendered
//! in the background by a job queue at a quality preset or a time, and shown in a web
//! render gallery — the course's closing system, on the library's session API.
//!
//! ```text
//!  HTTP (axum, tokio) ──► api ──► store (SQLite | PostgreSQL)
//!        │                 │
//!        │                 └─► upload: multipart → confined files / bundle → scene::load
//!        └── gallery (/)   runner: claims queued jobs → Session on its own threads → files
//! ```
//!
//! The async runtime only answers requests; loading and rendering run on blocking threads
//! and the library's own thread pool. Every file is written under the data folder, images
//! atomically (a temporary file renamed into place) before the job is marked done, so a
//! half-written image is never served. A job that was rendering when the server died is
//! queued again at start (once).

pub mod api;
pub mod auth;
pub mod client;
pub mod error;
mod gallery;
pub mod runner;
pub mod store;
pub mod upload;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use error::{ApiError, ApiResult};
pub use store::Store;

/// What the service accepts (each over it is a clear 4xx error).
#[derive(Clone, Debug)]
pub struct Limits {
    /// Bytes of one upload request.
    pub upload_bytes: u64,
    /// Files in one upload or bundle.
    pub files: usize,
    /// Bytes a bundle unpacks to.
    pub unpacked_bytes: u64,
    /// Longest image side and most pixels of a job.
    pub side: usize,
    pub pixels: usize,
    /// Longest time budget, seconds.
    pub time: f64,
    /// Most samples per pixel a job may ask.
    pub spp: u32,
    /// Jobs one user may have queued or running.
    pub queued_per_user: i64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            upload_bytes: 512 << 20,
            files: 10_000,
            unpacked_bytes: 2 << 30,
            side: 8192,
            pixels: 8192 * 8192,
            time: 3600.0,
            spp: 1 << 16,
            queued_per_user: 64,
        }
    }
}

/// How the service runs.
#[derive(Clone, Debug)]
pub struct Config {
    pub listen: SocketAddr,
    /// Where scenes, images and the SQLite database live.
    pub data: PathBuf,
    /// `sqlite://…` or `postgres://…`; None: SQLite in `data`.
    pub database: Option<String>,
    /// One local user, no tokens.
    pub open: bool,
    /// Renders at once.
    pub concurrent: usize,
    /// Threads per render (0: all cores).
    pub threads: usize,
    pub limits: Limits,
    /// Render jobs across a Ray cluster at this address (`HOST:PORT`, or `local:N` for N
    /// local workers) with `python -m manylights.distributed`; None: on this machine.
    pub ray: Option<String>,
    /// The interpreter with the `manylights[distributed]` package, for `ray`.
    pub python: String,
}

impl Config {
    pub fn new(data: PathBuf) -> Config {
        Config {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            data,
            database: None,
            open: false,
            concurrent: 1,
            threads: 0,
            limits: Limits::default(),
            ray: None,
            python: "python3".into(),
        }
    }

    pub fn database_url(&self) -> String {
        match &self.database {
            Some(u) => u.clone(),
            None => format!("sqlite://{}", self.data.join("manylights.db").display()),
        }
    }

    pub fn scenes_dir(&self) -> PathBuf {
        self.data.join("scenes")
    }

    pub fn jobs_dir(&self) -> PathBuf {
        self.data.join("jobs")
    }

    pub fn tmp_dir(&self) -> PathBuf {
        self.data.join("tmp")
    }
}

/// What every request handler shares.
pub struct AppState {
    pub config: Config,
    pub store: Store,
    pub hub: runner::Hub,
    /// The local user of `--open` mode.
    pub open_user: Option<store::User>,
    /// Held from counting a user's active jobs to queueing the new one, so that
    /// submissions at the same moment cannot pass the limit together.
    pub submitting: tokio::sync::Mutex<()>,
}

pub type Shared = Arc<AppState>;

/// Creates the data folder's layout and opens the database.
pub async fn open(config: Config) -> anyhow::Result<Shared> {
    for d in [
        config.data.clone(),
        config.scenes_dir(),
        config.jobs_dir(),
        config.tmp_dir(),
    ] {
        std::fs::create_dir_all(&d)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", d.display()))?;
    }
    // uploads that were half received when the server stopped
    clear_dir(&config.tmp_dir());
    let url = config.database_url();
    let store = Store::open(&url)
        .await
        .map_err(|e| anyhow::anyhow!("cannot open the database {}: {e}", redact(&url)))?;
    let open_user = if config.open {
        Some(auth::local_user(&store).await?)
    } else {
        None
    };
    Ok(Arc::new(AppState {
        hub: runner::Hub::new(config.concurrent),
        config,
        store,
        open_user,
        submitting: tokio::sync::Mutex::new(()),
    }))
}

/// The database URL without its password, for messages.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let creds = &url[s + 3..at];
            match creds.find(':') {
                Some(c) => format!("{}{}:***{}", &url[..s + 3], &creds[..c], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

fn clear_dir(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let p = e.path();
            let _ = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
        }
    }
}

/// Runs the service until Ctrl-C (or SIGTERM): re-queues the jobs a stopped server left
/// running, starts the renderer and answers requests on `config.listen`.
pub async fn serve(config: Config) -> anyhow::Result<()> {
    if let Some(ray) = &config.ray {
        check_ray(&config.python, ray)?;
    }
    let listener = tokio::net::TcpListener::bind(config.listen)
        .await
        .map_err(|e| anyhow::anyhow!("cannot listen on {}: {e}", config.listen))?;
    let state = open(config).await?;
    let addr = listener.local_addr()?;
    let (queued, failed) = state.store.recover(2).await?;
    if queued + failed > 0 {
        eprintln!(
            "manylights serve: {queued} job(s) that were rendering when the server stopped are \
             queued again{}",
            if failed > 0 {
                format!(", {failed} failed (the server had stopped on them twice)")
            } else {
                String::new()
            }
        );
    }
    runner::start(state.clone());
    let mode = if state.config.open {
        "open mode: no token needed".to_string()
    } else {
        "API tokens: manylights serve token create NAME".to_string()
    };
    let mode = match &state.config.ray {
        Some(r) => format!("{mode}; rendering on Ray at {r}"),
        None => mode,
    };
    // the line a script waits for
    println!("manylights serve: listening on http://{addr} ({mode})");
    axum::serve(listener, api::router(state.clone()))
        .with_graceful_shutdown(shutdown())
        .await?;
    // the renders stop between tiles and queue their jobs again before the database closes
    let n = state.hub.running();
    if n > 0 {
        eprintln!("manylights serve: stopping {n} render(s); their jobs are queued again");
    }
    state.hub.cancel_all();
    for _ in 0..600 {
        if state.hub.running() == 0 {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    state.store.close().await;
    Ok(())
}

/// That `ray` is an address or `local:N`, and that `python` has the distributed package:
/// a clear error at start, not a failed first job.
fn check_ray(python: &str, ray: &str) -> anyhow::Result<()> {
    runner::check_ray_address(ray).map_err(anyhow::Error::msg)?;
    let out = std::process::Command::new(python)
        .args(["-c", "import manylights.distributed, ray"])
        .output()
        .map_err(|e| anyhow::anyhow!("--ray runs '{python}' (MANYLIGHTS_PYTHON names it): {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        anyhow::bail!(
            "--ray needs manylights and Ray in '{python}' (pip install \"./crates/manylights-py[distributed]\"; MANYLIGHTS_PYTHON names the interpreter): {}",
            err.lines().last().unwrap_or("")
        );
    }
    Ok(())
}

async fn shutdown() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
        let term = async {
            match term.as_mut() {
                Some(t) => {
                    t.recv().await;
                }
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term => {}
        }
    }
    #[cfg(not(unix))]
    let _ = ctrl_c.await;
}

/// Creates a user named `name` and returns its API token (shown once: only its hash is
/// kept).
pub async fn create_token(config: &Config, name: &str) -> anyhow::Result<String> {
    let state = open(config.clone()).await?;
    let token = auth::create_user(&state.store, name).await?;
    state.store.close().await;
    Ok(token)
}
