//! The renderer of the job queue: takes queued jobs (highest priority, oldest first), as
//! many at once as `--concurrent` allows, and renders each with the library's session on
//! blocking threads (never on the async runtime). While a job renders, its progress and
//! the latest pass's image live here, in the [`Hub`], and go to whoever watches its
//! events; its images are written atomically before the job is marked done.

use crate::error::{ApiError, ApiResult};
use crate::store::{self, JobRow};
use crate::{Limits, Shared};
use manylights::auto::Quality;
use manylights::image::Image;
use manylights::scene::{self, LoadOptions, Scene};
use manylights::session::{Options, Progress, Session, INTEGRATORS};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, Notify, Semaphore};

/// What a job is to render: the body of `POST /api/jobs`, checked by [`JobRequest::check`].
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JobRequest {
    pub scene: String,
    /// `preview`, `draft`, `good` or `final` (the automatic pipeline's levels).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quality: Option<String>,
    /// A time budget in seconds, instead of or with a quality.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<f64>,
    /// `WxH`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolution: Option<String>,
    /// The scene's camera by name (formats with several).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<String>,
    /// An expert's method (`auto`, `path`, `mdlc`…; default `auto`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spp: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Larger renders first (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub priority: Option<i64>,
}

/// `WxH` as numbers.
pub fn parse_resolution(s: &str) -> Option<(usize, usize)> {
    let (w, h) = s.trim().split_once(['x', 'X'])?;
    Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
}

impl JobRequest {
    /// Checks every field against the limits (the scene's own checks come when it renders).
    pub fn check(&self, limits: &Limits) -> ApiResult<()> {
        let bad = |field: &'static str, msg: String| Err(ApiError::bad_request(msg).field(field));
        if let Some(q) = &self.quality {
            if Quality::parse(q).is_none() {
                return bad(
                    "quality",
                    format!("unknown quality '{q}': expected preview, draft, good or final"),
                );
            }
        }
        if let Some(t) = self.time {
            if !(t.is_finite() && t > 0.0 && t <= limits.time) {
                return bad(
                    "time",
                    format!(
                        "time {t}: expected seconds above 0 and at most {}",
                        limits.time
                    ),
                );
            }
        }
        if let Some(r) = &self.resolution {
            let Some((w, h)) = parse_resolution(r) else {
                return bad(
                    "resolution",
                    format!("resolution '{r}': expected WIDTHxHEIGHT, e.g. 640x480"),
                );
            };
            if w == 0 || h == 0 || w > limits.side || h > limits.side || w * h > limits.pixels {
                return bad(
                    "resolution",
                    format!(
                        "resolution {w}x{h}: each side must be 1 … {} and the image at most {} pixels",
                        limits.side, limits.pixels
                    ),
                );
            }
        }
        if let Some(i) = &self.integrator {
            if !INTEGRATORS.contains(&i.as_str()) {
                return bad(
                    "integrator",
                    format!(
                        "unknown integrator '{i}': expected one of {}",
                        INTEGRATORS.join(", ")
                    ),
                );
            }
        }
        if let Some(s) = self.spp {
            if s == 0 || s > limits.spp {
                return bad("spp", format!("spp {s}: expected 1 … {}", limits.spp));
            }
        }
        if let Some(c) = &self.camera {
            if c.len() > 200 {
                return bad("camera", "a camera name is at most 200 bytes".into());
            }
        }
        if let Some(p) = self.priority {
            if !(-1000..=1000).contains(&p) {
                return bad("priority", format!("priority {p}: expected -1000 … 1000"));
            }
        }
        Ok(())
    }

    /// The library's options for this request (the render's threads from the server).
    pub fn options(&self, threads: usize) -> Options {
        Options {
            integrator: self.integrator.clone(),
            quality: self.quality.clone(),
            resolution: self.resolution.as_deref().and_then(parse_resolution),
            spp: self.spp,
            seed: self.seed,
            time: self.time,
            threads: Some(threads),
            ..Default::default()
        }
    }
}

/// A job being rendered, as its watchers see it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Live {
    pub progress: f64,
    pub eta: Option<f64>,
    pub elapsed: f64,
    pub pass: u32,
    pub passes: Option<u32>,
    /// Complete passes whose mean is the preview (0: no preview yet).
    pub previews: u32,
    #[serde(skip)]
    pub preview_png: Option<Arc<Vec<u8>>>,
    #[serde(skip)]
    pub cancel: Arc<AtomicBool>,
}

