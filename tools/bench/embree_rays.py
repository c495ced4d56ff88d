"""Occlusion and closest-hit throughput of Embree 4 (PyPI `embreex`) on the triangles and
rays `manylights bench bvh` wrote, single-threaded (embreex's loop runs one ray at a time).

usage: embree_rays.py FILE.bin

Reads the file, builds the scene and prints one JSON line with the build time. Then, for
each line `round` on standard input, times one pass of occlusion and one of closest-hit
queries over all rays and prints a JSON line with their seconds and hit counts, so that
the caller can alternate its own passes with these. Ends at the end of its input."""
import json, sys, time
import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

with open(sys.argv[1], "rb") as f:
    nv, nt, nr = np.frombuffer(f.read(24), dtype=np.uint64)
    verts = np.frombuffer(f.read(int(nv) * 12), dtype=np.float32).reshape(-1, 3)
    tris = np.frombuffer(f.read(int(nt) * 12), dtype=np.uint32).reshape(-1, 3)
    orig = np.frombuffer(f.read(int(nr) * 12), dtype=np.float32).reshape(-1, 3).copy()
    dirs = np.frombuffer(f.read(int(nr) * 12), dtype=np.float32).reshape(-1, 3).copy()
    tmax = np.frombuffer(f.read(int(nr) * 4), dtype=np.float32).copy()

scene = rtcs.EmbreeScene()
TriangleMesh(scene, verts.astype(np.float32), tris.astype(np.int32))
# the first query commits (builds) the scene
t = time.perf_counter()
scene.run(orig[:1], dirs[:1], dists=tmax[:1], query="OCCLUDED")
print(json.dumps({"build_s": time.perf_counter() - t}), flush=True)

for line in sys.stdin:
    if line.strip() != "round":
        continue
    t = time.perf_counter()
    occ = scene.run(orig, dirs, dists=tmax, query="OCCLUDED")
    occluded_s = time.perf_counter() - t
    t = time.perf_counter()
    hit = scene.run(orig, dirs, query="INTERSECT")
    closest_s = time.perf_counter() - t
    occ = np.asarray(occ)
    print(json.dumps({
        "occluded_s": occluded_s,
        "closest_s": closest_s,
        "occluded_count": int(np.sum(occ) if occ.dtype == bool else np.sum(occ != -1)),
        "hit_count": int(np.sum(np.asarray(hit) >= 0)),
    }), flush=True)
