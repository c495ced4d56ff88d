//! The HTTP API (JSON), as `/api/openapi.json` describes it, and the routes of the gallery.

use crate::auth::{random_hex, Auth};
use crate::error::{ApiError, ApiResult};
use crate::runner::{JobRequest, IMAGE_EXR, IMAGE_PNG, THUMB_PNG};
use crate::store::{self, now_ms, JobRow, SceneRow};
use crate::upload::{self, Budget, Bundle};
use crate::{gallery, Shared};
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Multipart, Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use futures_util::stream::Stream;
use manylights::scene::{self, LoadOptions};
use serde::Deserialize;
use serde_json::{json, Value};
use std::convert::Infallible;
use std::io::Write;

/// Bytes of a JSON request body.
const JSON_LIMIT: usize = 64 << 10;

pub fn router(state: Shared) -> Router {
    let upload_limit = state.config.limits.upload_bytes as usize + (1 << 20);
    Router::new()
        .route("/api/health", get(health))
        .route("/api/openapi.json", get(openapi))
        .route("/api/me", get(me))
        .route(
            "/api/scenes",
            post(upload_scene)
                .layer(DefaultBodyLimit::max(upload_limit))
                .get(list_scenes),
        )
        .route("/api/scenes/{id}", get(get_scene))
        .route("/api/jobs", post(submit_job).get(list_jobs))
        .route("/api/jobs/{id}", get(get_job))
        .route("/api/jobs/{id}/events", get(job_events))
        .route("/api/jobs/{id}/cancel", post(cancel_job))
        .route("/api/jobs/{id}/rerender", post(rerender_job))
        .route("/api/jobs/{id}/image.png", get(image_png))
        .route("/api/jobs/{id}/image.exr", get(image_exr))
        .route("/api/jobs/{id}/thumb.png", get(thumb_png))
        .route("/api/jobs/{id}/preview.png", get(preview_png))
        .merge(gallery::routes())
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(JSON_LIMIT))
        .with_state(state)
}

async fn not_found() -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "no such endpoint (see /api/openapi.json)",
    )
}

async fn health() -> Json<Value> {
    Json(json!({ "ok": true, "version": env!("CARGO_PKG_VERSION") }))
}

async fn openapi() -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        include_str!("../assets/openapi.json"),
    )
        .into_response()
}

async fn me(State(st): State<Shared>, Auth(user): Auth) -> Json<Value> {
    Json(json!({ "id": user.id, "name": user.name, "open": st.config.open }))
}

// --- scenes ---

fn scene_view(s: &SceneRow) -> Value {
    let summary: Value = serde_json::from_str(&s.summary).unwrap_or(Value::Null);
    json!({
        "id": s.id,
        "name": s.name,
        "file": s.main_file,
        "bytes": s.bytes,
        "created": s.created,
        "info": summary.get("info"),
        "warnings": summary.get("warnings"),
    })
}

/// Receives the multipart fields into `root` (files) and returns (names, main, name).
async fn receive(
    mp: &mut Multipart,
    root: &std::path::Path,
    limits: &crate::Limits,
) -> ApiResult<(Vec<std::path::PathBuf>, Option<String>, Option<String>)> {
    let mut budget = Budget::new(limits);
    let (mut files, mut main, mut name) = (Vec::new(), None, None);
    let mp_err = |e: axum::extract::multipart::MultipartError| {
        let status = e.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::too_large(format!(
                "the upload is over {} MiB",
                limits.upload_bytes >> 20
            ))
        } else {
            ApiError::new(
                status,
                format!(
                    "the upload is not valid multipart/form-data: {}",
                    e.body_text()
                ),
            )
        }
    };
    while let Some(mut field) = mp.next_field().await.map_err(mp_err)? {
        let field_name = field.name().unwrap_or("").to_string();
        match field_name.as_str() {
            "file" => {
                let Some(fname) = field.file_name().map(str::to_string) else {
                    return Err(
                        ApiError::bad_request("a 'file' field has no file name").field("file")
                    );
                };
                let rel = upload::confined(&fname)?;
                budget.file()?;
                let mut out = upload::create_file(root, &rel)?;
                while let Some(chunk) = field.chunk().await.map_err(mp_err)? {
                    budget.add(chunk.len() as u64, limits.upload_bytes, "upload")?;
                    out.write_all(&chunk)?;
                }
                files.push(rel);
            }
            "main" | "name" => {
                let text = field.text().await.map_err(mp_err)?;
                if text.len() > 512 {
                    return Err(ApiError::bad_request(format!(
                        "the '{field_name}' field is over 512 bytes"
                    )));
                }
                if field_name == "main" {
                    main = Some(text);
                } else {
                    name = Some(text);
                }
            }
            other => {
                return Err(ApiError::bad_request(format!(
                    "unknown form field '{other}' (expected file, main or name)"
                )))
            }
        }
    }
    if files.is_empty() {
        return Err(ApiError::bad_request("the upload has no 'file' field").field("file"));
    }
    Ok((files, main, name))
}

