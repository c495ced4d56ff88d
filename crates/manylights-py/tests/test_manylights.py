"""The Python package against the library and the command line.

Run by scripts/test (which builds the wheel into a fresh venv); MANYLIGHTS_CLI names the
command-line binary the images are compared with (default: target/release/manylights).
"""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import manylights as ml

ROOT = Path(__file__).resolve().parents[3]
CBOX = ROOT / "scenes" / "cbox" / "cbox.xml"
GLOSSY = ROOT / "scenes" / "cbox" / "cbox-glossy.xml"
INTERIOR = ROOT / "scenes" / "interior" / "interior.xml"
SUZANNE = ROOT / "scenes" / "gltf" / "Suzanne" / "glTF" / "Suzanne.gltf"
OBJ = ROOT / "scenes" / "mcguire-cornell" / "CornellBox-Original.obj"
PBRT = ROOT / "scenes" / "bitterli-cornell" / "scene-v4.pbrt"


def cli_binary():
    named = os.environ.get("MANYLIGHTS_CLI")
    if named:
        assert Path(named).is_file(), f"MANYLIGHTS_CLI={named} does not exist"
        return named
    default = ROOT / "target" / "release" / "manylights"
    if not default.is_file():
        pytest.skip("the CLI is not built (cargo build --release --bin manylights)")
    return str(default)


@pytest.fixture(scope="module")
def cbox():
    return ml.load(CBOX)


# --- loading -------------------------------------------------------------------------


def test_load_and_info(cbox):
    info = cbox.info()
    assert info["triangles"] == 36
    assert info["emitters"] == {"area": 2}
    assert info["materials"] == {"diffuse": 3}
    assert info["resolution"] == (256, 256) == cbox.resolution
    assert info["warnings"] == [] == cbox.warnings
    assert Path(info["source"]) == CBOX
    cam = cbox.camera
    assert cam["resolution"] == (256, 256)
    assert abs(cam["fov_x"] - 39.3077) < 1e-3
    assert np.allclose(cam["position"], (0, 0, 3.9))
    assert "cbox.xml" in repr(cbox)


@pytest.mark.parametrize("path", [GLOSSY, INTERIOR, SUZANNE, OBJ, PBRT])
def test_every_format_loads(path):
    s = ml.load(path)
    assert s.info()["triangles"] > 0


def test_scene_parameters():
    # cbox.xml takes $spp; a parameter changes what the scene file says
    assert ml.load(CBOX, spp=7).spp == 7
    assert ml.load(CBOX, params={"spp": 9}).spp == 9


def test_daylight_override():
    s = ml.load(OBJ, sun="30,120")
    assert "sun" in s.info()["emitters"]


# --- rendering: the same images as the command line ----------------------------------


@pytest.mark.parametrize(
    "flags,kwargs",
    [
        (["--integrator", "path", "--spp", "4"], dict(integrator="path", spp=4)),
        (
            ["--integrator", "mdlc", "--vpls", "3000", "--spp", "2", "--compensate"],
            dict(integrator="mdlc", vpls=3000, spp=2, compensate=True),
        ),
        (["--quality", "preview"], dict(quality="preview")),
    ],
)
def test_matches_cli_bit_for_bit(tmp_path, cbox, flags, kwargs):
    exr = tmp_path / "cli.exr"
    cmd = [cli_binary(), "render", str(CBOX), "--res", "48x40", "--seed", "11", "-q"]
    subprocess.run(cmd + flags + ["-o", str(exr)], check=True)
    img = ml.render(cbox, resolution=(48, 40), seed=11, **kwargs)
    cli = ml.read_image(exr)
    assert img.rgb.shape == cli.rgb.shape == (40, 48, 3)
    assert img.rgb.dtype == np.float32
    assert np.array_equal(img.rgb, cli.rgb), "the package's image differs from the CLI's"


def test_same_seed_same_image_other_seed_other(cbox):
    a = ml.render(cbox, integrator="path", spp=2, resolution=(32, 32), seed=3)
    b = ml.render(cbox, integrator="path", spp=2, resolution=(32, 32), seed=3, threads=1)
    c = ml.render(cbox, integrator="path", spp=2, resolution=(32, 32), seed=4)
    assert np.array_equal(a.rgb, b.rgb)
    assert not np.array_equal(a.rgb, c.rgb)


