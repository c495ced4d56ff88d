#!/usr/bin/env python3
"""The benchmark report: every method against the reference, and against Mitsuba 3, on the
scene suite, with plots — one command (see README.md, "Benchmark report").

    python3 tools/report/report.py [--suite quick|full] [--out report] [--repeats N]
                                   [--scenes NAME,...] [--no-mitsuba] [--no-cycles]

Sets up what it needs by itself: builds `manylights` (cargo, release), makes a virtual
environment `.venv-report` with matplotlib and Pillow (and Mitsuba 3 when pip can install it;
the comparison is skipped, saying why, when it cannot), a second one, `.venv-cycles`, with
Blender's `bpy` on Python 3.13 for Cycles (light tree on and off; skipped, saying why, when
there is no Python 3.13 or pip cannot install bpy), generates the suite's large scene and
the references the repo does not bundle, renders every scene with every method at a ladder of
budgets, and writes OUT/REPORT.md with log-log time-to-error plots, a scaling plot, image
strips with false-colour error maps and a table of headline ratios.

Every error figure is `manylights compare IMAGE REFERENCE` on the saved images (its relMSE:
mean over pixels and channels of (x - ref)^2 / (ref^2 + 0.01)), so the report agrees with what
the tool says. Times are wall seconds of the render itself (the renderer's own summary line for
manylights, the render call for Mitsuba, path tracing after scene sync for Cycles), medians
of --repeats runs. Cycles renders the scene as `manylights export` writes it
(tools/report/cycles_render.py; how each material and light maps: docs/cycles.md).
"""
import argparse
import datetime
import glob
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
VENV = os.path.join(ROOT, ".venv-report")
CYCLES_VENV = os.path.join(ROOT, ".venv-cycles")
BPY_VERSION = "5.2.3"  # needs Python 3.13: bpy wheels exist for one Python version each
BIN = os.path.join(ROOT, "target", "release", "manylights")


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def run(cmd, check=True, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if check and p.returncode != 0:
        raise SystemExit(f"error: {' '.join(cmd)} failed ({p.returncode}):\n{p.stderr.strip()[-2000:]}")
    return p


def ensure_environment():
    """Re-runs this script inside .venv-report, creating it when needed."""
    if os.environ.get("MANYLIGHTS_REPORT_VENV") == "1":
        return
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        log(f"creating {VENV} ...")
        run([sys.executable, "-m", "venv", VENV])
        run([py, "-m", "pip", "install", "-q", "matplotlib", "pillow"])
        # Mitsuba 3 is the anchor; its absence is reported, not fatal
        r = run([py, "-m", "pip", "install", "-q", "mitsuba==3.9.1"], check=False)
        if r.returncode != 0:
            log("note: mitsuba could not be installed; its rows will be skipped")
    env = dict(os.environ, MANYLIGHTS_REPORT_VENV="1")
    llvm = find_libllvm()
    if llvm:
        env.setdefault("DRJIT_LIBLLVM_PATH", llvm)
    os.execve(py, [py] + sys.argv, env)


LLVM_MIN = 17  # Dr.Jit 1.5 emits llvm.minimum/maximum, which LLVM 14 and 15 cannot lower on x86


def find_libllvm():
    """Newest libLLVM >= LLVM_MIN for Mitsuba's llvm variant; installs Debian's libllvm19
    when there is none and apt-get can (root). None when there is none: the llvm rows then
    fail and the report names the reason."""
    def newest():
        found = []
        for d in ("/usr/lib/x86_64-linux-gnu", "/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu",
                  "/usr/local/lib", "/usr/lib"):
            for f in glob.glob(os.path.join(d, "libLLVM*.so*")):
                m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(f))
                if m and int(m.group(1)) >= LLVM_MIN:
                    found.append((int(m.group(1)), f))
        return max(found)[1] if found else None
    lib = newest()
    if lib is None and shutil.which("apt-get") and hasattr(os, "geteuid") and os.geteuid() == 0:
        log("installing libllvm19 for Mitsuba's llvm variant (apt-get) ...")
        run(["apt-get", "install", "-y", "-q", "libllvm19"], check=False)
        lib = newest()
    return lib


