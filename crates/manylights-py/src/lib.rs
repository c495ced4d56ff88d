//! `manylights._manylights`: the native half of the Python package, a thin shell over the
//! library's session API. The public Python API (`manylights.load`, `manylights.render`,
//! `manylights.Image`, …) is in `python/manylights/__init__.py`; this module loads scenes,
//! runs sessions with the interpreter released, and moves images in and out of NumPy.

use manylights::film::{Film, PassImage};
use manylights::image::{self, Image};
use manylights::manylight::ManyLightReport;
use manylights::scene::{self, LoadOptions};
use manylights::session::{Method, Options, PassOutput, Progress, Session, SessionError};
use manylights::stats::RayStats;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

create_exception!(
    manylights,
    SceneError,
    PyException,
    "A scene file that cannot be loaded: the message names the file and line."
);
create_exception!(
    manylights,
    SettingsError,
    PyValueError,
    "Render settings that cannot be used: the message names the keyword and the value."
);
create_exception!(
    manylights,
    RenderError,
    PyRuntimeError,
    "A render that could not run (a scene without light for a many-light method, …)."
);
create_exception!(
    manylights,
    ImageError,
    PyException,
    "An image that cannot be read, written or compared."
);

fn image_err(e: image::ImageError) -> PyErr {
    ImageError::new_err(e.to_string())
}

/// A loaded scene: geometry, materials, lights and camera, immutable and shared by every
/// render of it.
#[pyclass(frozen, module = "manylights._manylights")]
struct Scene {
    inner: Arc<scene::Scene>,
}

fn vec3(v: glam::Vec3) -> (f32, f32, f32) {
    (v.x, v.y, v.z)
}

#[pymethods]
impl Scene {
    /// What `manylights info` prints, as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &*self.inner;
        let st = &s.stats;
        let d = PyDict::new(py);
        d.set_item("source", s.source.display().to_string())?;
        d.set_item("load_seconds", st.load_seconds)?;
        d.set_item("build_seconds", st.build_seconds)?;
        d.set_item("resolution", (s.camera.width, s.camera.height))?;
        d.set_item("spp", s.spp)?;
        d.set_item("integrator", &s.integrator.name)?;
        d.set_item("max_depth", s.integrator.max_depth)?;
        d.set_item("rr_depth", s.integrator.rr_depth)?;
        d.set_item("sampler", s.integrator.sampler.map(|k| k.name()))?;
        d.set_item("triangles", st.triangles)?;
        d.set_item("instanced_triangles", st.instanced_triangles)?;
        d.set_item("meshes", st.meshes)?;
        d.set_item("normal_mapped_meshes", st.normal_mapped_meshes)?;
        d.set_item("alpha_tested_meshes", st.alpha_tested_meshes)?;
        d.set_item("instances", st.instances)?;
        let b = s.geometry.bounds;
        d.set_item("bounds", (vec3(b.min), vec3(b.max)))?;
        let by_type = |v: &[(String, usize)]| -> PyResult<Bound<'py, PyDict>> {
            let m = PyDict::new(py);
            for (k, n) in v {
                m.set_item(k, n)?;
            }
            Ok(m)
        };
        d.set_item("materials", by_type(&st.materials_by_type)?)?;
        d.set_item("emitters", by_type(&st.lights_by_type)?)?;
        d.set_item("light_tree_nodes", s.lights.sampler.node_count())?;
        d.set_item("geometry_bytes", st.geometry_bytes)?;
        d.set_item("texture_bytes", st.texture_bytes)?;
        d.set_item("warnings", self.warnings())?;
        Ok(d)
    }

    /// The scene's camera: position, orientation (camera-to-world matrix, row-major),
    /// fields of view in degrees and image size.
    #[getter]
    fn camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.inner.camera;
        let d = PyDict::new(py);
        d.set_item("position", vec3(c.position()))?;
        let m = c.to_world.m.transpose().to_cols_array_2d();
        d.set_item("to_world", m.map(|r| r.to_vec()).to_vec())?;
        d.set_item("fov_x", 2.0 * c.tan_half.x.atan().to_degrees())?;
        d.set_item("fov_y", 2.0 * c.tan_half.y.atan().to_degrees())?;
        d.set_item("resolution", (c.width, c.height))?;
        d.set_item("near_clip", c.near_clip)?;
        d.set_item("far_clip", c.far_clip)?;
        d.set_item("lens_radius", c.lens_radius)?;
        d.set_item("focus_distance", c.focus_distance)?;
        Ok(d)
    }

    /// The image size the scene asks for, (width, height).
    #[getter]
    fn resolution(&self) -> (usize, usize) {
        (self.inner.camera.width, self.inner.camera.height)
    }

    /// The samples per pixel the scene file names.
    #[getter]
    fn spp(&self) -> u32 {
        self.inner.spp
    }

    /// The file the scene was loaded from.
    #[getter]
    fn source(&self) -> String {
        self.inner.source.display().to_string()
    }

    /// What loading could not map exactly, one message each ("file:line: …").
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.iter().map(|w| w.to_string()).collect()
    }

    fn __repr__(&self) -> String {
        let s = &*self.inner;
        format!(
            "<manylights.Scene '{}': {}x{}, {} triangles, {} lights, {} warnings>",
            s.source.display(),
            s.camera.width,
            s.camera.height,
            s.stats.triangles,
            s.lights.lights.len(),
            s.warnings.len()
        )
    }
}