/// An event for a job's watchers (`GET /api/jobs/{id}/events`).
#[derive(Clone, Debug)]
pub struct JobEvent {
    pub job: String,
    /// `progress`, `preview` or `state`.
    pub kind: &'static str,
    pub data: serde_json::Value,
}

/// The renderer's shared state: jobs rendering now, and the channel of their events.
pub struct Hub {
    live: Mutex<HashMap<String, Live>>,
    pub events: broadcast::Sender<JobEvent>,
    /// Raised when a job is queued.
    pub queued: Notify,
    slots: Arc<Semaphore>,
    /// Raised when the server shuts down: the renders it stops go back to the queue.
    stopping: AtomicBool,
}

impl Hub {
    pub fn new(concurrent: usize) -> Hub {
        Hub {
            live: Mutex::new(HashMap::new()),
            events: broadcast::channel(1024).0,
            queued: Notify::new(),
            slots: Arc::new(Semaphore::new(concurrent.max(1))),
            stopping: AtomicBool::new(false),
        }
    }

    pub fn live(&self, job: &str) -> Option<Live> {
        self.live.lock().unwrap().get(job).cloned()
    }

    fn update(&self, job: &str, f: impl FnOnce(&mut Live)) {
        if let Some(l) = self.live.lock().unwrap().get_mut(job) {
            f(l);
        }
    }

    pub fn send(&self, job: &str, kind: &'static str, data: serde_json::Value) {
        // no watcher is no error
        let _ = self.events.send(JobEvent {
            job: job.to_string(),
            kind,
            data,
        });
    }

    /// Asks job `job` to stop (between tiles); false if it is not rendering.
    pub fn cancel(&self, job: &str) -> bool {
        match self.live.lock().unwrap().get(job) {
            Some(l) => {
                l.cancel.store(true, Ordering::Relaxed);
                true
            }
            None => false,
        }
    }

    /// Stops every render, for the server's shutdown: they are queued again.
    pub fn cancel_all(&self) {
        self.stopping.store(true, Ordering::Relaxed);
        for l in self.live.lock().unwrap().values() {
            l.cancel.store(true, Ordering::Relaxed);
        }
    }

    /// Jobs rendering now.
    pub fn running(&self) -> usize {
        self.live.lock().unwrap().len()
    }
}

/// Starts the renderer: a task that hands queued jobs to blocking threads.
pub fn start(state: Shared) {
    tokio::spawn(async move {
        loop {
            let permit = match state.hub.slots.clone().acquire_owned().await {
                Ok(p) => p,
                Err(_) => return,
            };
            // the server is shutting down: nothing more is taken from the queue
            if state.hub.stopping.load(Ordering::Relaxed) {
                return;
            }
            let job = match state.store.claim_next().await {
                Ok(j) => j,
                Err(e) => {
                    eprintln!("manylights serve: cannot read the queue: {e}");
                    None
                }
            };
            let Some(job) = job else {
                drop(permit);
                // a new job wakes us; the timeout covers jobs queued by another process
                let _ =
                    tokio::time::timeout(Duration::from_secs(2), state.hub.queued.notified()).await;
                continue;
            };
            let st = state.clone();
            let handle = tokio::runtime::Handle::current();
            tokio::task::spawn_blocking(move || {
                run_job(&st, &handle, job);
                drop(permit);
            });
        }
    });
}

/// The job folder's files.
pub const IMAGE_EXR: &str = "image.exr";
pub const IMAGE_PNG: &str = "image.png";
pub const THUMB_PNG: &str = "thumb.png";

/// A scene loaded for rendering, kept for the next job on it (re-renders).
static CACHE: Mutex<Option<(String, Arc<Scene>)>> = Mutex::new(None);

fn load_scene(
    state: &Shared,
    handle: &tokio::runtime::Handle,
    job: &JobRow,
    req: &JobRequest,
) -> Result<Arc<Scene>, String> {
    let key = format!(
        "{}\u{0}{}",
        job.scene_id,
        req.camera.as_deref().unwrap_or("")
    );
    if let Some((k, s)) = CACHE.lock().unwrap().as_ref() {
        if *k == key {
            return Ok(s.clone());
        }
    }
    let row = handle
        .block_on(state.store.scene_any(&job.scene_id))
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("the scene '{}' is gone", job.scene_id))?;
    let dir = state.config.scenes_dir().join(&row.id);
    let opts = LoadOptions {
        camera: req.camera.clone(),
        ..Default::default()
    };
    let scene = scene::load(&dir.join(&row.main_file), &opts)
        .map_err(|e| strip_dir(&e.to_string(), &dir))?;
    let scene = Arc::new(scene);
    *CACHE.lock().unwrap() = Some((key, scene.clone()));
    Ok(scene)
}

