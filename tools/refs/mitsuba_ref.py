"""Renders a reference image with Mitsuba 3 in passes, and merges it with an earlier one.

usage: mitsuba_ref.py SCENE OUT.exr PASSES SPP FIRST_SEED [EARLIER.exr EARLIER_SPP]

Each pass renders SPP samples per pixel with its own seed (FIRST_SEED, FIRST_SEED + 1, ...);
the passes are averaged. With an earlier reference of independent seeds, the two are merged
weighted by their samples. Writes OUT.exr and OUT.json: how it was made, the relMSE of one
half of the new passes against the other, and from it the merged image's expected relMSE
against the truth (half against half is 4× the variance of the new passes' mean; samples of
equal variance then give that × new spp / total spp / 4)."""
import json, sys, time
import numpy as np
import mitsuba as mi

scene_path, out, passes, spp, first = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
mi.set_variant("llvm_ad_rgb")
import drjit as dr

scene = mi.load_file(scene_path)
halves = [None, None]
t0, cpu0 = time.perf_counter(), time.process_time()
for k in range(passes):
    img = mi.render(scene, spp=spp, seed=first + k)
    dr.eval(img)
    a = np.array(img, dtype=np.float64)[..., :3]
    h = k % 2
    halves[h] = a if halves[h] is None else halves[h] + a
    print(f"pass {k + 1}/{passes} {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
n = [(passes + 1) // 2, passes // 2]
mean = (halves[0] + halves[1]) / passes
rel = lambda x, r: float(np.mean((x - r) ** 2 / (r ** 2 + 1e-2)))
noise = rel(halves[0] / n[0], halves[1] / max(n[1], 1)) if passes > 1 else None
total = passes * spp
merged = mean
note = {}
if len(sys.argv) > 7:
    earlier = np.array(mi.Bitmap(sys.argv[6]), dtype=np.float64)[..., :3]
    espp = int(sys.argv[7])
    merged = (mean * total + earlier * espp) / (total + espp)
    note = {"merged_with": sys.argv[6], "merged_spp": espp,
            "relMSE_new_vs_earlier": rel(earlier, mean)}
    total += espp
assert np.isfinite(merged).all()
mi.Bitmap(merged.astype(np.float32), mi.Bitmap.PixelFormat.RGB).write(out)
meta = {
    "scene": scene_path, "integrator": "path (scene max_depth, rr_depth 5)",
    "variant": "llvm_ad_rgb", "sampler": "independent",
    "spp": total, "new_passes": passes, "spp_per_pass": spp,
    "seeds": f"{first}..{first + passes - 1}",
    "wall_s_total": time.perf_counter() - t0, "cpu_s_total": time.process_time() - cpu0,
    "relMSE_half_vs_half_new_passes": noise,
    "relMSE_vs_truth_estimate": None if noise is None else noise * passes * spp / (4 * total),
    "mean_rgb": [float(c) for c in merged.reshape(-1, 3).mean(0)],
    "nan_count": int(np.isnan(merged).sum()),
    **note,
}
with open(out.rsplit(".", 1)[0] + ".json", "w") as f:
    json.dump(meta, f, indent=1)
print(json.dumps(meta))