/// Loads a scene file (Mitsuba 3/0.6 XML, glTF/GLB, pbrt-v4, OBJ, PLY). The interpreter is
/// released while it loads.
#[pyfunction]
#[pyo3(signature = (path, params, camera=None, no_default_sky=false, sun=None, sky=None, up="y"))]
#[allow(clippy::too_many_arguments)]
fn load(
    py: Python<'_>,
    path: PathBuf,
    params: Vec<(String, String)>,
    camera: Option<String>,
    no_default_sky: bool,
    sun: Option<String>,
    sky: Option<f32>,
    up: &str,
) -> PyResult<Scene> {
    use manylights::light::sunsky::{daylight, Up};
    let daylight = if sun.is_none() && sky.is_none() {
        None
    } else {
        let up = match up {
            "y" | "Y" => Up::Y,
            "z" | "Z" => Up::Z,
            other => {
                return Err(SettingsError::new_err(format!(
                    "up '{other}': expected 'y' or 'z'"
                )))
            }
        };
        Some(daylight(sun.as_deref(), sky, up).map_err(SettingsError::new_err)?)
    };
    let opts = LoadOptions {
        params,
        no_default_sky,
        camera,
        daylight,
    };
    let scene = py
        .detach(|| scene::load(&path, &opts))
        .map_err(|e| SceneError::new_err(e.to_string()))?;
    Ok(Scene {
        inner: Arc::new(scene),
    })
}

/// Where a render stands: given to the progress callback.
#[pyclass(frozen, get_all, module = "manylights._manylights")]
struct RenderProgress {
    /// Work done and in all (tiles over the passes; with a time budget, thousandths of it).
    done: u64,
    total: u64,
    /// done / total, 0 … 1.
    fraction: f64,
    /// The pass being rendered (from 0), and how many are planned (None: until the time
    /// budget is spent).
    pass_index: u32,
    passes: Option<u32>,
    /// Seconds since the render started, and an estimate of those left (None at first).
    elapsed: f64,
    eta: Option<f64>,
}

#[pymethods]
impl RenderProgress {
    fn __repr__(&self) -> String {
        format!(
            "<RenderProgress {:.1}% elapsed {:.2} s eta {}>",
            100.0 * self.fraction,
            self.elapsed,
            self.eta.map_or("?".into(), |e| format!("{e:.1} s"))
        )
    }
}

