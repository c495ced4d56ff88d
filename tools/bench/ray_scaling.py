"""Parallel efficiency of manylights.distributed from one to two single-CPU Ray nodes.

usage: python tools/bench/ray_scaling.py [ROUNDS]

Starts a local Ray cluster of two nodes with one CPU each (ray.cluster_utils, 127.0.0.1)
and, per round, alternating the order: the render in this process on one thread
(ml.render, threads=1: the baseline), then distributed on one worker and on two (one
thread each). Prints each round and the medians: efficiency = T(1 worker) / (2 T(2
workers)), the fixed cost per job (cluster connection and worker start, scene load on
the workers, merge) and the per-pass costs an extrapolation to more cores needs.
"""

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
from ray.cluster_utils import Cluster  # noqa: E402

import manylights as ml  # noqa: E402
import manylights.distributed as mld  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CASES = [
    ("cbox path, 8 passes x 52 spp", "scenes/cbox/cbox.xml",
     dict(integrator="path", spp=52, passes=8)),
    ("cbox mdlc+comp, 8 passes x 100k lights x 16", "scenes/cbox/cbox.xml",
     dict(integrator="mdlc", vpls=100_000, spp=16, passes=8, compensate=True, error=0.3)),
]  # fmt: skip


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    m = statistics.median
    try:
        for name, path, kw in CASES:
            scene_path = str(ROOT / path)
            scene = ml.load(scene_path)
            t_one, t_d1, t_d2, fixed, merge, passes, lights = [], [], [], [], [], [], []
            for r in range(rounds):
                def local():
                    t = time.perf_counter()
                    ml.render(scene, threads=1, **kw)
                    t_one.append(time.perf_counter() - t)

                def dist(n, out):
                    img = mld.render(scene_path, address=cluster.address, workers=n, **kw)
                    d = img.stats["distributed"]
                    out.append(d["total"])
                    if n == 1:
                        # what the job costs beyond its passes, rendered one after another
                        fixed.append(d["total"] - sum(img.stats["pass_seconds"]))
                    merge.append(d["merge"])
                    passes.append(m(img.stats["pass_seconds"]))
                    if "vpl_seconds" in img.stats:
                        lights.append(
                            (img.stats["vpl_seconds"] + img.stats["tree_seconds"])
                            / len(img.stats["pass_seconds"])
                        )

                steps = [local, lambda: dist(1, t_d1), lambda: dist(2, t_d2)]
                for s in steps if r % 2 == 0 else steps[::-1]:
                    s()
                print(
                    f"  {name} round {r}: one process {t_one[-1]:.2f} s, 1 worker "
                    f"{t_d1[-1]:.2f} s, 2 workers {t_d2[-1]:.2f} s",
                    flush=True,
                )
            eff = m([a / (2 * b) for a, b in zip(t_d1, t_d2)])
            print(
                f"{name}: one process {m(t_one):.2f} s; 1 worker {m(t_d1):.2f} s; 2 workers "
                f"{m(t_d2):.2f} s; efficiency {eff:.3f}; over one process (1 worker) "
                f"{m(t_d1) / m(t_one):.3f}; fixed per job (connect, start a worker, load, merge) "
                f"{m(fixed):.2f} s; merge {1000 * m(merge):.1f} ms; median pass "
                f"{m(passes):.2f} s"
                + (f"; lights + tree per pass {m(lights):.2f} s" if lights else ""),
                flush=True,
            )
    finally:
        cluster.shutdown()


if __name__ == "__main__":
    main()
