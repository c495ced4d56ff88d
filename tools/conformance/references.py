"""Renders Mitsuba 3's references of the conformance suite (scenes/conformance/suite.json)
into scenes/conformance/ref/, with refs.json: each reference's samples, time and its own
noise (the relMSE it is expected to have against the converged image, from one half of its
passes against the other).

    MITSUBA_PYTHON=/path/to/python-with-mitsuba  (pip install mitsuba==3.9.1 numpy; the
    llvm variant needs libllvm19)
    $MITSUBA_PYTHON tools/conformance/references.py [NAME ...] [--spp 4096]

Mitsuba-format scenes only: a pbrt-v4 entry shares the reference of its Mitsuba twin."""
import json
import os
import re
import sys
import time

import numpy as np
import mitsuba as mi

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
mi.set_variant("llvm_ad_rgb")
import drjit as dr  # noqa: E402


def rel(x, r):
    return float(np.mean((x - r) ** 2 / (r ** 2 + 1e-2)))


def load(entry):
    path = os.path.join(ROOT, entry["scene"])
    if "resolution" not in entry:
        return mi.load_file(path)
    w, h = entry["resolution"]
    text = open(path).read()
    if 'name="resx"' in text:
        return mi.load_file(path, resx=w, resy=h)
    text = re.sub(r'(name="width"\s+value=")\d+', rf"\g<1>{w}", text)
    text = re.sub(r'(name="height"\s+value=")\d+', rf"\g<1>{h}", text)
    tmp = path + ".conformance.xml"
    with open(tmp, "w") as f:
        f.write(text)
    try:
        return mi.load_file(tmp)
    finally:
        os.remove(tmp)


def main():
    args = sys.argv[1:]
    spp = 4096
    if "--spp" in args:
        i = args.index("--spp")
        spp = int(args[i + 1])
        del args[i:i + 2]
    suite = json.load(open(os.path.join(ROOT, "scenes", "conformance", "suite.json")))
    out_dir = os.path.join(ROOT, "scenes", "conformance", "ref")
    os.makedirs(out_dir, exist_ok=True)
    meta_path = os.path.join(out_dir, "refs.json")
    meta = json.load(open(meta_path)) if os.path.exists(meta_path) else {}
    for e in suite["scenes"]:
        if e["format"] != "mitsuba3" or (args and e["name"] not in args):
            continue
        scene = load(e)
        passes, per = 8, spp // 8
        halves = [0.0, 0.0]
        t0 = time.perf_counter()
        for k in range(passes):
            img = mi.render(scene, spp=per, seed=1000 + k)
            dr.eval(img)
            halves[k % 2] = halves[k % 2] + np.array(img, dtype=np.float64)[..., :3]
        secs = time.perf_counter() - t0
        mean = (halves[0] + halves[1]) / passes
        # half against half: 4x the variance of the whole mean
        noise = rel(halves[0] / (passes / 2), halves[1] / (passes / 2)) / 4
        assert np.isfinite(mean).all(), e["name"]
        out = os.path.join(ROOT, e["reference"])
        mi.Bitmap(mean.astype(np.float32), mi.Bitmap.PixelFormat.RGB).write(out)
        meta[os.path.basename(out)] = {
            "scene": e["scene"], "spp": passes * per, "seconds": round(secs, 2),
            "noise_rel_mse": noise, "mean": [float(v) for v in mean.reshape(-1, 3).mean(0)],
            "renderer": f"Mitsuba {mi.__version__} llvm_ad_rgb, path, independent sampler",
        }
        print(f"{e['name']}: {passes * per} spp in {secs:.1f} s, noise {noise:.2e}", flush=True)
        with open(meta_path, "w") as f:
            json.dump(meta, f, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