impl From<&Progress> for RenderProgress {
    fn from(p: &Progress) -> Self {
        RenderProgress {
            done: p.done,
            total: p.total,
            fraction: p.fraction(),
            pass_index: p.pass,
            passes: p.passes,
            elapsed: p.elapsed,
            eta: p.eta,
        }
    }
}

/// A keyword's error message, with the option spelled as a Python keyword.
fn settings_err(e: manylights::session::SettingsError) -> PyErr {
    SettingsError::new_err(e.describe(&|n| n.replace('-', "_")))
}

/// Image rows of `(r, g, b)` as a (height, width, 3) float32 array, without copying.
fn rgb_array(py: Python<'_>, img: Image) -> PyResult<Bound<'_, PyAny>> {
    const _: () =
        assert!(std::mem::size_of::<glam::Vec3>() == 12 && std::mem::align_of::<glam::Vec3>() == 4);
    let (w, h) = (img.width, img.height);
    let mut px = std::mem::ManuallyDrop::new(img.pixels);
    // SAFETY: `Vec3` is `repr(C)` of three `f32` (size 12, align 4, checked above), so the
    // allocation of `cap` Vec3s is exactly the allocation of `3 cap` f32s with the same
    // alignment, and the `3 len` values are initialised.
    let flat = unsafe {
        Vec::from_raw_parts(px.as_mut_ptr() as *mut f32, px.len() * 3, px.capacity() * 3)
    };
    Ok(PyArray1::from_vec(py, flat).reshape([h, w, 3])?.into_any())
}

/// A (height, width, 3) float32 array as an image (copied).
fn array_image(a: &PyReadonlyArray3<'_, f32>) -> PyResult<Image> {
    let s = a.shape();
    if s[2] != 3 {
        return Err(ImageError::new_err(format!(
            "an RGB image is an array of shape (height, width, 3), not {s:?}"
        )));
    }
    let v = a.as_array();
    let mut img = Image::new(s[1], s[0]);
    for (i, p) in img.pixels.iter_mut().enumerate() {
        let (y, x) = (i / s[1], i % s[1]);
        *p = glam::Vec3::new(v[[y, x, 0]], v[[y, x, 1]], v[[y, x, 2]]);
    }
    Ok(img)
}

fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The library's options from the keywords `manylights.render` checked (a dict of name →
/// value, None for "not given").
fn to_options(d: &Bound<'_, PyDict>) -> PyResult<Options> {
    fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, k: &str) -> PyResult<Option<T>> {
        match d.get_item(k)? {
            Some(v) if !v.is_none() => v.extract::<T>().map(Some).map_err(|e| {
                let e: PyErr = e.into();
                pyo3::exceptions::PyTypeError::new_err(format!("{k}: {e}"))
            }),
            _ => Ok(None),
        }
    }
    const KNOWN: &[&str] = &[
        "integrator",
        "quality",
        "time",
        "resolution",
        "spp",
        "seed",
        "threads",
        "max_depth",
        "sampler",
        "vpls",
        "passes",
        "clamp",
        "compensate",
        "vsl",
        "vpl_rejection",
        "direct",
        "error",
        "max_cut",
        "reconstruct",
        "rows",
        "columns",
        "budget",
    ];
    for k in d.keys() {
        let k: String = k.extract()?;
        if !KNOWN.contains(&k.as_str()) {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "unknown render option '{k}'"
            )));
        }
    }
    let flag = |k: &str| -> PyResult<bool> { Ok(get::<bool>(d, k)?.unwrap_or(false)) };
    let resolution: Option<(usize, usize)> = get(d, "resolution")?;
    if let Some((w, h)) = resolution {
        manylights::session::check_resolution(w, h).map_err(settings_err)?;
    }
    Ok(Options {
        integrator: get(d, "integrator")?,
        quality: get(d, "quality")?,
        resolution,
        spp: get(d, "spp")?,
        seed: get(d, "seed")?,
        threads: get(d, "threads")?,
        max_depth: get(d, "max_depth")?,
        sampler: get(d, "sampler")?,
        time: get(d, "time")?,
        vpls: get(d, "vpls")?,
        passes: get(d, "passes")?,
        clamp: get(d, "clamp")?,
        compensate: flag("compensate")?,
        vsl: flag("vsl")?,
        vpl_rejection: flag("vpl_rejection")?,
        direct: get(d, "direct")?,
        error: get(d, "error")?,
        max_cut: get(d, "max_cut")?,
        reconstruct: flag("reconstruct")?,
        rows: get(d, "rows")?,
        columns: get(d, "columns")?,
        budget: get(d, "budget")?,
    })
}