fn summary(s: &scene::Scene, dir: &std::path::Path) -> Value {
    let st = &s.stats;
    let b = s.geometry.bounds;
    let pairs = |v: &[(String, usize)]| -> Value {
        v.iter()
            .map(|(k, n)| (k.clone(), json!(n)))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let warnings: Vec<String> = s
        .warnings
        .iter()
        .map(|w| crate::runner::strip_dir(&w.to_string(), dir))
        .collect();
    json!({
        "info": {
            "resolution": [s.camera.width, s.camera.height],
            "spp": s.spp,
            "integrator": s.integrator.name,
            "triangles": st.triangles,
            "instanced_triangles": st.instanced_triangles,
            "meshes": st.meshes,
            "instances": st.instances,
            "materials": pairs(&st.materials_by_type),
            "emitters": pairs(&st.lights_by_type),
            "lights": s.lights.lights.len(),
            "bounds": [[b.min.x, b.min.y, b.min.z], [b.max.x, b.max.y, b.max.z]],
            "load_seconds": st.load_seconds,
            "geometry_bytes": st.geometry_bytes,
            "texture_bytes": st.texture_bytes,
        },
        "warnings": warnings,
    })
}

async fn upload_scene(
    State(st): State<Shared>,
    Auth(user): Auth,
    mut mp: Multipart,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let work = st.config.tmp_dir().join(random_hex(12));
    let files_dir = work.join("files");
    std::fs::create_dir_all(&files_dir)?;
    let result = accept_scene(&st, &user.id, &mut mp, &work, &files_dir).await;
    let _ = std::fs::remove_dir_all(&work);
    result
}

async fn accept_scene(
    st: &Shared,
    user: &str,
    mp: &mut Multipart,
    work: &std::path::Path,
    files_dir: &std::path::Path,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let limits = &st.config.limits;
    let (files, main, name) = receive(mp, files_dir, limits).await?;
    // one bundle: unpacked (on a blocking thread: it reads and writes every byte)
    let root = match (
        files.as_slice(),
        files.first().and_then(|f| Bundle::of(&f.to_string_lossy())),
    ) {
        ([archive], Some(kind)) => {
            let unpacked = work.join("unpacked");
            std::fs::create_dir_all(&unpacked)?;
            let (archive, dir, limits) =
                (files_dir.join(archive), unpacked.clone(), limits.clone());
            tokio::task::spawn_blocking(move || upload::unpack(&archive, kind, &dir, &limits))
                .await
                .map_err(ApiError::internal)??;
            unpacked
        }
        _ => files_dir.to_path_buf(),
    };
    let main_file = upload::find_scene(&root, main.as_deref())?;
    let path = root.join(&main_file);
    let dir = root.clone();
    let summary = tokio::task::spawn_blocking(move || {
        scene::load(&path, &LoadOptions::default())
            .map(|s| summary(&s, &dir))
            .map_err(|e| crate::runner::strip_dir(&e.to_string(), &dir))
    })
    .await
    .map_err(ApiError::internal)?
    .map_err(|e| ApiError::unprocessable(format!("the scene does not load: {e}")).field("file"))?;
    let id = random_hex(8);
    let bytes = upload::folder_bytes(&root) as i64;
    let dest = st.config.scenes_dir().join(&id);
    std::fs::rename(&root, &dest)?;
    let display = name.filter(|n| !n.trim().is_empty()).unwrap_or_else(|| {
        main_file
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| "scene".into())
    });
    let row = SceneRow {
        id: id.clone(),
        user_id: user.to_string(),
        name: display,
        main_file: main_file.to_string_lossy().to_string(),
        summary: summary.to_string(),
        bytes,
        created: now_ms(),
    };
    if let Err(e) = st.store.add_scene(&row).await {
        let _ = std::fs::remove_dir_all(&dest);
        return Err(e.into());
    }
    Ok((StatusCode::CREATED, Json(scene_view(&row))))
}

