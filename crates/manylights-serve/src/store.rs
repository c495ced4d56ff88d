//! The database: users and their tokens, scenes, jobs. One set of queries for SQLite (the
//! default, a file in the data folder) and PostgreSQL (`--database postgres://…`), through
//! sqlx's runtime-chosen driver; the schema uses only types both know (TEXT, BIGINT,
//! DOUBLE PRECISION), ids are made here, times are milliseconds since 1970.

use serde::Serialize;
use sqlx::any::{AnyPoolOptions, AnyRow};
use sqlx::{AnyPool, Row};

/// The tables, created when missing.
const SCHEMA: &[&str] = &[
    "CREATE TABLE IF NOT EXISTS users (
        id TEXT PRIMARY KEY,
        name TEXT NOT NULL,
        token_hash TEXT NOT NULL UNIQUE,
        created BIGINT NOT NULL)",
    "CREATE TABLE IF NOT EXISTS scenes (
        id TEXT PRIMARY KEY,
        user_id TEXT NOT NULL,
        name TEXT NOT NULL,
        main_file TEXT NOT NULL,
        summary TEXT NOT NULL,
        bytes BIGINT NOT NULL,
        created BIGINT NOT NULL)",
    "CREATE TABLE IF NOT EXISTS jobs (
        id TEXT PRIMARY KEY,
        user_id TEXT NOT NULL,
        scene_id TEXT NOT NULL,
        request TEXT NOT NULL,
        state TEXT NOT NULL,
        priority BIGINT NOT NULL,
        attempts BIGINT NOT NULL,
        progress DOUBLE PRECISION NOT NULL,
        created BIGINT NOT NULL,
        started BIGINT,
        finished BIGINT,
        error TEXT,
        result TEXT,
        idempotency_key TEXT,
        parent TEXT)",
    "CREATE INDEX IF NOT EXISTS jobs_by_user ON jobs (user_id, created)",
    "CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs (state, priority, created)",
    "CREATE UNIQUE INDEX IF NOT EXISTS jobs_idempotent ON jobs (user_id, idempotency_key)",
    "CREATE INDEX IF NOT EXISTS scenes_by_user ON scenes (user_id, created)",
];

/// A job's states: `queued → running → done | failed | cancelled`.
pub const QUEUED: &str = "queued";
pub const RUNNING: &str = "running";
pub const DONE: &str = "done";
pub const FAILED: &str = "failed";
pub const CANCELLED: &str = "cancelled";

#[derive(Clone)]
pub struct Store {
    pool: AnyPool,
}

#[derive(Clone, Debug, Serialize)]
pub struct User {
    pub id: String,
    pub name: String,
}

#[derive(Clone, Debug)]
pub struct SceneRow {
    pub id: String,
    pub user_id: String,
    pub name: String,
    /// The scene file, relative to the scene's folder.
    pub main_file: String,
    /// JSON: the `info` summary and the loader's warnings.
    pub summary: String,
    pub bytes: i64,
    pub created: i64,
}

#[derive(Clone, Debug)]
pub struct JobRow {
    pub id: String,
    pub user_id: String,
    pub scene_id: String,
    /// JSON: the job's request, checked.
    pub request: String,
    pub state: String,
    pub priority: i64,
    pub attempts: i64,
    pub progress: f64,
    pub created: i64,
    pub started: Option<i64>,
    pub finished: Option<i64>,
    pub error: Option<String>,
    /// JSON: the finished render's figures (seconds, spp, predicted error…).
    pub result: Option<String>,
    pub idempotency_key: Option<String>,
    /// The job this one re-renders.
    pub parent: Option<String>,
}

pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

fn scene_row(r: &AnyRow) -> Result<SceneRow, sqlx::Error> {
    Ok(SceneRow {
        id: r.try_get("id")?,
        user_id: r.try_get("user_id")?,
        name: r.try_get("name")?,
        main_file: r.try_get("main_file")?,
        summary: r.try_get("summary")?,
        bytes: r.try_get("bytes")?,
        created: r.try_get("created")?,
    })
}

fn job_row(r: &AnyRow) -> Result<JobRow, sqlx::Error> {
    Ok(JobRow {
        id: r.try_get("id")?,
        user_id: r.try_get("user_id")?,
        scene_id: r.try_get("scene_id")?,
        request: r.try_get("request")?,
        state: r.try_get("state")?,
        priority: r.try_get("priority")?,
        attempts: r.try_get("attempts")?,
        progress: r.try_get("progress")?,
        created: r.try_get("created")?,
        started: r.try_get("started")?,
        finished: r.try_get("finished")?,
        error: r.try_get("error")?,
        result: r.try_get("result")?,
        idempotency_key: r.try_get("idempotency_key")?,
        parent: r.try_get("parent")?,
    })
}