/// A session for `options` on `scene`, its errors as Python's.
fn session<'s>(scene: &'s scene::Scene, options: &Bound<'_, PyDict>) -> PyResult<Session<'s>> {
    let settings = to_options(options)?.settings(scene).map_err(settings_err)?;
    Session::prepare(scene, settings).map_err(session_err)
}

fn session_err(e: SessionError) -> PyErr {
    match e {
        SessionError::Settings(s) => settings_err(s),
        e => RenderError::new_err(e.to_string()),
    }
}

/// Runs `work` (a render) on a thread of its own with the interpreter released, while this
/// thread delivers the latest progress to `progress` every 50 ms and watches Ctrl-C and
/// `cancel`: either stops the render between tiles (`stop`), and Ctrl-C or an exception
/// of the callback is raised once it has stopped.
fn run_released<T: Send>(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    cancel: Option<Py<PyAny>>,
    work: impl FnOnce(&(dyn Fn(&Progress) + Sync), &AtomicBool) -> T + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let mut raised: Option<PyErr> = None;
    // The workers leave their latest progress here; this thread looks every 50 ms (a
    // message per tile would wake it hundreds of times a second on the cores the render
    // uses) and learns at once that the render ended, as the channel's sender goes.
    let latest = std::sync::Mutex::new(None::<Progress>);
    let (done_tx, done_rx) = mpsc::channel::<()>();
    // (a Receiver is not Sync: the released interpreter's closure borrows it through a lock)
    let done_rx = std::sync::Mutex::new(done_rx);
    let result = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let _done = done_tx;
            work(&|p| *lock(&latest) = Some(*p), &stop)
        });
        loop {
            let finished = py.detach(|| {
                matches!(
                    lock(&done_rx).recv_timeout(Duration::from_millis(50)),
                    Err(mpsc::RecvTimeoutError::Disconnected)
                )
            });
            if raised.is_none() {
                let p = lock(&latest).take();
                let r = (|| -> PyResult<()> {
                    py.check_signals()?;
                    if let (Some(cb), Some(p)) = (&progress, p) {
                        cb.call1(py, (RenderProgress::from(&p),))?;
                    }
                    if let Some(c) = &cancel {
                        if c.call_method0(py, "is_set")?.is_truthy(py)? {
                            stop.store(true, Ordering::SeqCst);
                        }
                    }
                    Ok(())
                })();
                if let Err(e) = r {
                    // Ctrl-C, or an exception in the callback: stop the render, then raise it
                    stop.store(true, Ordering::SeqCst);
                    raised = Some(e);
                }
            }
            if finished {
                break;
            }
        }
        worker.join()
    });
    if let Some(e) = raised {
        return Err(e);
    }
    result.map_err(|_| RenderError::new_err("the render panicked"))
}