async fn list_scenes(State(st): State<Shared>, Auth(user): Auth) -> ApiResult<Json<Value>> {
    let scenes = st.store.scenes(&user.id).await?;
    Ok(Json(
        json!({ "scenes": scenes.iter().map(scene_view).collect::<Vec<_>>() }),
    ))
}

async fn get_scene(
    State(st): State<Shared>,
    Auth(user): Auth,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let s = st
        .store
        .scene(&user.id, &id)
        .await?
        .ok_or_else(|| ApiError::not_found("scene", &id))?;
    Ok(Json(scene_view(&s)))
}

// --- jobs ---

fn job_view(st: &Shared, j: &JobRow, scene_name: Option<&str>) -> Value {
    let request: Value = serde_json::from_str(&j.request).unwrap_or(Value::Null);
    let result: Value = j
        .result
        .as_deref()
        .and_then(|r| serde_json::from_str(r).ok())
        .unwrap_or(Value::Null);
    let live = (j.state == store::RUNNING)
        .then(|| st.hub.live(&j.id))
        .flatten();
    json!({
        "id": j.id,
        "scene": j.scene_id,
        "scene_name": scene_name,
        "state": j.state,
        "priority": j.priority,
        "attempts": j.attempts,
        "progress": live.as_ref().map_or(j.progress, |l| l.progress),
        "eta": live.as_ref().and_then(|l| l.eta),
        "elapsed": live.as_ref().map(|l| l.elapsed),
        "pass": live.as_ref().map(|l| l.pass),
        "passes": live.as_ref().and_then(|l| l.passes),
        "previews": live.as_ref().map_or(0, |l| l.previews),
        "predicted_rel_mse": result.get("predicted_rel_mse"),
        "request": request,
        "result": result,
        "error": j.error,
        "created": j.created,
        "started": j.started,
        "finished": j.finished,
        "parent": j.parent,
    })
}

async fn user_job(st: &Shared, user: &str, id: &str) -> ApiResult<JobRow> {
    st.store
        .job(user, id)
        .await?
        .ok_or_else(|| ApiError::not_found("job", id))
}

fn parse_json<T: serde::de::DeserializeOwned>(body: &[u8]) -> ApiResult<T> {
    serde_json::from_slice(body).map_err(|e| {
        ApiError::bad_request(format!(
            "the request body is not valid JSON for this endpoint: {e}"
        ))
    })
}

/// Queues `req` for `user` (the scene checked as theirs), once per idempotency key.
async fn queue(
    st: &Shared,
    user: &str,
    req: JobRequest,
    key: Option<String>,
    parent: Option<String>,
) -> ApiResult<(StatusCode, Json<Value>)> {
    req.check(&st.config.limits)?;
    if let Some(k) = &key {
        if k.is_empty() || k.len() > 200 {
            return Err(ApiError::bad_request(
                "an Idempotency-Key is 1 to 200 characters",
            ));
        }
        if let Some(j) = st.store.job_by_key(user, k).await? {
            return replay(st, &j, &req);
        }
    }
    let scene = st
        .store
        .scene(user, &req.scene)
        .await?
        .ok_or_else(|| ApiError::not_found("scene", &req.scene).field("scene"))?;
    let _one_at_a_time = st.submitting.lock().await;
    let active = st.store.active_jobs(user).await?;
    if active >= st.config.limits.queued_per_user {
        return Err(ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            format!(
                "{active} jobs are queued or rendering, the most one user may have: wait for some to end"
            ),
        ));
    }
    let job = JobRow {
        id: random_hex(8),
        user_id: user.to_string(),
        scene_id: scene.id.clone(),
        request: serde_json::to_string(&req).map_err(ApiError::internal)?,
        state: store::QUEUED.into(),
        priority: req.priority.unwrap_or(0),
        attempts: 0,
        progress: 0.0,
        created: now_ms(),
        started: None,
        finished: None,
        error: None,
        result: None,
        idempotency_key: key.clone(),
        parent,
    };
    if let Err(e) = st.store.add_job(&job).await {
        // the same key at the same moment: the other request's job is the answer
        if let Some(k) = &key {
            if let Some(j) = st.store.job_by_key(user, k).await? {
                return replay(st, &j, &req);
            }
        }
        return Err(e.into());
    }
    st.hub.queued.notify_one();
    Ok((
        StatusCode::CREATED,
        Json(job_view(st, &job, Some(&scene.name))),
    ))
}

