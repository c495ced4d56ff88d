//! What `render` shows the user: the progress bar while it runs, and after it the summary
//! (size, samples, speed, the many-light method's figures) and the cut-size map.

use anyhow::Result;
use manylights::film::Film;
use manylights::image;
use manylights::manylight::{ManyLightReport, SolverOptions};
use manylights::session::{Progress, Session};
use std::path::{Path, PathBuf};

pub fn progress_bar(quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(1);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} rendering [{bar:40}] {percent}% {elapsed} {msg}",
        )
        .unwrap_or(indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    b
}

/// Updates the bar from the session's progress (its ETA is the session's own, which
/// knows the passes and the time budget).
pub fn show_progress(bar: &indicatif::ProgressBar, p: &Progress) {
    bar.set_length(p.total.max(1));
    bar.set_position(p.done);
    let pass = match p.passes {
        Some(n) if n > 1 => format!("pass {}/{n} ", p.pass + 1),
        None => format!("pass {} ", p.pass + 1),
        _ => String::new(),
    };
    let eta = p
        .eta
        .map(|e| {
            format!(
                "(eta {})",
                indicatif::HumanDuration(std::time::Duration::from_secs_f64(e))
            )
        })
        .unwrap_or_default();
    bar.set_message(format!("{pass}{eta}"));
}

/// Writes `NAME-cut.png`, a false-colour map of the `cut.Y` plane, beside the EXR, for
/// the methods with cuts or clusters (brute force's "cut" is every light); returns its
/// path and the scale's top.
pub fn write_cut_map(session: &Session, film: &Film, exr: &Path) -> Result<Option<(PathBuf, f32)>> {
    let Some(cut) = film.aov("cut.Y") else {
        return Ok(None);
    };
    let brute = session
        .many_light()
        .is_some_and(|m| m.solver == SolverOptions::Brute);
    if brute || !cut.iter().any(|&c| c > 0.0) {
        return Ok(None);
    }
    let max = cut.iter().cloned().fold(1.0f32, f32::max);
    let fc = image::false_colour(cut, film.rgb.width, film.rgb.height, 1.0, max);
    let stem = exr.file_stem().and_then(|s| s.to_str()).unwrap_or("render");
    let p = exr.with_file_name(format!("{stem}-cut.png"));
    fc.write_png(&p, 0.0)?;
    Ok(Some((p, max)))
}

/// The render's summary on standard error.
pub fn print(session: &Session, film: &Film, report: Option<&ManyLightReport>, load_s: f64) {
    let (w, h) = (film.rgb.width, film.rgb.height);
    let samples = (w * h) as f64 * film.spp as f64;
    let name = session.settings().method.label();
    eprintln!(
        "{}x{} at {} spp ({}) with '{}' in {:.2} s (load {:.2} s): {:.2} M samples/s, {:.1} M rays/s",
        w,
        h,
        film.spp,
        session.sampler().name(),
        name,
        film.seconds,
        load_s,
        samples / film.seconds / 1e6,
        film.stats.total_rays() as f64 / film.seconds / 1e6
    );
    if let (Some(rep), Some(m)) = (report, session.many_light()) {
        eprintln!(
            "instant radiosity: {} virtual lights/pass ({} bytes each), {} passes, generated in {:.2} s; clamp bound {} ; clamped away {:.2}% of the image{}",
            rep.vpls_per_pass.first().copied().unwrap_or(0),
            std::mem::size_of::<manylights::vpl::VirtualLight>(),
            rep.vpls_per_pass.len(),
            rep.generate_seconds,
            if rep.clamp_bound.is_finite() {
                format!("{:.3} /m²", rep.clamp_bound)
            } else {
                "off".into()
            },
            rep.clamped_fraction * 100.0,
            if m.lights.compensate { " (restored by compensation)" } else { "" }
        );
        if rep.candidates > 0 {
            eprintln!(
                "VPL rejection: kept {} of {} particle lights ({:.1}%)",
                rep.kept,
                rep.candidates,
                100.0 * rep.kept as f64 / rep.candidates as f64
            );
        }
        if let Some(mr) = &rep.matrix {
            eprintln!(
                "matrix: {} rows, {:.0} clusters; rows {:.2} s, clustering {:.2} s, columns {:.2} s{}",
                mr.rows,
                mr.columns,
                mr.row_seconds,
                mr.cluster_seconds,
                mr.column_seconds,
                if mr.predicted_error > 0.0 {
                    format!("; predicted relative error {:.2e}", mr.predicted_error)
                } else {
                    String::new()
                }
            );
        } else if m.solver != SolverOptions::Brute {
            eprintln!(
                "lightcuts: mean cut {:.1} ({:.2}% of the lights), largest pixel mean {:.0}; trees {} KiB built in {:.3} s",
                rep.mean_cut,
                100.0 * rep.mean_cut / rep.vpls_per_pass.first().copied().unwrap_or(1).max(1) as f64,
                rep.max_cut,
                rep.tree_bytes / 1024,
                rep.tree_seconds
            );
        }
    }
    if let Some(e) = film.predicted_rel_mse {
        eprintln!(
            "{} passes, predicted relMSE {e:.2e} (from the spread between them)",
            film.passes
        );
    }
    for n in &film.notes {
        eprintln!("note: {n}");
    }
    if film.stats.bad_samples > 0 {
        eprintln!(
            "warning: {} samples had non-finite radiance and were dropped",
            film.stats.bad_samples
        );
    }
}