/// `(rgb, aovs, metadata, stats)` of a finished film.
fn film_tuple<'py>(
    py: Python<'py>,
    session: &Session,
    film: Film,
    report: Option<ManyLightReport>,
) -> PyResult<Bound<'py, PyAny>> {
    let stats = PyDict::new(py);
    stats.set_item("method", session.settings().method.label())?;
    stats.set_item("spp", film.spp)?;
    stats.set_item("passes", film.passes)?;
    stats.set_item("seconds", film.seconds)?;
    stats.set_item("cancelled", film.cancelled)?;
    stats.set_item("predicted_rel_mse", film.predicted_rel_mse)?;
    stats.set_item("notes", &film.notes)?;
    stats.set_item("sampler", session.sampler().name())?;
    stats.set_item("camera_rays", film.stats.camera_rays)?;
    stats.set_item("closest_rays", film.stats.closest_rays)?;
    stats.set_item("shadow_rays", film.stats.shadow_rays)?;
    stats.set_item("bad_samples", film.stats.bad_samples)?;
    if let Some(r) = &report {
        stats.set_item("vpls_per_pass", &r.vpls_per_pass)?;
        stats.set_item("vpl_seconds", r.generate_seconds)?;
        stats.set_item("clamp_bound", r.clamp_bound)?;
        stats.set_item("clamped_fraction", r.clamped_fraction)?;
        stats.set_item("mean_cut", r.mean_cut)?;
        stats.set_item("tree_seconds", r.tree_seconds)?;
    }
    let (w, h) = (film.rgb.width, film.rgb.height);
    let aovs = PyDict::new(py);
    for a in film.aovs {
        aovs.set_item(&a.name, PyArray1::from_vec(py, a.data).reshape([h, w])?)?;
    }
    let meta = PyDict::new(py);
    for (k, v) in &film.metadata {
        meta.set_item(k, v)?;
    }
    let rgb = rgb_array(py, film.rgb)?;
    Ok((rgb, aovs, meta, stats).into_pyobject(py)?.into_any())
}

/// Renders `scene` with `options` (see [`options`]): `(rgb, aovs, metadata, stats)`.
#[pyfunction]
#[pyo3(signature = (scene, options, progress=None, cancel=None))]
fn render<'py>(
    py: Python<'py>,
    scene: &Scene,
    options: &Bound<'py, PyDict>,
    progress: Option<Py<PyAny>>,
    cancel: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let session = session(&scene.inner, options)?;
    let (film, report) = run_released(py, progress, cancel, |p, stop| {
        session.render_with_report(p, stop)
    })?
    .map_err(session_err)?;
    film_tuple(py, &session, film, report)
}

/// The passes a render with `options` runs (None with a time budget).
#[pyfunction]
fn planned_passes(scene: &Scene, options: &Bound<'_, PyDict>) -> PyResult<Option<u32>> {
    Ok(session(&scene.inner, options)?.planned_passes())
}

/// `options` with the automatic pipeline's choice made (`Session::pinned`): the path
/// tracer at its samples, or the many-light pipeline at its gather points, either way
/// without a pilot. What a distributed render sends its workers, so that all render the
/// same method.
#[pyfunction]
fn pinned_options<'py>(
    py: Python<'py>,
    scene: &Scene,
    options: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = to_options(options)?
        .settings(&scene.inner)
        .map_err(settings_err)?;
    let inner = &scene.inner;
    let (pinned, auto) = py
        .detach(|| {
            Session::prepare(inner, settings).map(|s| {
                let auto = matches!(s.settings().method, Method::Auto(_));
                (s.pinned(), auto)
            })
        })
        .map_err(session_err)?;
    let out = options.copy()?;
    if auto {
        out.set_item("spp", pinned.spp)?;
        if let Some(d) = pinned.direct {
            out.set_item("direct", d.name())?;
        }
        if pinned.method == Method::Path {
            out.set_item("integrator", "path")?;
            if out.contains("quality")? {
                out.del_item("quality")?;
            }
            out.set_item("sampler", pinned.sampler.map(|k| k.name()))?;
            out.set_item("max_depth", pinned.max_depth)?;
        }
    }
    Ok(out)
}