/// The answer to a submission retried with its idempotency key: the job it made.
fn replay(st: &Shared, j: &JobRow, req: &JobRequest) -> ApiResult<(StatusCode, Json<Value>)> {
    let first: JobRequest = serde_json::from_str(&j.request).map_err(ApiError::internal)?;
    if first != *req {
        return Err(ApiError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "this Idempotency-Key was used for a different request",
        ));
    }
    Ok((StatusCode::OK, Json(job_view(st, j, None))))
}

fn idempotency_key(headers: &HeaderMap) -> ApiResult<Option<String>> {
    headers
        .get("idempotency-key")
        .map(|v| {
            v.to_str()
                .map(str::to_string)
                .map_err(|_| ApiError::bad_request("the Idempotency-Key is not text"))
        })
        .transpose()
}

async fn submit_job(
    State(st): State<Shared>,
    Auth(user): Auth,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let req: JobRequest = parse_json(&body)?;
    queue(&st, &user.id, req, idempotency_key(&headers)?, None).await
}

/// `POST /api/jobs/{id}/rerender`: the fields given replace the job's.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Rerender {
    quality: Option<String>,
    time: Option<f64>,
    resolution: Option<String>,
    camera: Option<String>,
    integrator: Option<String>,
    spp: Option<u32>,
    seed: Option<u64>,
    priority: Option<i64>,
}