def test_every_integrator_is_reachable(cbox):
    extra = {
        "mrcs": dict(rows=24, columns=48),
        "lightslice": dict(rows=24, columns=48),
        "visclust": dict(rows=24, columns=48),
        "kmeans-vis": dict(rows=24, columns=48),
    }
    many = set(ml.INTEGRATORS) - {"auto", "path", "direct", "scene"}
    assert {"lightcuts", "mdlc", "mrcs"} <= many
    reference = ml.render(cbox, integrator="path", spp=64, resolution=(16, 16))
    for name in ml.INTEGRATORS:
        kw = dict(extra.get(name, {}))
        if name in many:
            kw.update(vpls=800, spp=1)
        elif name in ("path", "direct"):
            kw.update(spp=4)
        elif name == "auto":
            kw.update(quality="preview")
        img = ml.render(cbox, integrator=name, resolution=(16, 16), **kw)
        assert img.rgb.shape == (16, 16, 3), name
        assert np.isfinite(img.rgb).all(), name
        ratio = img.rgb.mean() / reference.rgb.mean()
        # direct light only is darker; every method of the whole transport is near
        lo = 0.3 if name == "direct" else 0.8
        assert lo < ratio < 1.2, f"{name}: image mean {ratio:.3f} of the path tracer's"
        assert img.stats["method"].startswith(name if name != "scene" else "path"), name


def test_aovs_metadata_stats(cbox):
    img = ml.render(cbox, integrator="mdlc", vpls=2000, spp=1, passes=2, resolution=(24, 16))
    assert set(img.aovs) >= {"error.Y", "cut.Y"}
    for plane in img.aovs.values():
        assert plane.shape == (16, 24) and plane.dtype == np.float32
    assert img.aovs["cut.Y"].max() > 0
    assert img.stats["passes"] == 2 and img.stats["predicted_rel_mse"] is not None
    assert img.stats["vpls_per_pass"][0] > 0
    assert img.metadata, "the EXR metadata travels with the image"
    assert not img.cancelled
    assert "mdlc" in repr(img)


def test_progress_callback(cbox):
    seen = []
    ml.render(cbox, integrator="path", spp=8, resolution=(64, 64), progress=seen.append)
    assert seen, "no progress arrived"
    fractions = [p.fraction for p in seen]
    assert fractions == sorted(fractions)
    assert fractions[-1] == 1.0
    assert all(isinstance(p, ml.RenderProgress) for p in seen)
    assert seen[-1].done == seen[-1].total and seen[-1].elapsed >= 0


def test_progress_callback_exception_stops_the_render(cbox):
    def boom(p):
        raise ValueError("stop here")

    t0 = time.time()
    with pytest.raises(ValueError, match="stop here"):
        ml.render(cbox, integrator="path", spp=20000, resolution=(64, 64), progress=boom)
    assert time.time() - t0 < 20


def test_cancel_event_returns_what_it_has(cbox):
    ev = threading.Event()
    t0 = time.time()
    img = ml.render(
        cbox,
        integrator="path",
        spp=20000,
        resolution=(64, 64),
        cancel=ev,
        progress=lambda p: ev.set(),
    )
    assert time.time() - t0 < 20, "the render did not stop"
    assert img.cancelled and img.stats["cancelled"]
    assert np.isfinite(img.rgb).all()