/// A message without the server's folder names (`/data/scenes/ID/x.xml` → `x.xml`).
pub fn strip_dir(message: &str, dir: &Path) -> String {
    let d = format!("{}/", dir.display());
    message.replace(&d, "")
}

fn run_job(state: &Shared, handle: &tokio::runtime::Handle, job: JobRow) {
    let id = job.id.clone();
    // (a job claimed as the server began to stop is stopped at once, and queued again)
    let cancel = Arc::new(AtomicBool::new(state.hub.stopping.load(Ordering::Relaxed)));
    state.hub.live.lock().unwrap().insert(
        id.clone(),
        Live {
            cancel: cancel.clone(),
            ..Default::default()
        },
    );
    state
        .hub
        .send(&id, "state", serde_json::json!({ "state": store::RUNNING }));
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        render_job(state, handle, &job, &cancel)
    }))
    .unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        Err(format!("the renderer failed: {what}"))
    });
    if matches!(outcome, Ok(None)) && state.hub.stopping.load(Ordering::Relaxed) {
        // stopped by the shutdown, not by its user: rendered again at the next start
        if let Err(e) = handle.block_on(state.store.requeue(&id)) {
            eprintln!("manylights serve: cannot queue job {id} again: {e}");
        }
        state.hub.live.lock().unwrap().remove(&id);
        return;
    }
    let progress = state.hub.live(&id).map_or(0.0, |l| l.progress);
    let (st, error, result) = match outcome {
        Ok(Some(result)) => (store::DONE, None, Some(result)),
        Ok(None) => (store::CANCELLED, None, None),
        Err(e) => (store::FAILED, Some(e), None),
    };
    let p = if st == store::DONE { 1.0 } else { progress };
    let ended = handle
        .block_on(
            state
                .store
                .finish_job(&id, st, error.as_deref(), result.as_deref(), p),
        )
        .unwrap_or_else(|e| {
            eprintln!("manylights serve: cannot record job {id}: {e}");
            false
        });
    if !ended && st == store::DONE {
        // cancelled while its images were written: they are not its result
        let _ = std::fs::remove_dir_all(state.config.jobs_dir().join(&id));
    }
    state.hub.live.lock().unwrap().remove(&id);
    let final_state = handle
        .block_on(state.store.job(&job.user_id, &id))
        .ok()
        .flatten()
        .map_or(st.to_string(), |j| j.state);
    state.hub.send(
        &id,
        "state",
        serde_json::json!({ "state": final_state, "error": error }),
    );
}

/// Renders `job`; Ok(None) when it was cancelled, Ok(Some(result JSON)) when done.
fn render_job(
    state: &Shared,
    handle: &tokio::runtime::Handle,
    job: &JobRow,
    cancel: &AtomicBool,
) -> Result<Option<String>, String> {
    let req: JobRequest = serde_json::from_str(&job.request).map_err(|e| e.to_string())?;
    if let Some(ray) = &state.config.ray {
        // a time budget has no planned passes to spread: such a job renders here
        if req.time.is_none() {
            return render_on_ray(state, handle, job, &req, ray, cancel);
        }
    }
    let t0 = Instant::now();
    let scene = load_scene(state, handle, job, &req)?;
    let load_seconds = t0.elapsed().as_secs_f64();
    let settings = req
        .options(state.config.threads)
        .settings(&scene)
        .map_err(|e| e.describe(&|o| o.to_string()))?;
    let session = Session::prepare(&scene, settings).map_err(|e| e.to_string())?;
    let id = job.id.as_str();
    let last = Mutex::new(Instant::now() - Duration::from_secs(1));
    let last_db = Mutex::new(Instant::now());
    let progress = |p: &Progress| {
        let f = p.fraction();
        state.hub.update(id, |l| {
            l.progress = f;
            l.eta = p.eta;
            l.elapsed = p.elapsed;
            l.pass = p.pass;
            l.passes = p.passes;
        });
        let mut t = last.lock().unwrap();
        if t.elapsed() >= Duration::from_millis(200) {
            *t = Instant::now();
            state.hub.send(
                id,
                "progress",
                serde_json::json!({ "progress": f, "eta": p.eta, "elapsed": p.elapsed, "pass": p.pass, "passes": p.passes }),
            );
        }
        let mut t = last_db.lock().unwrap();
        if t.elapsed() >= Duration::from_secs(2) {
            *t = Instant::now();
            let _ = handle.block_on(state.store.set_progress(id, f));
        }
    };
    let pass_done = |mean: &Image, passes: u32| {
        let png = Arc::new(mean.encode_png(0.0));
        state.hub.update(id, |l| {
            l.previews = passes;
            l.preview_png = Some(png);
        });
        state
            .hub
            .send(id, "preview", serde_json::json!({ "passes": passes }));
    };
    let (film, _report) = session
        .render_watched(&progress, cancel, &pass_done)
        .map_err(|e| e.to_string())?;
    if film.cancelled || cancel.load(Ordering::Relaxed) {
        return Ok(None);
    }
    if film.rgb.count_non_finite() > 0 {
        return Err("the render has pixels that are not finite".into());
    }
    let dir = state.config.jobs_dir().join(id);
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create the job's folder: {e}"))?;
    film.write_exr(&dir.join(IMAGE_EXR))
        .map_err(|e| e.to_string())?;
    film.write_png(&dir.join(IMAGE_PNG), 0.0)
        .map_err(|e| e.to_string())?;
    write_thumb(&film.rgb, &dir)?;
    let result = serde_json::json!({
        "seconds": film.seconds,
        "load_seconds": load_seconds,
        "spp": film.spp,
        "passes": film.passes,
        "resolution": [film.rgb.width, film.rgb.height],
        "integrator": session.settings().method.label(),
        "predicted_rel_mse": film.predicted_rel_mse,
        "notes": film.notes,
    });
    Ok(Some(result.to_string()))
}