/// `SELECT <every job column> FROM jobs <rest>`, as one literal (sqlx takes only static
/// SQL, so that no value is ever spliced into a query).
macro_rules! select_jobs {
    ($rest:literal) => {
        concat!(
            "SELECT id, user_id, scene_id, request, state, priority, attempts, progress, \
             created, started, finished, error, result, idempotency_key, parent FROM jobs ",
            $rest
        )
    };
}

impl Store {
    /// Opens (creating where missing) the database at `url`: `sqlite://PATH` or
    /// `postgres://…`.
    pub async fn open(url: &str) -> Result<Store, sqlx::Error> {
        sqlx::any::install_default_drivers();
        let url = if url.starts_with("sqlite:") && !url.contains('?') {
            format!("{url}?mode=rwc")
        } else {
            url.to_string()
        };
        let sqlite = url.starts_with("sqlite:");
        let pool = AnyPoolOptions::new()
            // one writer at a time is SQLite's way; a few connections for Postgres
            .max_connections(if sqlite { 1 } else { 8 })
            .acquire_timeout(std::time::Duration::from_secs(10))
            .connect(&url)
            .await?;
        if sqlite {
            sqlx::query("PRAGMA journal_mode=WAL")
                .execute(&pool)
                .await?;
            sqlx::query("PRAGMA synchronous=NORMAL")
                .execute(&pool)
                .await?;
        }
        for s in SCHEMA {
            sqlx::query(*s).execute(&pool).await?;
        }
        Ok(Store { pool })
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }

    // --- users ---

    pub async fn add_user(
        &self,
        id: &str,
        name: &str,
        token_hash: &str,
    ) -> Result<(), sqlx::Error> {
        sqlx::query("INSERT INTO users (id, name, token_hash, created) VALUES ($1, $2, $3, $4)")
            .bind(id)
            .bind(name)
            .bind(token_hash)
            .bind(now_ms())
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    pub async fn user_by_token(&self, token_hash: &str) -> Result<Option<User>, sqlx::Error> {
        let row = sqlx::query("SELECT id, name FROM users WHERE token_hash = $1")
            .bind(token_hash)
            .fetch_optional(&self.pool)
            .await?;
        row.map(|r| {
            Ok(User {
                id: r.try_get("id")?,
                name: r.try_get("name")?,
            })
        })
        .transpose()
    }

    pub async fn user_by_id(&self, id: &str) -> Result<Option<User>, sqlx::Error> {
        let row = sqlx::query("SELECT id, name FROM users WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.map(|r| {
            Ok(User {
                id: r.try_get("id")?,
                name: r.try_get("name")?,
            })
        })
        .transpose()
    }

    // --- scenes ---

    pub async fn add_scene(&self, s: &SceneRow) -> Result<(), sqlx::Error> {
        sqlx::query(
            "INSERT INTO scenes (id, user_id, name, main_file, summary, bytes, created) \
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        )
        .bind(&s.id)
        .bind(&s.user_id)
        .bind(&s.name)
        .bind(&s.main_file)
        .bind(&s.summary)
        .bind(s.bytes)
        .bind(s.created)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// The scene `id` if it is `user`'s.
    pub async fn scene(&self, user: &str, id: &str) -> Result<Option<SceneRow>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM scenes WHERE id = $1 AND user_id = $2")
            .bind(id)
            .bind(user)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(scene_row).transpose()
    }

    /// Any user's scene `id` (for the renderer).
    pub async fn scene_any(&self, id: &str) -> Result<Option<SceneRow>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM scenes WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(scene_row).transpose()
    }

    pub async fn scenes(&self, user: &str) -> Result<Vec<SceneRow>, sqlx::Error> {
        let rows = sqlx::query("SELECT * FROM scenes WHERE user_id = $1 ORDER BY created DESC")
            .bind(user)
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(scene_row).collect()
    }

    // --- jobs ---

    pub async fn add_job(&self, j: &JobRow) -> Result<(), sqlx::Error> {
        sqlx::query(
            "INSERT INTO jobs (id, user_id, scene_id, request, state, priority, attempts, \
             progress, created, idempotency_key, parent) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)",
        )
        .bind(&j.id)
        .bind(&j.user_id)
        .bind(&j.scene_id)
        .bind(&j.request)
        .bind(&j.state)
        .bind(j.priority)
        .bind(j.attempts)
        .bind(j.progress)
        .bind(j.created)
        .bind(&j.idempotency_key)
        .bind(&j.parent)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// The job `id` if it is `user`'s.
    pub async fn job(&self, user: &str, id: &str) -> Result<Option<JobRow>, sqlx::Error> {
        let row = sqlx::query(select_jobs!("WHERE id = $1 AND user_id = $2"))
            .bind(id)
            .bind(user)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_row).transpose()
    }