def build():
    log("building manylights (release) ...")
    run(["cargo", "build", "--release", "--bin", "manylights", "--bin", "manylights-bench"], cwd=ROOT)


# --------------------------------------------------------------------------- the suite

def suite(quick, out):
    gen = run([BIN, "bench", "suite-scenes", "--out", os.path.join(out, "scenes")]).stdout.split()
    highpoly = gen[0]
    res_small = (128, 128) if quick else (256, 256)
    return [
        # name, scene, bundled reference (Mitsuba 3, 256x256) or None, resolution, what it tests
        ("cbox", "scenes/cbox/cbox.xml", "scenes/cbox/ref/cbox.exr", (256, 256), "diffuse Cornell box"),
        ("cbox-glossy", "scenes/cbox/cbox-glossy.xml", "scenes/cbox/ref/cbox-glossy.exr", (256, 256),
         "glossy floor and box"),
        ("cbox-manylights", "scenes/cbox/cbox-manylights.xml", "scenes/cbox/ref/cbox-manylights.exr",
         (256, 256), "1024 small emitters"),
        ("interior", "scenes/interior/interior.xml", None, (res_small[0], res_small[1] * 3 // 4),
         "textured interior, sun, sky and a lamp"),
        ("highpoly", highpoly, None, res_small, "Cornell box with a 261k-triangle sphere"),
    ]


def methods(quick):
    """(name, [(label, args)]) ladders of budgets, cheapest first."""
    if quick:
        pt = [4, 16, 64, 256]
        vl = [(1000, 1), (10000, 1)]
    else:
        pt = [4, 16, 64, 256, 1024]
        vl = [(1000, 1), (10000, 1), (10000, 4), (100000, 4)]
    m = [("path", [(f"{s} spp", ["--integrator", "path", "--spp", str(s)]) for s in pt])]
    m.append(("lightcuts", [(f"{v // 1000}k x {s}", ["--integrator", "lightcuts", "--vpls", str(v), "--spp", str(s)])
                            for v, s in vl]))
    m.append(("slc", [(f"{v // 1000}k x {s}", ["--integrator", "slc", "--vpls", str(v), "--spp", str(s)])
                      for v, s in vl]))
    m.append(("mdlc", [(f"{v // 1000}k x {s * 4}", ["--integrator", "mdlc", "--vpls", str(v), "--spp", str(s * 4),
                                                    "--error", "0.08"]) for v, s in vl]))
    m.append(("mrcs", [(f"{v // 1000}k", ["--integrator", "mrcs", "--vpls", str(v), "--spp", "1"]) for v, _ in vl]))
    m.append(("lightslice", [(f"{v // 1000}k", ["--integrator", "lightslice", "--vpls", str(v), "--spp", "1"])
                             for v, _ in vl]))
    # the clustered-visibility baselines shade every light (one shadow ray per cluster):
    # their cost grows with the lights, so their ladder stops lower
    vis = [1000] if quick else [1000, 10000]
    m.append(("visclust", [(f"{v // 1000}k", ["--integrator", "visclust", "--vpls", str(v), "--spp", "1"])
                           for v in vis]))
    m.append(("kmeans-vis", [(f"{v // 1000}k", ["--integrator", "kmeans-vis", "--vpls", str(v), "--spp", "1"])
                             for v in vis]))
    m.append(("ir", [(f"1k x {p} passes", ["--integrator", "ir", "--vpls", "1000", "--passes", str(p), "--spp", "1"])
                     for p in ([1, 4] if quick else [1, 4, 16])]))
    # instant radiosity made unbiased (Kollig-Keller compensation of the clamp) and with
    # virtual spherical lights (Hasan et al. 2009)
    m.append(("ir+comp", [(f"1k x {p} passes", ["--integrator", "ir", "--vpls", "1000", "--passes", str(p),
                                                "--spp", "1", "--compensate"]) for p in ([1, 4] if quick else [1, 4, 16])]))
    m.append(("ir+vsl", [(f"1k x {p} passes", ["--integrator", "ir", "--vpls", "1000", "--passes", str(p),
                                               "--spp", "1", "--vsl"]) for p in ([1, 4] if quick else [1, 4, 16])]))
    # with the particle lights kept by their image contribution (Georgiev & Slusallek 2010)
    m.append(("ir+rej", [(f"1k x {p} passes", ["--integrator", "ir", "--vpls", "1000", "--passes", str(p),
                                               "--spp", "1", "--vpl-rejection"]) for p in ([1, 4] if quick else [1, 4, 16])]))
    # instant radiosity as the issue asks for it (clamped + compensated), summed by
    # multidimensional lightcuts: many lights and gather points per pixel at the cost of a
    # cut per pixel, with a loose per-cluster threshold (error 0.32: 8% per cluster)
    m.append(("mdlc+comp", [(f"100k x {s}", ["--integrator", "mdlc", "--vpls", "100000", "--spp", str(s),
                                               "--error", "0.32", "--compensate"])
                            for s in ([16, 64] if quick else [16, 64, 256])]))
    return m


# --------------------------------------------------------------------------- measuring

TIME_RE = re.compile(r" in ([0-9.]+) s \(load")


def render(scene, out_exr, res, args, seed):
    cmd = [BIN, "render", scene, "-o", out_exr, "--res", f"{res[0]}x{res[1]}", "--seed", str(seed)] + args
    if "--sampler" not in args:
        # our own sampler, whatever the scene names (the anchors name Mitsuba's independent one)
        cmd += ["--sampler", "sobol"]
    p = run(cmd, cwd=ROOT)
    m = TIME_RE.search(p.stderr)
    if not m:
        raise SystemExit(f"error: no timing in the output of {' '.join(cmd)}:\n{p.stderr[-1000:]}")
    return float(m.group(1))


def compare(img, ref, error_map=None, mean=False):
    """relMSE of img against ref (and, with mean=True, the image ÷ reference mean per channel)."""
    cmd = [BIN, "compare", img, ref] + (["--error-map", error_map] if error_map else [])
    out = run(cmd).stdout
    m = re.search(r"relMSE\s+([0-9.eE+-]+)", out)
    v = float(m.group(1))
    if v != v:
        raise SystemExit(f"error: NaN relMSE for {img}")
    if mean:
        r = re.search(r"R ([0-9.]+) G ([0-9.]+) B ([0-9.]+)", out)
        return v, tuple(float(x) for x in r.groups()) if r else (float("nan"),) * 3
    return v


def measure(scene, tag, res, args, repeats, out):
    times = []
    exr = os.path.join(out, "renders", f"{tag}.exr")
    for k in range(repeats):
        times.append(render(scene, exr if k == 0 else exr.replace(".exr", ".rep.exr"), res, args, seed=k))
    for f in (exr.replace(".exr", ".rep.exr"), exr.replace(".exr", ".rep.png")):
        if os.path.exists(f):
            os.remove(f)
    return statistics.median(times), (max(times) / min(times) if min(times) > 0 else 1.0), exr


def make_reference(name, scene, res, quick, out):
    """Our path tracer at high spp (cached), and Mitsuba's render of the same for a check."""
    spp = 1024 if quick else 8192
    exr = os.path.join(out, "refs", f"{name}-{res[0]}x{res[1]}-{spp}spp.exr")
    if not os.path.exists(exr):
        log(f"  reference for {name}: path tracer, {spp} spp ...")
        render(scene, exr, res, ["--integrator", "path", "--spp", str(spp)], seed=12345)
    return exr, spp


def mitsuba_available():
    try:
        import mitsuba  # noqa: F401
        return True, ""
    except Exception as e:  # noqa: BLE001 - any import failure means: skip, with the reason
        return False, f"mitsuba not importable ({type(e).__name__}: {e})"


def mitsuba_render(scene, res, spp, variant, out_exr, repeats):
    """Median seconds of Mitsuba's render call (after a warm-up for JIT variants)."""
    # Mitsuba reads the film size from the scene: a copy with the resolution substituted
    src = open(os.path.join(ROOT, scene) if not os.path.isabs(scene) else scene).read()
    src = re.sub(r'(<integer name="width" value=")[^"]*', rf'\g<1>{res[0]}', src)
    src = re.sub(r'(<integer name="height" value=")[^"]*', rf'\g<1>{res[1]}', src)
    d = os.path.dirname(os.path.join(ROOT, scene) if not os.path.isabs(scene) else scene)
    tmp = os.path.join(d, f".report-{os.getpid()}.xml")
    with open(tmp, "w") as f:
        f.write(src)
    try:
        p = run([sys.executable, os.path.join(ROOT, "tools", "bench", "mitsuba_time.py"), tmp, variant, str(spp),
                 str(repeats), out_exr], check=False)
    finally:
        os.remove(tmp)
    if p.returncode != 0:
        lines = p.stderr.strip().splitlines()
        # LLVM prints its reason first and a dump of the selection DAG after it
        why = [ln for ln in lines if ln.startswith("LLVM ERROR")] or lines[-1:] or [f"exit {p.returncode}"]
        return None, why[0]
    j = json.loads(p.stdout.strip().splitlines()[-1])
    return statistics.median(j["times"]), ""


def find_python313():
    """A working Python 3.13 interpreter: on PATH, or under pyenv (whose shims refuse versions
    that are installed but not selected)."""
    cands = [shutil.which("python3.13")]
    root = os.environ.get("PYENV_ROOT", os.path.expanduser("~/.pyenv"))
    cands += sorted(glob.glob(os.path.join(root, "versions", "3.13*", "bin", "python3.13")), reverse=True)
    for c in cands:
        if c and run([c, "-c", "import sys; assert sys.version_info[:2] == (3, 13)"], check=False).returncode == 0:
            return c
    return None


def cycles_environment():
    """(python of .venv-cycles with bpy, "") or (None, why not), creating the venv when needed."""
    py = os.path.join(CYCLES_VENV, "bin", "python")
    probe = ["-c", "import bpy, sys; print(bpy.app.version_string)"]
    if not os.path.exists(py):
        py313 = find_python313()
        if py313 is None:
            return None, f"bpy {BPY_VERSION} needs Python 3.13, which was not found (PATH or pyenv)"
        log(f"creating {CYCLES_VENV} with {py313} and bpy {BPY_VERSION} (a ~400 MB download) ...")
        r = run([py313, "-m", "venv", CYCLES_VENV], check=False)
        if r.returncode != 0:
            return None, f"python3.13 -m venv failed: {r.stderr.strip().splitlines()[-1:]}"
    r = run([py] + probe, check=False)
    if r.returncode != 0:
        r = run([py, "-m", "pip", "install", "-q", f"bpy=={BPY_VERSION}"], check=False)
        if r.returncode != 0:
            tail = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
            return None, f"pip install bpy=={BPY_VERSION} failed ({tail})"
        r = run([py] + probe, check=False)
        if r.returncode != 0:
            tail = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
            return None, f"bpy installed but not importable ({tail})"
    return py, ""


def cycles_export(scene, res, out, name):
    d = os.path.join(out, "cycles", name)
    run([BIN, "export", scene, "--out", d, "--res", f"{res[0]}x{res[1]}"], cwd=ROOT)
    return d


def cycles_render(py, export_dir, spp, light_tree, out_exr, repeats):
    """(median seconds of Cycles' path tracing, notes, "") or (None, [], why)."""
    p = run([py, os.path.join(ROOT, "tools", "report", "cycles_render.py"), export_dir, out_exr, "--spp", str(spp),
             "--light-tree", "on" if light_tree else "off", "--repeats", str(repeats)], check=False)
    line = next((l for l in p.stdout.splitlines()[::-1] if l.startswith("CYCLES-RESULT ")), None)
    if p.returncode != 0 or line is None:
        err = (p.stderr.strip() or p.stdout.strip()).splitlines()
        return None, [], err[-1] if err else f"exit {p.returncode}"
    j = json.loads(line[len("CYCLES-RESULT "):])
    return statistics.median(j["times"]), j["notes"], ""


# --------------------------------------------------------------------------- pictures

def plot_time_to_error(name, curves, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    for label, pts in curves.items():
        pts = sorted(pts)
        # anchors dashed (Mitsuba) or dotted with squares in greys (Cycles: past the 10 colours
        # of the default cycle, which would repeat ours)
        style = {"ls": "--"} if label.startswith("mitsuba") else {"ls": "-"}
        if label.startswith("cycles"):
            style = {"ls": ":", "marker": "s", "color": "black" if label == "cycles lighttree" else "0.55"}
        ax.loglog([p[0] for p in pts], [p[1] for p in pts], **{"marker": "o", **style}, ms=3.5, label=label)
    ax.set_xlabel("wall seconds")
    ax.set_ylabel("relMSE vs reference")
    ax.set_title(name)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_scaling(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.8), dpi=110)
    for solver, pts in rows.items():
        pts = sorted(pts)
        a.loglog([p[0] for p in pts], [p[1] for p in pts], marker="o", label=solver)
        b.loglog([p[0] for p in pts], [p[2] for p in pts], marker="o", label=solver)
    a.set_xlabel("virtual lights")
    a.set_ylabel("seconds")
    b.set_xlabel("virtual lights")
    b.set_ylabel("lights or clusters per gather point")
    for ax in (a, b):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def strip(images, path, tile=160):
    from PIL import Image, ImageDraw
    ims = []
    for label, png in images:
        im = Image.open(png).convert("RGB")
        im = im.resize((tile, int(tile * im.height / im.width)))
        canvas = Image.new("RGB", (tile, im.height + 16), (255, 255, 255))
        canvas.paste(im, (0, 16))
        ImageDraw.Draw(canvas).text((3, 2), label[:28], fill=(0, 0, 0))
        ims.append(canvas)
    h = max(i.height for i in ims)
    out = Image.new("RGB", (tile * len(ims), h), (255, 255, 255))
    for k, i in enumerate(ims):
        out.paste(i, (k * tile, 0))
    out.save(path)


def interp_log(pts, t):
    """relMSE at time t by log-log interpolation (None outside the measured range)."""
    pts = sorted(pts)
    for (t0, e0), (t1, e1) in zip(pts, pts[1:]):
        if t0 <= t <= t1 and t1 > t0:
            f = (math.log(t) - math.log(t0)) / (math.log(t1) - math.log(t0))
            return math.exp(math.log(e0) + f * (math.log(e1) - math.log(e0)))
    return None


# --------------------------------------------------------------------------- main

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", choices=["quick", "full"], default="quick")
    ap.add_argument("--out", default=os.path.join(ROOT, "report"))
    ap.add_argument("--repeats", type=int, default=None, help="runs per measurement [quick 1, full 3]")
    ap.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba 3 rows")
    ap.add_argument("--no-cycles", action="store_true", help="skip the Blender Cycles rows")
    ap.add_argument("--scenes", default=None,
                    help="comma-separated scene names to render (e.g. cbox,interior) [default: all]; "
                         "the light-count scaling section runs only with all scenes or with 'scaling' named")
    a = ap.parse_args()
    ensure_environment()
    quick = a.suite == "quick"
    repeats = a.repeats or (1 if quick else 3)
    out = os.path.abspath(a.out)
    for d in ("renders", "refs", "plots", "strips", "scenes"):
        os.makedirs(os.path.join(out, d), exist_ok=True)
    build()
    mts_ok, mts_why = (False, "--no-mitsuba") if a.no_mitsuba else mitsuba_available()
    cy_py, cy_why = (None, "--no-cycles") if a.no_cycles else cycles_environment()
    if cy_py is None:
        log(f"note: Blender Cycles skipped: {cy_why}")
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    md = [f"# manylights benchmark report ({a.suite} suite)\n",
          f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC · {cpu} · {os.cpu_count()} cores · "
          f"{platform.python_version()} · regenerate with `python3 tools/report/report.py --suite {a.suite}`\n",
          f"Times are medians of {repeats} run(s); the spread (slowest ÷ fastest) is given per row. "
          "Errors are `manylights compare` on the saved images.\n"]
    headline = []
    skipped = []
    if not mts_ok:
        skipped.append(f"Mitsuba 3: {mts_why}")
    if cy_py is None:
        skipped.append(f"Blender Cycles: {cy_why}")
    scenes = suite(quick, out)
    wanted = None if a.scenes is None else [x.strip() for x in a.scenes.split(",") if x.strip()]
    if wanted is not None:
        unknown = [w for w in wanted if w != "scaling" and w not in [x[0] for x in scenes]]
        if unknown:
            raise SystemExit(f"error: unknown scene(s) {', '.join(unknown)} "
                             f"(the suite has {', '.join(x[0] for x in scenes)}, and 'scaling')")
        scenes = [x for x in scenes if x[0] in wanted]
    for name, scene, ref, res, what in scenes:
        log(f"scene {name} ...")
        if ref is None:
            ref, ref_spp = make_reference(name, scene, res, quick, out)
            ref_note = f"our path tracer, {ref_spp} spp"
        else:
            ref = os.path.join(ROOT, ref)
            ref_note = "Mitsuba 3.9.1 reference (bundled)"
        curves, table = {}, []
        for mname, ladder in methods(quick):
            for label, args in ladder:
                tag = f"{name}-{re.sub('[^0-9a-z-]+', '_', mname)}-{re.sub('[^0-9a-z]+', '_', label)}"
                t, spread, exr = measure(scene, tag, res, args, repeats, out)
                e = compare(exr, ref)
                curves.setdefault(mname, []).append((t, e))
                table.append((mname, label, t, spread, e, exr))
                log(f"  {mname:10s} {label:16s} {t:8.2f} s  relMSE {e:.3e}")
        if mts_ok:
            for variant in ("scalar_rgb", "llvm_ad_rgb"):
                # the quick suite takes the fast variant to 256 spp too: the many-light
                # methods' cheapest rungs take a few seconds
                ladder = [16, 64, 256] if variant == "llvm_ad_rgb" else [16, 64]
                for spp in (ladder if quick else [16, 64, 256, 1024]):
                    exr = os.path.join(out, "renders", f"{name}-mitsuba-{variant}-{spp}.exr")
                    t, why = mitsuba_render(scene, res, spp, variant, exr, repeats)
                    if t is None:
                        skipped.append(f"Mitsuba {variant} on {name}: {why}")
                        break
                    e = compare(exr, ref)
                    curves.setdefault(f"mitsuba {variant}", []).append((t, e))
                    table.append((f"mitsuba {variant}", f"{spp} spp", t, 1.0, e, exr))
                    log(f"  mitsuba {variant} {spp} spp {t:8.2f} s  relMSE {e:.3e}")
            # our reference checked against Mitsuba's at the highest spp it ran
            if ref_note.startswith("our") and any(r[0] == "mitsuba llvm_ad_rgb" for r in table):
                last = [r for r in table if r[0] == "mitsuba llvm_ad_rgb"][-1]
                ref_note += f"; Mitsuba llvm at {last[1]} against it: relMSE {last[4]:.2e}"
        cy_notes = []
        if cy_py is not None:
            export_dir = cycles_export(scene, res, out, name)
            for lt in (True, False):
                label = "cycles lighttree" if lt else "cycles no-lighttree"
                for spp in ([16, 64] if quick else [16, 64, 256, 1024]):
                    exr = os.path.join(out, "renders", f"{name}-cycles-{'lt' if lt else 'nolt'}-{spp}.exr")
                    t, notes, why = cycles_render(cy_py, export_dir, spp, lt, exr, repeats)
                    if t is None:
                        skipped.append(f"{label} on {name}: {why}")
                        break
                    cy_notes += [n for n in notes if n not in cy_notes]
                    e, mean = compare(exr, ref, mean=True)
                    curves.setdefault(label, []).append((t, e))
                    table.append((label, f"{spp} spp", t, 1.0, e, exr))
                    log(f"  {label} {spp} spp {t:8.2f} s  relMSE {e:.3e}  mean ratio {mean[0]:.4f} {mean[1]:.4f} "
                        f"{mean[2]:.4f}")
                    if lt and spp == (64 if quick else 1024):
                        ref_note += (f"; Cycles (light tree) at {spp} spp against it: relMSE {e:.2e}, mean ratio "
                                     f"R {mean[0]:.4f} G {mean[1]:.4f} B {mean[2]:.4f}")
        plot = os.path.join(out, "plots", f"{name}.png")
        plot_time_to_error(f"{name}: {what}", curves, plot)
        # equal time: each method's run closest to the path tracer's median-budget time
        pt_runs = sorted(r for r in table if r[0] == "path")
        t_eq = pt_runs[len(pt_runs) // 2][2]
        ref_png = os.path.join(out, "renders", f"{name}-reference.png")
        run([BIN, "convert", ref, ref_png])
        sel = []
        for mname in dict.fromkeys(r[0] for r in table):
            rows = [r for r in table if r[0] == mname]
            sel.append(min(rows, key=lambda r: abs(math.log(r[2] / t_eq))))
        strip_imgs = [("reference", ref_png)]
        err_imgs = []
        for r in sel:
            png = r[5].replace(".exr", ".png")
            if not os.path.exists(png):
                run([BIN, "convert", r[5], png])
            strip_imgs.append((f"{r[0]} {r[2]:.1f}s", png))
            em = os.path.join(out, "renders", f"{os.path.basename(r[5])[:-4]}-err.png")
            compare(r[5], ref, em)
            err_imgs.append((f"{r[0]} {r[4]:.1e}", em))
        strip(strip_imgs, os.path.join(out, "strips", f"{name}.png"))
        strip(err_imgs, os.path.join(out, "strips", f"{name}-error.png"))
        md.append(f"\n## {name} — {what}\n\n{res[0]}×{res[1]}; reference: {ref_note}.\n")
        md.append(f"![time to error](plots/{name}.png)\n")
        if cy_notes:
            md.append("Cycles approximations on this scene: " + "; ".join(cy_notes) + ".\n")
        md.append(f"Each method near the path tracer's {t_eq:.1f} s (top), false-colour relative error (bottom):\n")
        md.append(f"![images](strips/{name}.png)\n\n![errors](strips/{name}-error.png)\n")
        md.append("| method | budget | seconds | spread | relMSE |\n|---|---|---|---|---|")
        for mname, label, t, spread, e, _ in table:
            md.append(f"| {mname} | {label} | {t:.2f} | {spread:.2f} | {e:.3e} |")
        # headline: best manylights method vs each anchor at the anchor's times
        ours = {k: v for k, v in curves.items() if not k.startswith(("mitsuba", "cycles"))}
        for variant in ("mitsuba llvm_ad_rgb", "mitsuba scalar_rgb", "cycles lighttree", "cycles no-lighttree"):
            if variant not in curves:
                continue
            for tm, em in curves[variant]:
                best = None
                for k, pts in ours.items():
                    e = interp_log(pts, tm)
                    if e is not None and (best is None or e < best[1]):
                        best = (k, e)
                if best:
                    headline.append(f"| {name} | equal-time relMSE, {variant} ÷ best of ours ({best[0]}) at "
                                    f"{tm:.1f} s | {em / best[1]:.2f}× |")
            # and at our own measured times, the anchor interpolated (our rungs rarely fall
            # on its): the best ratio any of our points reaches
            best = None
            for k, pts in ours.items():
                for t, e in pts:
                    ea = interp_log(curves[variant], t)
                    if ea is not None and (best is None or ea / e > best[2]):
                        best = (k, t, ea / e)
            if best:
                headline.append(f"| {name} | equal-time relMSE, {variant} (interpolated) ÷ ours, best point: "
                                f"{best[0]} at {best[1]:.1f} s | {best[2]:.2f}× |")
    # scaling: time and clusters per gather point against the number of virtual lights
    if wanted is None or "scaling" in wanted:
        scaling_section(quick, out, md, headline)
    md.insert(3, "\n## Headline ratios\n\n| scene | ratio | value |\n|---|---|---|\n" + "\n".join(headline) + "\n")
    md.insert(4, "\nNot compared: " + ("; ".join(skipped) if skipped else "—") + ".\n")
    path = os.path.join(out, "REPORT.md")
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(md) + "\n")
    os.replace(path + ".tmp", path)
    log(f"wrote {path}")


def scaling_section(quick, out, md, headline):
    log("scaling ...")
    # the tree solvers to a million lights in both suites; the matrix methods' rows cost
    # O(lights) each, so the quick suite stops them at 100k
    full_counts = [1000, 10000, 100000, 1000000]
    scaling = {}
    for solver in ("lightcuts", "slc", "mrcs", "lightslice"):
        counts = full_counts if (not quick or solver in ("lightcuts", "slc")) else full_counts[:3]
        for n in counts:
            exr = os.path.join(out, "renders", f"scaling-{solver}-{n}.exr")
            p = run([BIN, "render", "scenes/cbox/cbox.xml", "-o", exr, "--res", "128x128", "--spp", "1",
                     "--integrator", solver, "--vpls", str(n)], cwd=ROOT)
            t = float(TIME_RE.search(p.stderr).group(1))
            m = re.search(r"mean cut ([0-9.]+)", p.stderr) or re.search(r"([0-9.]+) clusters", p.stderr)
            scaling.setdefault(solver, []).append((n, t, float(m.group(1)) if m else float("nan")))
    plot_scaling(scaling, os.path.join(out, "plots", "scaling.png"))
    md.append("\n## Scaling with the number of virtual lights\n\ncbox, 128×128, 1 gather point per pixel; "
              "lightcuts and stochastic lightcuts at 2% and max cut 1000, MRCS and LightSlice at 300 rows + 900 "
              "columns (per gather point: the cut size, or the columns).\n\n![scaling](plots/scaling.png)\n")
    md.append("| solver | lights | seconds | per gather point |\n|---|---|---|---|")
    for solver, pts in scaling.items():
        for n, t, c in pts:
            md.append(f"| {solver} | {n} | {t:.2f} | {c:.0f} |")
        if len(pts) >= 3:
            t10 = [p[1] for p in pts if p[0] == 10000][0]
            headline.append(f"| cbox | {solver}: time at {pts[-1][0] // 1000}k lights ÷ time at 10k | "
                            f"{pts[-1][1] / t10:.2f}× |")


if __name__ == "__main__":
    main()
