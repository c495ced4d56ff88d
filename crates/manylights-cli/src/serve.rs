//! `manylights serve`: the render service (HTTP API and web render gallery), and its
//! token command.

use anyhow::Result;
use manylights_serve::{Config, Limits};
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    long_about = "Run the render service: scenes uploaded over HTTP are rendered in the background \
        at a quality preset or a time, and shown in a web render gallery at http://LISTEN/.\n\n\
        The API (JSON, described at /api/openapi.json) needs a token per user \
        ('manylights serve token create NAME'), sent as 'Authorization: Bearer TOKEN'; \
        --open serves one local user without tokens. Scenes, images and the SQLite database \
        live under --data; --database postgres://… keeps the database in PostgreSQL instead."
)]
pub struct ServeArgs {
    #[command(subcommand)]
    pub action: Option<ServeCmd>,
    /// Address to listen on (keep it on 127.0.0.1 unless a proxy with TLS is in front).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// Folder of scenes, images and the SQLite database (created if missing).
    #[arg(
        long,
        value_name = "DIR",
        default_value = "manylights-data",
        global = true
    )]
    pub data: PathBuf,
    /// Database URL: sqlite://PATH or postgres://USER:PASSWORD@HOST/DB [default: SQLite in --data].
    #[arg(long, value_name = "URL", global = true)]
    pub database: Option<String>,
    /// One local user and no tokens (a single person's machine).
    #[arg(long)]
    pub open: bool,
    /// Renders at once (each uses --threads).
    #[arg(long, default_value_t = 1)]
    pub concurrent: usize,
    /// Threads per render (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Largest upload in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 512)]
    pub max_upload: u64,
    /// Most bytes a bundle may unpack to, in MiB.
    #[arg(long, value_name = "MIB", default_value_t = 2048)]
    pub max_unpacked: u64,
    /// Most files in an upload or bundle.
    #[arg(long, default_value_t = 10_000)]
    pub max_files: usize,
    /// Longest image side a job may ask.
    #[arg(long, value_name = "PIXELS", default_value_t = 8192)]
    pub max_side: usize,
    /// Longest time budget a job may ask, in seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 3600.0)]
    pub max_time: f64,
    /// Jobs one user may have queued or rendering.
    #[arg(long, default_value_t = 64)]
    pub max_queued: i64,
    /// Render jobs across a Ray cluster (HOST:PORT, or local:N for N local workers) with
    /// python -m manylights.distributed, from the interpreter MANYLIGHTS_PYTHON names
    /// [default: python3]; jobs with a time budget still render here.
    #[arg(long, value_name = "ADDRESS")]
    pub ray: Option<String>,
}

#[derive(clap::Subcommand)]
pub enum ServeCmd {
    /// Manage API tokens.
    #[command(subcommand)]
    Token(TokenCmd),
}

#[derive(clap::Subcommand)]
pub enum TokenCmd {
    /// Make a user and print its token (shown once: only its hash is kept).
    Create {
        /// The user's name.
        name: String,
    },
}

pub fn cmd_serve(a: ServeArgs) -> Result<()> {
    let limits = Limits {
        upload_bytes: a.max_upload << 20,
        unpacked_bytes: a.max_unpacked << 20,
        files: a.max_files,
        side: a.max_side,
        pixels: a.max_side.saturating_mul(a.max_side),
        time: a.max_time,
        queued_per_user: a.max_queued,
        ..Limits::default()
    };
    let config = Config {
        listen: a.listen,
        data: a.data,
        database: a.database,
        open: a.open,
        concurrent: a.concurrent.max(1),
        threads: a.threads,
        limits,
        ray: a.ray,
        python: std::env::var("MANYLIGHTS_PYTHON").unwrap_or_else(|_| "python3".into()),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    match a.action {
        None => runtime.block_on(manylights_serve::serve(config)),
        Some(ServeCmd::Token(TokenCmd::Create { name })) => {
            let token = runtime.block_on(manylights_serve::create_token(&config, &name))?;
            eprintln!("token for '{name}' (shown once; send it as 'Authorization: Bearer TOKEN'):");
            println!("{token}");
            Ok(())
        }
    }
}