def test_ctrl_c_raises_keyboard_interrupt():
    code = (
        "import manylights as ml, sys\n"
        f"s = ml.load({str(CBOX)!r})\n"
        "print('ready', flush=True)\n"
        "try:\n"
        "    ml.render(s, integrator='path', spp=100000, resolution=(128, 128))\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True); sys.exit(3)\n"
        "print('finished', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 3, out
    assert "interrupted" in out
    assert time.time() - t0 < 10


def test_the_interpreter_is_released_while_rendering(cbox):
    done = threading.Event()
    count = 0

    def work():
        ml.render(cbox, integrator="path", spp=256, resolution=(96, 96), threads=1)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        count += 1
        time.sleep(0.001)
    t.join()
    assert count > 50, "the main thread was blocked while rendering"


def test_scene_path_renders_directly():
    img = ml.render(CBOX, integrator="path", spp=1, resolution=(8, 8))
    assert img.rgb.shape == (8, 8, 3)


# --- images --------------------------------------------------------------------------


def test_save_read_compare(tmp_path, cbox):
    img = ml.render(cbox, integrator="lightcuts", vpls=1000, spp=1, resolution=(20, 10))
    exr, png = tmp_path / "x.exr", tmp_path / "x.png"
    img.save(exr)
    img.save(png, exposure=1.0)
    back = ml.read_image(exr)
    assert np.array_equal(back.rgb, img.rgb)
    assert ml.compare(img, back) == {
        "rel_mse": 0.0,
        "rmse": 0.0,
        "mae": 0.0,
        "mean_ratio": [1.0, 1.0, 1.0],
    }
    assert ml.compare(img, str(exr))["rel_mse"] == 0.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert img._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"
    half = ml.Image(img.rgb * 0.5)
    c = ml.compare(half, img)
    assert np.allclose(c["mean_ratio"], 0.5, atol=1e-6) and c["rel_mse"] > 0
    # the EXR keeps the planes: the CLI's compare reads the same file
    assert ml.read_image(exr).width == 20


def test_numpy_arrays_and_wrong_shapes():
    a = np.ones((4, 5, 3), np.float64)
    assert ml.compare(a, a)["rel_mse"] == 0.0
    with pytest.raises(ml.ImageError, match="differ in size"):
        ml.compare(np.ones((4, 5, 3)), np.ones((5, 4, 3)))
    with pytest.raises(ml.ImageError, match="shape"):
        ml.compare(np.ones((4, 5, 4)), np.ones((4, 5, 3)))
    with pytest.raises(ml.ImageError, match="shape"):
        ml.Image(np.ones((4, 5)))
    with pytest.raises(TypeError, match="reference"):
        ml.compare(a, 3)


# --- bad input -----------------------------------------------------------------------


def test_missing_scene_file():
    with pytest.raises(FileNotFoundError, match="nope.xml"):
        ml.load("/definitely/not/here/nope.xml")


def test_malformed_scene_names_file_and_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<scene version='3.0.0'>\n<shape type='obj'>\n")
    with pytest.raises(ml.SceneError, match=r"bad\.xml:\d+"):
        ml.load(bad)
    missing_mesh = tmp_path / "mesh.xml"
    missing_mesh.write_text(
        "<scene version='3.0.0'><shape type='obj'>"
        "<string name='filename' value='absent.obj'/></shape></scene>"
    )
    with pytest.raises(ml.SceneError, match="absent.obj"):
        ml.load(missing_mesh)


def test_unknown_and_mistyped_keywords(cbox):
    with pytest.raises(TypeError, match="spps"):
        ml.render(cbox, spps=4)
    with pytest.raises(TypeError, match="spp"):
        ml.render(cbox, spp="4")
    with pytest.raises(TypeError, match="compensate"):
        ml.render(cbox, compensate="yes")
    with pytest.raises(TypeError, match="resolution"):
        ml.render(cbox, resolution=(10.5, 3))
    with pytest.raises(TypeError, match="progress"):
        ml.render(cbox, progress=5)
    with pytest.raises(TypeError, match="cancel"):
        ml.render(cbox, cancel=5)
    with pytest.raises(TypeError, match="wall"):
        ml.load(CBOX, wall=object())


def test_settings_errors_name_the_keyword(cbox):
    with pytest.raises(ml.SettingsError, match="integrator 'nope'"):
        ml.render(cbox, integrator="nope")
    with pytest.raises(ml.SettingsError, match="max_cut"):
        ml.render(cbox, integrator="path", max_cut=10)
    with pytest.raises(ml.SettingsError, match="quality"):
        ml.render(cbox, quality="superb")
    with pytest.raises(ml.SettingsError):
        ml.render(cbox, resolution=(0, 10))
    with pytest.raises(ml.SettingsError):
        ml.render(cbox, resolution=(1 << 20, 1 << 20))
    with pytest.raises(ml.SettingsError, match="spp"):
        ml.render(cbox, integrator="path", spp=0)
    with pytest.raises(ml.SettingsError):
        ml.load(CBOX, sun="up high")
    assert issubclass(ml.SettingsError, ValueError)


def test_many_light_method_without_lights(tmp_path):
    dark = tmp_path / "dark.xml"
    dark.write_text(
        "<scene version='3.0.0'><sensor type='perspective'><film type='hdrfilm'>"
        "<integer name='width' value='8'/><integer name='height' value='8'/></film></sensor>"
        "<shape type='sphere'/></scene>"
    )
    s = ml.load(dark, no_default_sky=True)
    with pytest.raises(ml.RenderError, match="no emitters"):
        ml.render(s, integrator="lightcuts")
    assert ml.render(s, integrator="path", spp=1).rgb.max() == 0.0


def test_save_errors_leave_nothing(tmp_path, cbox):
    img = ml.Image(np.zeros((2, 2, 3), np.float32))
    with pytest.raises(ml.ImageError, match="exr or .png"):
        img.save(tmp_path / "x.tiff")
    with pytest.raises(ml.ImageError):
        img.save(tmp_path / "absent" / "x.exr")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ml.ImageError):
        ml.read_image(tmp_path / "none.exr")


def test_readme_example_runs(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    block = readme.split("## Rendering from Python", 1)[1].split("```python\n", 1)[1]
    code = block.split("```", 1)[0].replace('"scenes/', f'"{ROOT}/scenes/')
    # the same calls, smaller: this checks that the example runs, not its figures
    for long, short in [('quality="good"', 'quality="preview"'), ("spp=1024", "spp=16"),
                        ("time=10", "time=1")]:  # fmt: skip
        assert long in code, long
        code = code.replace(long, short)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "cbox.exr").is_file()
