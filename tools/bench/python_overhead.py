"""What the Python package costs over the command line, on the bundled scenes.

usage: python tools/bench/python_overhead.py [ROUNDS] [--cli target/release/manylights]

Run with the interpreter the package is installed in (tools/test.sh leaves one in
target/py-test-venv). For each scene and setting, rounds alternate (ABBA) between:
  cli     the `manylights render` process, wall clock: start, load, render, write EXR + PNG;
  python  the same job in this process: ml.load + ml.render + Image.save (EXR and PNG);
and, inside the Python job, `ml.render`'s wall clock against the session's own render time
(the `seconds` the library measured), which is the binding's overhead alone. Prints one
line per case with the medians and ratios (python/cli > 1: the package is slower).
"""

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import manylights as ml

ROOT = Path(__file__).resolve().parents[2]
CASES = [
    ("cbox", "scenes/cbox/cbox.xml", ["--quality", "preview"], dict(quality="preview")),
    ("cbox", "scenes/cbox/cbox.xml", ["--integrator", "path", "--spp", "64"],
     dict(integrator="path", spp=64)),
    ("glossy", "scenes/cbox/cbox-glossy.xml", ["--quality", "preview"], dict(quality="preview")),
    ("interior", "scenes/interior/interior.xml", ["--quality", "preview"],
     dict(quality="preview")),
]  # fmt: skip


def main():
    args = sys.argv[1:]
    cli = str(ROOT / "target" / "release" / "manylights")
    if "--cli" in args:
        i = args.index("--cli")
        cli = args[i + 1]
        del args[i : i + 2]
    rounds = int(args[0]) if args else 5
    out = Path(tempfile.mkdtemp())
    print(f"{'case':<34} {'cli s':>7} {'python s':>8} {'py/cli':>7} | {'render s':>8} {'session s':>9} {'overhead':>8}")
    for name, path, flags, kw in CASES:
        scene_path = ROOT / path
        cli_t, py_t, call_t, own_t = [], [], [], []

        def run_cli():
            t = time.perf_counter()
            subprocess.run(
                [cli, "render", str(scene_path), "-q", "-o", str(out / "cli.exr"), *flags],
                check=True,
            )
            cli_t.append(time.perf_counter() - t)

        def run_py():
            t = time.perf_counter()
            s = ml.load(scene_path)
            t1 = time.perf_counter()
            img = ml.render(s, **kw)
            t2 = time.perf_counter()
            img.save(out / "py.exr")
            img.save(out / "py.png")
            py_t.append(time.perf_counter() - t)
            call_t.append(t2 - t1)
            own_t.append(img.stats["seconds"])

        for r in range(rounds):
            first, second = (run_cli, run_py) if r % 2 == 0 else (run_py, run_cli)
            first()
            second()
        m = statistics.median
        ratio = m([p / c for p, c in zip(py_t, cli_t)])
        over = m([c / o for c, o in zip(call_t, own_t)]) - 1
        label = f"{name} {' '.join(flags)}"
        print(
            f"{label:<34} {m(cli_t):7.3f} {m(py_t):8.3f} {ratio:7.3f} | "
            f"{m(call_t):8.3f} {m(own_t):9.3f} {100 * over:7.2f}%",
            flush=True,
        )


if __name__ == "__main__":
    main()