/// `thumb.png` in `dir`: `rgb` shrunk to at most 320 pixels a side.
fn write_thumb(rgb: &Image, dir: &Path) -> Result<(), String> {
    let factor = rgb.width.max(rgb.height).div_ceil(320).max(1);
    rgb.downsample(factor)
        .write_png(&dir.join(THUMB_PNG), 0.0)
        .map_err(|e| e.to_string())
}

/// That `ray` is `HOST:PORT` or `local:N` with N > 0.
pub fn check_ray_address(ray: &str) -> Result<(), String> {
    match ray.strip_prefix("local:") {
        Some(n) if n.parse::<usize>().is_ok_and(|n| n > 0) => Ok(()),
        Some(_) => Err(format!("--ray local:N needs a positive N, got '{ray}'")),
        None if ray
            .rsplit_once(':')
            .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok()) =>
        {
            Ok(())
        }
        None => Err(format!(
            "--ray needs HOST:PORT of a Ray cluster or local:N, got '{ray}'"
        )),
    }
}

/// The `python -m manylights.distributed` command for a Ray address (`local:N`: a local
/// cluster of N workers).
pub fn ray_command(python: &str, ray: &str) -> std::process::Command {
    let mut cmd = std::process::Command::new(python);
    cmd.args(["-m", "manylights.distributed"]);
    match ray.strip_prefix("local:") {
        Some(n) => cmd.args(["--workers", n]),
        None => cmd.args(["--address", ray]),
    };
    cmd
}