/// Renders pass `index` of the render `options` describe, for [`merge`]: a dict with its
/// `index`, `spp`, `rgb` (H×W×3 float32), `cut` (H×W or None), `complete`, ray counts,
/// `seconds` and its many-light figures.
#[pyfunction]
#[pyo3(signature = (scene, options, index, progress=None, cancel=None))]
fn render_pass<'py>(
    py: Python<'py>,
    scene: &Scene,
    options: &Bound<'py, PyDict>,
    index: u32,
    progress: Option<Py<PyAny>>,
    cancel: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let session = session(&scene.inner, options)?;
    let out = run_released(py, progress, cancel, |p, stop| {
        session.render_pass(index, p, stop)
    })?
    .map_err(session_err)?;
    let d = PyDict::new(py);
    let (w, h) = (out.image.image.width, out.image.image.height);
    d.set_item("index", out.index)?;
    d.set_item("spp", out.spp)?;
    d.set_item("seconds", out.seconds)?;
    d.set_item("complete", out.image.complete)?;
    let st = out.image.stats;
    d.set_item(
        "rays",
        (
            st.camera_rays,
            st.closest_rays,
            st.shadow_rays,
            st.bad_samples,
        ),
    )?;
    let r = &out.report;
    d.set_item("vpls", r.vpls_per_pass.first().copied())?;
    d.set_item("paths", r.paths_per_pass.first().copied())?;
    d.set_item("vpl_seconds", r.generate_seconds)?;
    d.set_item("tree_seconds", r.tree_seconds)?;
    d.set_item("tree_bytes", r.tree_bytes)?;
    d.set_item("light_bytes", r.light_bytes)?;
    d.set_item("clamp_bound", r.clamp_bound)?;
    d.set_item("clamped", r.clamped_fraction)?;
    d.set_item("kept", (r.candidates, r.kept))?;
    match out.image.cut {
        Some(c) => d.set_item("cut", PyArray1::from_vec(py, c).reshape([h, w])?)?,
        None => d.set_item("cut", py.None())?,
    }
    d.set_item("rgb", rgb_array(py, out.image.image)?)?;
    Ok(d)
}

/// The film of the passes `render_pass` returned (in any order; all of them once):
/// `(rgb, aovs, metadata, stats)`, the image a whole render gives, bit for bit.
#[pyfunction]
fn merge<'py>(
    py: Python<'py>,
    scene: &Scene,
    options: &Bound<'py, PyDict>,
    passes: Vec<Bound<'py, PyDict>>,
    seconds: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let session = session(&scene.inner, options)?;
    let mut outs = Vec::with_capacity(passes.len());
    for d in &passes {
        let field = |k: &str| -> PyResult<Bound<'py, PyAny>> {
            d.get_item(k)?
                .ok_or_else(|| RenderError::new_err(format!("a pass without its '{k}'")))
        };
        let rgb: PyReadonlyArray3<'_, f32> = field("rgb")?.extract()?;
        let cut: Option<PyReadonlyArray2<'_, f32>> = field("cut")?.extract()?;
        let rays: (u64, u64, u64, u64) = field("rays")?.extract()?;
        let (candidates, kept): (u64, u64) = field("kept")?.extract()?;
        let vpls: Option<usize> = field("vpls")?.extract()?;
        let paths: Option<u64> = field("paths")?.extract()?;
        outs.push(PassOutput {
            index: field("index")?.extract()?,
            spp: field("spp")?.extract()?,
            seconds: field("seconds")?.extract()?,
            image: PassImage {
                image: array_image(&rgb)?,
                cut: cut.map(|c| c.as_array().iter().copied().collect()),
                stats: RayStats {
                    camera_rays: rays.0,
                    closest_rays: rays.1,
                    shadow_rays: rays.2,
                    bad_samples: rays.3,
                },
                complete: field("complete")?.extract()?,
            },
            report: ManyLightReport {
                vpls_per_pass: vpls.into_iter().collect(),
                paths_per_pass: paths.into_iter().collect(),
                generate_seconds: field("vpl_seconds")?.extract()?,
                tree_seconds: field("tree_seconds")?.extract()?,
                tree_bytes: field("tree_bytes")?.extract()?,
                light_bytes: field("light_bytes")?.extract()?,
                clamp_bound: field("clamp_bound")?.extract()?,
                clamped_fraction: field("clamped")?.extract()?,
                candidates,
                kept,
                ..Default::default()
            },
        });
    }
    let (film, report) = session.merge(outs, seconds).map_err(session_err)?;
    film_tuple(py, &session, film, report)
}

