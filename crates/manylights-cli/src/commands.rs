//! The commands besides `render`: `info`, `compare`, `convert`, `export`, and the
//! helpers the commands share (scene parameters, sizes, warnings, output paths).

use anyhow::{bail, Context, Result};
use manylights::image::{self, Image};
use manylights::scene::{self, LoadOptions, SceneDesc};
use std::path::{Path, PathBuf};

pub fn cmd_convert(input: &Path, output: &Path, exposure: f32, downsample: usize) -> Result<()> {
    let mut img =
        Image::read(input, false).with_context(|| format!("reading {}", input.display()))?;
    if downsample > 1 {
        if !(img.width.is_multiple_of(downsample) && img.height.is_multiple_of(downsample)) {
            bail!(
                "--downsample {downsample} does not divide {}x{}",
                img.width,
                img.height
            );
        }
        img = img.downsample(downsample);
    } else if downsample == 0 {
        bail!("--downsample must be at least 1");
    }
    match output.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => img.write_png(output, exposure)?,
        Some(e) if e.eq_ignore_ascii_case("exr") => img.write_exr(output, &[], &[])?,
        _ => bail!("{}: the output must end in .png or .exr", output.display()),
    }
    Ok(())
}

pub fn parse_defines(d: &[String]) -> Result<Vec<(String, String)>> {
    d.iter()
        .map(|s| match s.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => bail!("-D expects NAME=VALUE, got '{s}'"),
        })
        .collect()
}

pub fn parse_res(s: &str) -> Result<(usize, usize)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--res expects WIDTHxHEIGHT, got '{s}'"))?;
    let w: usize = w
        .trim()
        .parse()
        .with_context(|| format!("bad width in --res '{s}'"))?;
    let h: usize = h
        .trim()
        .parse()
        .with_context(|| format!("bad height in --res '{s}'"))?;
    manylights::session::check_resolution(w, h).map_err(crate::flag)?;
    Ok((w, h))
}

pub fn print_warnings(w: &[scene::Warning], quiet: bool) {
    if quiet {
        return;
    }
    const MAX: usize = 20;
    for x in w.iter().take(MAX) {
        eprintln!("warning: {x}");
    }
    if w.len() > MAX {
        eprintln!(
            "warning: … and {} more (see `manylights info`)",
            w.len() - MAX
        );
    }
}

/// Output paths (EXR, PNG) for a render.
pub fn outputs(output: Option<&Path>, scene: &Path) -> Result<(PathBuf, PathBuf)> {
    let base = match output {
        Some(o) => o.to_path_buf(),
        None => {
            let stem = scene
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("render");
            PathBuf::from(format!("{stem}.exr"))
        }
    };
    let ext = base
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !matches!(ext.as_str(), "exr" | "png" | "") {
        bail!("output {} must end in .exr or .png", base.display());
    }
    let exr = base.with_extension("exr");
    let png = base.with_extension("png");
    let dir = exr
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        bail!("output directory {} does not exist", dir.display());
    }
    let probe = dir.join(format!(".manylights-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok((exr, png))
}

pub fn cmd_export(args: &crate::ExportArgs) -> Result<()> {
    if args.out.exists() && !args.out.is_dir() {
        bail!("--out {} exists and is not a directory", args.out.display());
    }
    let opts = LoadOptions {
        params: parse_defines(&args.define)?,
        daylight: args.daylight.daylight()?,
        ..Default::default()
    };
    let mut desc: SceneDesc = scene::load_desc(&args.scene, &opts)?;
    if let Some(r) = &args.res {
        let (w, h) = parse_res(r)?;
        desc.film.width = w;
        desc.film.height = h;
    }
    if let Some(s) = args.spp {
        if s == 0 {
            bail!("--spp must be at least 1");
        }
        desc.spp = s;
    }
    if let Some(d) = args.max_depth {
        desc.integrator.max_depth = d;
    }
    print_warnings(&desc.warnings, false);
    let s = crate::export::export(&desc, &args.out)?;
    eprintln!(
        "exported {} triangles in {} meshes ({} bitmaps) to {}",
        s.triangles,
        s.meshes,
        s.textures,
        args.out.join("scene.json").display()
    );
    Ok(())
}

pub fn cmd_compare(a: &Path, b: &Path, map: Option<&Path>) -> Result<()> {
    let img = Image::read(a, false)?;
    let reference = Image::read(b, false)?;
    let s = image::compare(&img, &reference)?;
    outln!("relMSE {:.4e}", s.rel_mse);
    outln!("RMSE   {:.4e}", s.rmse);
    outln!("MAE    {:.4e}", s.mae);
    outln!(
        "mean ratio (image/reference) R {:.5} G {:.5} B {:.5}",
        s.mean_ratio[0],
        s.mean_ratio[1],
        s.mean_ratio[2]
    );
    if let Some(m) = map {
        let e = image::rel_error_map(&img, &reference);
        let fc = image::false_colour(&e, img.width, img.height, 1e-4, 1.0);
        fc.write_png(m, 0.0)?;
        outln!(
            "error map (relative squared error, log scale 1e-4 … 1) written to {}",
            m.display()
        );
    }
    Ok(())
}

fn human_bytes(b: usize) -> String {
    if b >= 1 << 30 {
        format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64)
    } else if b >= 1 << 20 {
        format!("{:.1} MiB", b as f64 / (1u64 << 20) as f64)
    } else {
        format!("{:.1} KiB", b as f64 / 1024.0)
    }
}

