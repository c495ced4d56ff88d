"""Renders scenes/daylight/courtyard.xml with Mitsuba 3 under its sun alone and its sky alone:
scenes/daylight/ref/courtyard-{sun,sky}.exr (+ .json: spp, seconds, half-against-half relMSE),
the references the daylight tests compare our renders with.

    python tools/sunsky/mitsuba_renders.py [SPP]      (a Python with mitsuba==3.9.1)
"""
import json
import os
import sys
import time

import numpy as np
import mitsuba as mi

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENE = os.path.join(ROOT, "scenes", "daylight", "courtyard.xml")
OUT = os.path.join(ROOT, "scenes", "daylight", "ref")

# (scalar: the llvm variant needs exactly libllvm19, see PLATFORM-NOTES; these images are small)
mi.set_variant(os.environ.get("MI_VARIANT", "scalar_rgb"))


def rel_mse(a, b):
    return float(np.mean((a - b) ** 2 / (b ** 2 + 0.01)))


def main():
    spp = int(sys.argv[1]) if len(sys.argv) > 1 else 4096
    os.makedirs(OUT, exist_ok=True)
    for name, sun, sky in [("sun", 1, 0), ("sky", 0, 1)]:
        scene = mi.load_file(SCENE, sun=str(sun), sky=str(sky))
        t0 = time.perf_counter()
        halves = [np.array(mi.render(scene, spp=spp // 2, seed=s), dtype=np.float64)[..., :3]
                  for s in (1, 2)]
        secs = time.perf_counter() - t0
        img = 0.5 * (halves[0] + halves[1])
        path = os.path.join(OUT, f"courtyard-{name}.exr")
        mi.Bitmap(img.astype(np.float32)).write(path)
        info = {"scene": "scenes/daylight/courtyard.xml", "variant": mi.variant(),
                "defines": {"sun": sun, "sky": sky}, "spp": spp, "seconds": round(secs, 2),
                "half_vs_half_relmse": rel_mse(halves[0], halves[1]),
                "mean_rgb": [float(x) for x in img.reshape(-1, 3).mean(0)],
                "mitsuba": mi.__version__}
        with open(path[:-4] + ".json", "w") as f:
            json.dump(info, f, indent=1)
        print(name, info)


if __name__ == "__main__":
    main()