/// Reads an EXR, PNG, JPEG, HDR or PFM image as linear RGB: a (height, width, 3) float32
/// array (8-bit formats are decoded from sRGB).
#[pyfunction]
fn read_image(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyAny>> {
    let img = py.detach(|| Image::read(&path, false)).map_err(image_err)?;
    rgb_array(py, img)
}

/// Writes `rgb` with its AOV planes and string metadata as float32 EXR, atomically.
#[pyfunction]
fn write_exr(
    path: PathBuf,
    rgb: PyReadonlyArray3<'_, f32>,
    aovs: Vec<(String, PyReadonlyArray2<'_, f32>)>,
    metadata: Vec<(String, String)>,
) -> PyResult<()> {
    let img = array_image(&rgb)?;
    let mut planes = Vec::with_capacity(aovs.len());
    for (name, a) in &aovs {
        if a.shape() != [img.height, img.width] {
            return Err(ImageError::new_err(format!(
                "AOV '{name}' has shape {:?}, the image ({}, {})",
                a.shape(),
                img.height,
                img.width
            )));
        }
        planes.push((name.clone(), a.as_array().iter().copied().collect()));
    }
    img.write_exr(&path, &metadata, &planes).map_err(image_err)
}

/// Writes `rgb` as an 8-bit sRGB PNG at `exposure` stops, atomically.
#[pyfunction]
fn write_png(path: PathBuf, rgb: PyReadonlyArray3<'_, f32>, exposure: f32) -> PyResult<()> {
    array_image(&rgb)?
        .write_png(&path, exposure)
        .map_err(image_err)
}

/// The bytes of an 8-bit sRGB PNG of `rgb` at `exposure` stops.
#[pyfunction]
fn encode_png<'py>(
    py: Python<'py>,
    rgb: PyReadonlyArray3<'_, f32>,
    exposure: f32,
) -> PyResult<Bound<'py, PyBytes>> {
    Ok(PyBytes::new(py, &array_image(&rgb)?.encode_png(exposure)))
}

/// Error statistics of `image` against `reference` (the CLI's `compare`).
#[pyfunction]
fn compare<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'_, f32>,
    reference: PyReadonlyArray3<'_, f32>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = image::compare(&array_image(&image)?, &array_image(&reference)?).map_err(image_err)?;
    let d = PyDict::new(py);
    d.set_item("rel_mse", s.rel_mse)?;
    d.set_item("rmse", s.rmse)?;
    d.set_item("mae", s.mae)?;
    d.set_item("mean_ratio", s.mean_ratio.to_vec())?;
    Ok(d)
}

#[pymodule]
fn _manylights(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("SettingsError", py.get_type::<SettingsError>())?;
    m.add("RenderError", py.get_type::<RenderError>())?;
    m.add("ImageError", py.get_type::<ImageError>())?;
    m.add("INTEGRATORS", manylights::session::INTEGRATORS.to_vec())?;
    let qualities: Vec<&str> = manylights::auto::Quality::ALL
        .iter()
        .map(|q| q.name())
        .collect();
    m.add("QUALITIES", qualities)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Scene>()?;
    m.add_class::<RenderProgress>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(planned_passes, m)?)?;
    m.add_function(wrap_pyfunction!(pinned_options, m)?)?;
    m.add_function(wrap_pyfunction!(render_pass, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(write_exr, m)?)?;
    m.add_function(wrap_pyfunction!(write_png, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    Ok(())
}