pub fn cmd_info(path: &Path, define: &[String], daylight: &crate::DaylightArgs) -> Result<()> {
    let opts = LoadOptions {
        params: parse_defines(define)?,
        daylight: daylight.daylight()?,
        ..Default::default()
    };
    let s = scene::load(path, &opts)?;
    let st = &s.stats;
    outln!("scene       {}", s.source.display());
    outln!(
        "loaded in   {:.3} s, built in {:.3} s",
        st.load_seconds,
        st.build_seconds
    );
    outln!(
        "film        {}x{}, {} spp",
        s.camera.width,
        s.camera.height,
        s.spp
    );
    outln!(
        "integrator  {} (max_depth {}, rr_depth {})",
        s.integrator.name,
        s.integrator.max_depth,
        s.integrator.rr_depth
    );
    outln!(
        "sampler     {}",
        match s.integrator.sampler {
            Some(k) => format!("{} (as the scene names)", k.name()),
            None => "sobol (the scene names none)".to_string(),
        }
    );
    outln!(
        "triangles   {} ({} after instancing)",
        st.triangles,
        st.instanced_triangles
    );
    let mut extra = String::new();
    if st.normal_mapped_meshes > 0 || st.alpha_tested_meshes > 0 {
        extra = format!(
            " ({} normal-mapped, {} alpha-tested)",
            st.normal_mapped_meshes, st.alpha_tested_meshes
        );
    }
    outln!(
        "meshes      {}{extra}, instances {}",
        st.meshes,
        st.instances
    );
    let b = s.geometry.bounds;
    outln!(
        "bounds      [{:.3}, {:.3}, {:.3}] – [{:.3}, {:.3}, {:.3}]",
        b.min.x,
        b.min.y,
        b.min.z,
        b.max.x,
        b.max.y,
        b.max.z
    );
    let mats: Vec<String> = st
        .materials_by_type
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
    outln!(
        "materials   {}",
        if mats.is_empty() {
            "none".into()
        } else {
            mats.join(", ")
        }
    );
    let lights: Vec<String> = st
        .lights_by_type
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
    outln!(
        "emitters    {}",
        if lights.is_empty() {
            "none".into()
        } else {
            lights.join(", ")
        }
    );
    outln!("light tree  {} nodes", s.lights.sampler.node_count());
    outln!(
        "memory      geometry + BVH {}, textures {}",
        human_bytes(st.geometry_bytes),
        human_bytes(st.texture_bytes)
    );
    outln!("warnings    {}", s.warnings.len());
    for w in &s.warnings {
        outln!("  {w}");
    }
    Ok(())
}

/// `render --ray ADDRESS`: the render on Ray through the Python package
/// (`python -m manylights.distributed`), its options as the keywords of
/// `manylights.render`.
/// How `render --ray` hands a render to Ray.
pub struct OnRay<'a> {
    /// `HOST:PORT` or `local:N`.
    pub address: &'a str,
    /// Send the scene's folder to the workers.
    pub ship: bool,
    /// Of the PNG, in stops.
    pub exposure: f32,
    pub quiet: bool,
}

pub fn render_on_ray(
    scene: &Path,
    ray: &OnRay,
    o: &manylights::session::Options,
    load: &serde_json::Value,
    exr: &Path,
) -> Result<()> {
    let options = serde_json::json!({
        "integrator": o.integrator, "quality": o.quality, "time": o.time,
        "resolution": o.resolution.map(|(w, h)| [w, h]), "spp": o.spp, "seed": o.seed,
        "threads": o.threads.filter(|&t| t > 0), "max_depth": o.max_depth,
        "sampler": o.sampler, "vpls": o.vpls, "passes": o.passes, "clamp": o.clamp,
        "compensate": o.compensate, "vsl": o.vsl, "vpl_rejection": o.vpl_rejection,
        "direct": o.direct, "error": o.error, "max_cut": o.max_cut,
        "reconstruct": o.reconstruct, "rows": o.rows, "columns": o.columns,
        "budget": o.budget,
    });
    let python = std::env::var("MANYLIGHTS_PYTHON").unwrap_or_else(|_| "python3".into());
    manylights_serve::runner::check_ray_address(ray.address).map_err(anyhow::Error::msg)?;
    let mut cmd = manylights_serve::runner::ray_command(&python, ray.address);
    cmd.arg(scene)
        .arg("-o")
        .arg(exr)
        .args(["--options", &options.to_string()])
        .args(["--load-options", &load.to_string()])
        .args(["--exposure", &ray.exposure.to_string()]);
    if ray.ship {
        cmd.arg("--ship");
    }
    if ray.quiet {
        cmd.arg("-q");
    }
    let status = cmd.status().with_context(|| {
        format!(
            "--ray runs '{python} -m manylights.distributed' (pip install \"./crates/manylights-py[distributed]\"; MANYLIGHTS_PYTHON names the interpreter)"
        )
    })?;
    if !status.success() {
        bail!(
            "the render on Ray failed (exit status {})",
            status.code().unwrap_or(-1)
        );
    }
    Ok(())
}