async fn rerender_job(
    State(st): State<Shared>,
    Auth(user): Auth,
    Path(id): Path<String>,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult<(StatusCode, Json<Value>)> {
    let job = user_job(&st, &user.id, &id).await?;
    let r: Rerender = if body.is_empty() {
        Rerender::default()
    } else {
        parse_json(&body)?
    };
    let mut req: JobRequest = serde_json::from_str(&job.request).map_err(ApiError::internal)?;
    // a new quality replaces a time budget and the other way round
    if r.quality.is_some() || r.time.is_some() {
        req.quality = r.quality;
        req.time = r.time;
    }
    macro_rules! set {
        ($($f:ident),*) => { $( if r.$f.is_some() { req.$f = r.$f; } )* };
    }
    set!(resolution, camera, integrator, spp, seed, priority);
    queue(&st, &user.id, req, idempotency_key(&headers)?, Some(job.id)).await
}

#[derive(Deserialize)]
struct ListQuery {
    limit: Option<i64>,
}

async fn list_jobs(
    State(st): State<Shared>,
    Auth(user): Auth,
    Query(q): Query<ListQuery>,
) -> ApiResult<Json<Value>> {
    let limit = q.limit.unwrap_or(200).clamp(1, 1000);
    let jobs = st.store.jobs(&user.id, limit).await?;
    let scenes = st.store.scenes(&user.id).await?;
    let name = |id: &str| scenes.iter().find(|s| s.id == id).map(|s| s.name.as_str());
    let views: Vec<Value> = jobs
        .iter()
        .map(|j| job_view(&st, j, name(&j.scene_id)))
        .collect();
    Ok(Json(json!({ "jobs": views })))
}

async fn get_job(
    State(st): State<Shared>,
    Auth(user): Auth,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let j = user_job(&st, &user.id, &id).await?;
    let scene = st.store.scene(&user.id, &j.scene_id).await?;
    Ok(Json(job_view(
        &st,
        &j,
        scene.as_ref().map(|s| s.name.as_str()),
    )))
}

fn ended(state: &str) -> bool {
    matches!(state, store::DONE | store::FAILED | store::CANCELLED)
}

async fn cancel_job(
    State(st): State<Shared>,
    Auth(user): Auth,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let j = user_job(&st, &user.id, &id).await?;
    if ended(&j.state) {
        return Err(ApiError::conflict(format!(
            "the job has ended ({}): there is nothing to cancel",
            j.state
        )));
    }
    let progress = st.hub.live(&id).map_or(j.progress, |l| l.progress);
    st.store
        .finish_job(&id, store::CANCELLED, None, None, progress)
        .await?;
    st.hub.cancel(&id);
    st.hub
        .send(&id, "state", json!({ "state": store::CANCELLED }));
    let j = user_job(&st, &user.id, &id).await?;
    Ok(Json(job_view(&st, &j, None)))
}

/// A finished job's file.
async fn job_file(
    st: &Shared,
    user: &str,
    id: &str,
    file: &str,
    mime: &'static str,
) -> ApiResult<Response> {
    let j = user_job(st, user, id).await?;
    match j.state.as_str() {
        store::DONE => {}
        store::CANCELLED => {
            return Err(ApiError::conflict("the job was cancelled: it has no image"))
        }
        store::FAILED => return Err(ApiError::conflict("the job failed: it has no image")),
        s => {
            return Err(ApiError::conflict(format!(
                "the job is {s}: its image is not ready"
            )))
        }
    }
    let bytes = tokio::fs::read(st.config.jobs_dir().join(id).join(file))
        .await
        .map_err(|e| ApiError::internal(format!("the job's {file}: {e}")))?;
    let disposition = format!("inline; filename=\"manylights-{id}-{file}\"");
    Ok((
        [
            (header::CONTENT_TYPE, mime.to_string()),
            (header::CONTENT_DISPOSITION, disposition),
            (header::CACHE_CONTROL, "private, max-age=3600".to_string()),
        ],
        bytes,
    )
        .into_response())
}

async fn image_png(
    State(st): State<Shared>,
    Auth(u): Auth,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    job_file(&st, &u.id, &id, IMAGE_PNG, "image/png").await
}

async fn image_exr(
    State(st): State<Shared>,
    Auth(u): Auth,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    job_file(&st, &u.id, &id, IMAGE_EXR, "image/x-exr").await
}

async fn thumb_png(
    State(st): State<Shared>,
    Auth(u): Auth,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    job_file(&st, &u.id, &id, THUMB_PNG, "image/png").await
}

/// The mean of the passes so far while a job renders; its image once done.
async fn preview_png(
    State(st): State<Shared>,
    Auth(u): Auth,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    let j = user_job(&st, &u.id, &id).await?;
    if j.state == store::DONE {
        return job_file(&st, &u.id, &id, IMAGE_PNG, "image/png").await;
    }
    let png = st.hub.live(&id).and_then(|l| l.preview_png);
    match png {
        Some(png) => Ok((
            [
                (header::CONTENT_TYPE, "image/png"),
                (header::CACHE_CONTROL, "no-store"),
            ],
            png.as_ref().clone(),
        )
            .into_response()),
        None => Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("the job is {}: no pass has finished yet", j.state),
        )),
    }
}

/// Server-Sent Events of a job: `state` (now, and at each change), `progress` (at most
/// five a second) and `preview` (a pass finished: fetch `preview.png`). The stream ends
/// when the job does.
async fn job_events(
    State(st): State<Shared>,
    Auth(user): Auth,
    Path(id): Path<String>,
) -> ApiResult<Sse<impl Stream<Item = Result<Event, Infallible>>>> {
    // subscribed before the state is read, so that no change falls in between
    let rx = st.hub.events.subscribe();
    let j = user_job(&st, &user.id, &id).await?;
    let first = Event::default()
        .event("state")
        .data(job_view(&st, &j, None).to_string());
    let done = ended(&j.state);
    let stream = futures_util::stream::unfold(
        (Some(first), rx, done, id),
        |(first, mut rx, done, id)| async move {
            if let Some(e) = first {
                return Some((Ok(e), (None, rx, done, id)));
            }
            if done {
                return None;
            }
            loop {
                match rx.recv().await {
                    Ok(ev) if ev.job == id => {
                        let end = ev.kind == "state"
                            && ev
                                .data
                                .get("state")
                                .and_then(Value::as_str)
                                .is_some_and(ended);
                        let e = Event::default().event(ev.kind).data(ev.data.to_string());
                        return Some((Ok(e), (None, rx, end, id)));
                    }
                    Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => return None,
                }
            }
        },
    );
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}