    pub async fn job_by_key(&self, user: &str, key: &str) -> Result<Option<JobRow>, sqlx::Error> {
        let row = sqlx::query(select_jobs!("WHERE user_id = $1 AND idempotency_key = $2"))
            .bind(user)
            .bind(key)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_row).transpose()
    }

    pub async fn jobs(&self, user: &str, limit: i64) -> Result<Vec<JobRow>, sqlx::Error> {
        let rows = sqlx::query(select_jobs!(
            "WHERE user_id = $1 ORDER BY created DESC, id LIMIT $2"
        ))
        .bind(user)
        .bind(limit)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(job_row).collect()
    }

    /// Jobs of `user` waiting or rendering.
    pub async fn active_jobs(&self, user: &str) -> Result<i64, sqlx::Error> {
        let r = sqlx::query(
            "SELECT COUNT(*) AS n FROM jobs WHERE user_id = $1 AND state IN ('queued', 'running')",
        )
        .bind(user)
        .fetch_one(&self.pool)
        .await?;
        r.try_get("n")
    }

    /// Takes the next queued job (highest priority, then oldest) and marks it running.
    pub async fn claim_next(&self) -> Result<Option<JobRow>, sqlx::Error> {
        loop {
            let q =
                select_jobs!("WHERE state = 'queued' ORDER BY priority DESC, created, id LIMIT 1");
            let Some(row) = sqlx::query(q).fetch_optional(&self.pool).await? else {
                return Ok(None);
            };
            let mut job = job_row(&row)?;
            let started = now_ms();
            let done = sqlx::query(
                "UPDATE jobs SET state = 'running', started = $1, attempts = attempts + 1 \
                 WHERE id = $2 AND state = 'queued'",
            )
            .bind(started)
            .bind(&job.id)
            .execute(&self.pool)
            .await?;
            if done.rows_affected() == 1 {
                job.state = RUNNING.into();
                job.started = Some(started);
                job.attempts += 1;
                return Ok(Some(job));
            }
            // cancelled in between: look again
        }
    }

    /// Ends job `id` in `state` (done, failed, cancelled) with its last progress, if it
    /// is not ended yet.
    pub async fn finish_job(
        &self,
        id: &str,
        state: &str,
        error: Option<&str>,
        result: Option<&str>,
        progress: f64,
    ) -> Result<bool, sqlx::Error> {
        let r = sqlx::query(
            "UPDATE jobs SET state = $1, error = $2, result = $3, finished = $4, progress = $5 \
             WHERE id = $6 AND state IN ('queued', 'running')",
        )
        .bind(state)
        .bind(error)
        .bind(result)
        .bind(now_ms())
        .bind(progress)
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(r.rows_affected() == 1)
    }

    pub async fn set_progress(&self, id: &str, progress: f64) -> Result<(), sqlx::Error> {
        sqlx::query("UPDATE jobs SET progress = $1 WHERE id = $2 AND state = 'running'")
            .bind(progress)
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// A job stopped by the server's own shutdown goes back to the queue, that try not
    /// counted (it was not the job's doing); nothing where it is no longer running (a
    /// user's cancel came first).
    pub async fn requeue(&self, id: &str) -> Result<(), sqlx::Error> {
        sqlx::query(
            "UPDATE jobs SET state = 'queued', progress = 0.0, started = NULL, \
             attempts = attempts - 1 WHERE id = $1 AND state = 'running'",
        )
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// At start: the jobs that were rendering when the server stopped are queued again
    /// (once: a job the server stopped on twice fails). Returns (re-queued, failed).
    pub async fn recover(&self, max_attempts: i64) -> Result<(u64, u64), sqlx::Error> {
        let failed = sqlx::query(
            "UPDATE jobs SET state = 'failed', finished = $1, \
             error = 'the server stopped while rendering this job, on every try' \
             WHERE state = 'running' AND attempts >= $2",
        )
        .bind(now_ms())
        .bind(max_attempts)
        .execute(&self.pool)
        .await?
        .rows_affected();
        let queued = sqlx::query(
            "UPDATE jobs SET state = 'queued', progress = 0.0, started = NULL \
             WHERE state = 'running'",
        )
        .execute(&self.pool)
        .await?
        .rows_affected();
        Ok((queued, failed))
    }
}
