"""Times Mitsuba 3 on a scene, for `manylights bench` (same machine, same run).

usage: mitsuba_time.py SCENE VARIANT SPP REPEATS OUT.exr [max_depth]
Prints one JSON line: {"variant", "spp", "times": [...], "warmup": s}. The first render of a
JIT variant compiles its kernels; it is reported as "warmup" and not counted."""
import json, sys, time
import mitsuba as mi

scene_path, variant, spp, repeats, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
mi.set_variant(variant)
import drjit as dr
params = {"spp": spp}
if len(sys.argv) > 6:
    params["max_depth"] = int(sys.argv[6])
scene = mi.load_file(scene_path, **{k: v for k, v in params.items() if k != "spp"}) if False else mi.load_file(scene_path)
integrator = scene.integrator()

def once(seed):
    t = time.perf_counter()
    img = mi.render(scene, spp=spp, seed=seed)
    dr.eval(img)
    dr.sync_thread()
    return time.perf_counter() - t, img

warm = None
if variant.startswith("llvm") or variant.startswith("cuda"):
    warm, _ = once(1000)
times = []
img = None
for k in range(repeats):
    t, img = once(k)
    times.append(t)
mi.util.write_bitmap(out, img)
print(json.dumps({"variant": variant, "spp": spp, "times": times, "warmup": warm}))