/// Renders `job` across a Ray cluster: the scene's folder is shipped to the workers by
/// `python -m manylights.distributed`, whose progress lines feed the job's progress; a
/// cancel ends the driver (and with it its actors). Ok(None) when cancelled.
fn render_on_ray(
    state: &Shared,
    handle: &tokio::runtime::Handle,
    job: &JobRow,
    req: &JobRequest,
    ray: &str,
    cancel: &AtomicBool,
) -> Result<Option<String>, String> {
    use std::io::Read;
    let row = handle
        .block_on(state.store.scene_any(&job.scene_id))
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("the scene '{}' is gone", job.scene_id))?;
    let scene_dir = state.config.scenes_dir().join(&row.id);
    let dir = state.config.jobs_dir().join(&job.id);
    let work = dir.join("ray");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).map_err(|e| format!("cannot create the job's folder: {e}"))?;
    let o = req.options(state.config.threads);
    let options = serde_json::json!({
        "integrator": o.integrator, "quality": o.quality,
        "resolution": o.resolution.map(|(w, h)| [w, h]), "spp": o.spp, "seed": o.seed,
    });
    let load = match &req.camera {
        Some(c) => serde_json::json!({ "camera": c }),
        None => serde_json::json!({}),
    };
    let t0 = Instant::now();
    let mut child = ray_command(&state.config.python, ray)
        .arg(scene_dir.join(&row.main_file))
        .arg("-o")
        .arg(work.join(IMAGE_EXR))
        .args(["--options", &options.to_string()])
        .args(["--load-options", &load.to_string()])
        .arg("--stats")
        .arg(work.join("stats.json"))
        .arg("--ship")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| {
            format!(
                "cannot run '{} -m manylights.distributed': {e}",
                state.config.python
            )
        })?;
    let mut stderr = child.stderr.take().ok_or("the Ray driver's output")?;
    let id = job.id.clone();
    let st = state.clone();
    // the driver's lines: "\rrendering on Ray: 40%" as passes end, "error: …" when it fails
    let reader = std::thread::spawn(move || {
        let mut lines: Vec<String> = Vec::new();
        let mut cur = Vec::new();
        let mut byte = [0u8; 1];
        let start = Instant::now();
        while let Ok(1) = stderr.read(&mut byte) {
            if byte[0] != b'\r' && byte[0] != b'\n' {
                cur.push(byte[0]);
                continue;
            }
            let line = String::from_utf8_lossy(&cur).trim().to_string();
            cur.clear();
            if let Some(pct) = line
                .strip_prefix("rendering on Ray:")
                .and_then(|p| p.trim().trim_end_matches('%').parse::<f64>().ok())
            {
                let f = (pct / 100.0).clamp(0.0, 1.0);
                let elapsed = start.elapsed().as_secs_f64();
                let eta = (f > 0.0).then(|| elapsed * (1.0 - f) / f);
                st.hub.update(&id, |l| {
                    l.progress = f;
                    l.eta = eta;
                    l.elapsed = elapsed;
                });
                st.hub.send(
                    &id,
                    "progress",
                    serde_json::json!({ "progress": f, "eta": eta, "elapsed": elapsed }),
                );
            } else if !line.is_empty() {
                lines.push(line);
                if lines.len() > 40 {
                    lines.remove(0);
                }
            }
        }
        if !cur.is_empty() {
            lines.push(String::from_utf8_lossy(&cur).trim().to_string());
        }
        lines
    });
    let status = loop {
        if cancel.load(Ordering::Relaxed) {
            let _ = child.kill();
            let _ = child.wait();
            let _ = reader.join();
            let _ = std::fs::remove_dir_all(&work);
            return Ok(None);
        }
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) => std::thread::sleep(Duration::from_millis(100)),
            Err(e) => return Err(format!("the Ray driver: {e}")),
        }
    };
    let lines = reader.join().unwrap_or_default();
    if !status.success() {
        let _ = std::fs::remove_dir_all(&work);
        let why = lines
            .iter()
            .rev()
            .find_map(|l| l.strip_prefix("error: "))
            .map(str::to_string)
            .or_else(|| lines.last().cloned())
            .unwrap_or_else(|| format!("exit status {}", status.code().unwrap_or(-1)));
        return Err(format!(
            "the render on Ray failed: {}",
            strip_dir(&why, &scene_dir)
        ));
    }
    let stats: serde_json::Value = std::fs::read(work.join("stats.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .ok_or("the Ray driver wrote no statistics")?;
    let rgb = Image::read(&work.join(IMAGE_EXR), true).map_err(|e| e.to_string())?;
    if rgb.count_non_finite() > 0 {
        return Err("the render has pixels that are not finite".into());
    }
    // complete files, renamed into place: never a torn image
    std::fs::rename(work.join(IMAGE_EXR), dir.join(IMAGE_EXR)).map_err(|e| e.to_string())?;
    std::fs::rename(work.join(IMAGE_PNG), dir.join(IMAGE_PNG)).map_err(|e| e.to_string())?;
    write_thumb(&rgb, &dir)?;
    let _ = std::fs::remove_dir_all(&work);
    let mut notes: Vec<serde_json::Value> = stats["notes"].as_array().cloned().unwrap_or_default();
    notes.push(serde_json::json!(format!(
        "rendered on Ray by {} workers",
        stats["workers"].as_u64().unwrap_or(0)
    )));
    let result = serde_json::json!({
        "seconds": t0.elapsed().as_secs_f64(),
        "spp": stats["spp"],
        "passes": stats["passes"],
        "resolution": [rgb.width, rgb.height],
        "integrator": stats["method"],
        "predicted_rel_mse": stats["predicted_rel_mse"],
        "notes": notes,
        "workers": stats["workers"],
    });
    Ok(Some(result.to_string()))
}
