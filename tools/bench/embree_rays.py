"""Occlusion and closest-hit throughput of Embree 4 (PyPI `embreex`) on the triangles and
rays `manylights bench bvh` wrote, single-threaded (embreex's loop runs one ray at a time).

usage: embree_rays.py FILE.bin      prints one JSON line with rays/s and the hit count."""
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

t0 = time.perf_counter()
scene = rtcs.EmbreeScene()
TriangleMesh(scene, verts.astype(np.float32), tris.astype(np.int32))
out = {}
# the first query commits (builds) the scene
t = time.perf_counter()
scene.run(orig[:1], dirs[:1], dists=tmax[:1], query="OCCLUDED")
out["build_s"] = time.perf_counter() - t
best_o, best_i = [], []
for _ in range(3):
    t = time.perf_counter()
    occ = scene.run(orig, dirs, dists=tmax, query="OCCLUDED")
    best_o.append(time.perf_counter() - t)
    t = time.perf_counter()
    hit = scene.run(orig, dirs, query="INTERSECT")
    best_i.append(time.perf_counter() - t)
out["occluded_rays_per_s"] = nr / float(np.median(best_o))
out["closest_rays_per_s"] = nr / float(np.median(best_i))
out["occluded_count"] = int(np.sum(np.asarray(occ) != -1) if np.asarray(occ).dtype != bool else np.sum(occ))
out["hit_count"] = int(np.sum(np.asarray(hit) >= 0))
print(json.dumps(out))
