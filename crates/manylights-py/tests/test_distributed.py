"""One image on Ray: the same image as one process, a worker killed mid-pass, bad input.

Starts a local Ray cluster of two single-CPU nodes on this machine (127.0.0.1); skipped
when Ray is not installed (tools/test.sh installs it)."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

import manylights as ml  # noqa: E402
import manylights.distributed as mld  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
CBOX = str(ROOT / "scenes" / "cbox" / "cbox.xml")


@pytest.fixture(scope="module")
def cluster():
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    c.add_node(num_cpus=1)
    c.wait_for_nodes()
    yield c.address
    c.shutdown()


@pytest.mark.parametrize(
    "kw",
    [
        dict(integrator="path", spp=3, passes=4),
        dict(integrator="mdlc", vpls=2000, spp=1, passes=3, compensate=True),
        dict(quality="good"),
    ],
)
def test_same_image_as_one_process(cluster, kw):
    kw = dict(kw, resolution=(40, 32), seed=9)
    img = mld.render(CBOX, address=cluster, **kw)
    one = ml.render(ml.load(CBOX), **kw)
    assert np.array_equal(img.rgb, one.rgb), "the distributed image differs"
    assert img.aovs.keys() == one.aovs.keys()
    for k in one.aovs:
        assert np.array_equal(img.aovs[k], one.aovs[k]), k
    assert img.stats["workers"] == 2
    assert img.stats["passes"] == one.stats["passes"]
    assert set(img.stats["distributed"]) >= {"start", "render", "merge", "total"}


def _render_pass_pids():
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                cmd = Path(f"/proc/{d}/cmdline").read_bytes()
            except OSError:
                continue
            if b"ray::_Worker.render_pass" in cmd:
                pids.append(int(d))
    return pids


def test_a_worker_killed_mid_pass_is_replaced(cluster):
    kw = dict(integrator="path", spp=48, passes=4, resolution=(96, 96), seed=2)
    out = {}
    t = threading.Thread(target=lambda: out.update(img=mld.render(CBOX, address=cluster, **kw)))
    t.start()
    killed = None
    deadline = time.time() + 60
    while killed is None and time.time() < deadline and t.is_alive():
        pids = _render_pass_pids()
        if pids:
            killed = pids[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    t.join(timeout=180)
    assert killed is not None, "no worker was seen rendering"
    assert not t.is_alive(), "the render did not finish after a worker died"
    one = ml.render(ml.load(CBOX), **kw)
    assert np.array_equal(out["img"].rgb, one.rgb)


def test_bad_input(cluster, monkeypatch):
    with pytest.raises(ValueError, match="workers"):
        mld.render(CBOX, workers=0)
    with pytest.raises(TypeError, match="spps"):
        mld.render(CBOX, address=cluster, spps=4)
    with pytest.raises(ml.SettingsError, match="time"):
        mld.render(CBOX, address=cluster, time=5)
    with pytest.raises(FileNotFoundError):
        mld.render("/no/such/scene.xml", address=cluster)
    t0 = time.time()
    with pytest.raises(ConnectionError, match="127.0.0.1:9"):
        mld.render(CBOX, address="127.0.0.1:9", connect_timeout=2)
    assert time.time() - t0 < 10
    # the driver loads the scene, the workers cannot: the loader's message, not a traceback
    real = ml.load(CBOX)
    monkeypatch.setattr(mld, "load", lambda path, **kw: real)
    with pytest.raises(ml.SceneError, match="does not exist") as e:
        mld.render("/only/on/the/driver.xml", address=cluster, integrator="path", spp=1)
    assert "Traceback" not in str(e.value)


def test_cli_ray_flag_gives_the_cli_image(tmp_path):
    cli = os.environ.get("MANYLIGHTS_CLI") or str(ROOT / "target" / "release" / "manylights")
    if not Path(cli).is_file():
        pytest.skip("the CLI is not built")
    args = [CBOX, "--integrator", "mdlc", "--vpls", "1500", "--spp", "1", "--passes", "3",
            "--res", "32x24", "--seed", "4", "-q"]  # fmt: skip
    env = dict(os.environ, MANYLIGHTS_PYTHON=sys.executable)
    ray_exr, one_exr = tmp_path / "ray.exr", tmp_path / "one.exr"
    subprocess.run([cli, "render", *args, "--ray", "local:2", "-o", str(ray_exr)], check=True, env=env)
    subprocess.run([cli, "render", *args, "-o", str(one_exr)], check=True)
    assert np.array_equal(ml.read_image(ray_exr).rgb, ml.read_image(one_exr).rgb)
    assert (tmp_path / "ray.png").is_file()


def test_shipped_scene_folder(cluster, tmp_path, monkeypatch):
    # a scene the workers find only in what the driver ships: its folder is moved away
    # after the driver has packed it, and the image is still the one of one process
    import shutil

    folder = tmp_path / "scene"
    shutil.copytree(ROOT / "scenes" / "mcguire-cornell", folder)
    scene = folder / "CornellBox-Original.obj"
    kw = dict(integrator="path", spp=2, passes=2, resolution=(24, 24), seed=1)
    one = ml.render(ml.load(scene), **kw)
    real_pack = mld._pack

    def pack_then_hide(path):
        data = real_pack(path)
        shutil.move(str(folder), str(tmp_path / "hidden"))
        return data

    monkeypatch.setattr(mld, "_pack", pack_then_hide)
    img = mld.render(str(scene), address=cluster, ship=True, **kw)
    assert not folder.exists()
    assert np.array_equal(img.rgb, one.rgb)


def test_unpack_refuses_members_outside_the_folder():
    import io
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("../escape.txt", "x")
    with pytest.raises(ValueError, match="outside"):
        mld._unpack(buf.getvalue(), "scene.xml")


def _multipart(path):
    boundary = "----manylights-pytest-boundary"
    data = Path(path).read_bytes()
    body = (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="{Path(path).name}"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode() + data + f"\r\n--{boundary}--\r\n".encode()
    return body, f"multipart/form-data; boundary={boundary}"


def test_service_dispatches_jobs_to_ray(tmp_path):
    # manylights serve --ray local:2: a job rendered by Ray workers gives the CLI's image,
    # and a job whose scene cannot render there fails with the loader's words
    import json
    import urllib.request

    cli = os.environ.get("MANYLIGHTS_CLI") or str(ROOT / "target" / "release" / "manylights")
    if not Path(cli).is_file():
        pytest.skip("the CLI is not built")
    env = dict(os.environ, MANYLIGHTS_PYTHON=sys.executable)
    server = subprocess.Popen(
        [cli, "serve", "--open", "--listen", "127.0.0.1:0", "--data", str(tmp_path / "data"), "--ray", "local:2"],
        stdout=subprocess.PIPE, env=env, text=True,
    )  # fmt: skip
    try:
        line = server.stdout.readline()
        assert "rendering on Ray at local:2" in line, line
        url = "http://" + line.split("http://")[1].split()[0]

        def call(method, path, body=None, ctype="application/json"):
            req = urllib.request.Request(url + path, data=body, method=method, headers={"Content-Type": ctype})
            with urllib.request.urlopen(req, timeout=60) as r:
                return r.read()

        body, ctype = _multipart(CBOX)
        scene = json.loads(call("POST", "/api/scenes", body, ctype))["id"]
        req = dict(scene=scene, quality="good", seed=4, resolution="32x24")  # two passes
        job = json.loads(call("POST", "/api/jobs", json.dumps(req).encode()))["id"]
        t0 = time.time()
        while True:
            j = json.loads(call("GET", f"/api/jobs/{job}"))
            if j["state"] in ("done", "failed", "cancelled"):
                break
            assert time.time() - t0 < 300, j
            time.sleep(0.5)
        assert j["state"] == "done", j
        assert j["result"]["workers"] == 2, j
        (tmp_path / "served.exr").write_bytes(call("GET", f"/api/jobs/{job}/image.exr"))
        one = tmp_path / "one.exr"
        args = ["--quality", "good", "--seed", "4", "--res", "32x24", "-q"]
        subprocess.run([cli, "render", CBOX, *args, "-o", str(one)], check=True)
        assert np.array_equal(ml.read_image(tmp_path / "served.exr").rgb, ml.read_image(one).rgb)
        assert call("GET", f"/api/jobs/{job}/thumb.png")[:4] == b"\x89PNG"
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_service_refuses_ray_without_the_package(tmp_path):
    cli = os.environ.get("MANYLIGHTS_CLI") or str(ROOT / "target" / "release" / "manylights")
    if not Path(cli).is_file():
        pytest.skip("the CLI is not built")
    for ray_arg, words in [("local:0", "positive N"), ("nowhere", "HOST:PORT"), ("local:2", "needs manylights and Ray")]:
        env = dict(os.environ, MANYLIGHTS_PYTHON=sys.executable if ray_arg != "local:2" else "/bin/false")
        r = subprocess.run([cli, "serve", "--open", "--listen", "127.0.0.1:0", "--data", str(tmp_path / "d"), "--ray", ray_arg],
                           capture_output=True, text=True, env=env, timeout=60)  # fmt: skip
        assert r.returncode != 0 and words in r.stderr, (ray_arg, r.stderr)


def test_the_automatic_pipelines_choice_is_made_once_for_the_workers():
    # on the glossy box auto's pilot chooses the path tracer: the driver pins that choice,
    # so that no worker runs a pilot of its own (it measures time, and could choose apart)
    from manylights import _native, _render_options

    glossy = ml.load(str(ROOT / "scenes" / "cbox" / "cbox-glossy.xml"))
    opts = _render_options(dict(mld._RENDER_KEYWORDS, quality="preview", resolution=(48, 48)))
    pinned = _native.pinned_options(glossy, opts)
    assert pinned["integrator"] == "path" and pinned["spp"] > 4 and "quality" not in pinned
    assert pinned["sampler"] == "sobol"
    box = _native.pinned_options(ml.load(CBOX), opts)
    assert box["spp"] == 4 and box.get("integrator") in (None, "auto")
