"""One image rendered across many machines, on Ray.

>>> import manylights.distributed as mld
>>> img = mld.render("scenes/cbox/cbox.xml", workers=4, integrator="mdlc", passes=8)

The unit of work is a **pass** of the progressive pipeline. Each pass has its own virtual
lights, light tree and samples, fixed by the seed and the pass's index, so a worker needs
nothing from the others: it loads the scene once, renders the passes it is given (building
each pass's lights and tree itself, once — nothing is built twice, nothing is shipped but
the scene's path and the finished pass), and the driver averages the passes in the order
of their indices, exactly as one process does. The image is therefore the one
``manylights.render`` gives for the same settings, bit for bit. (Tiles of gather points
would make every worker build, or receive, the same lights and trees, and the matrix
methods and MDLC solve over the whole image.) Parallelism is the number of passes: give
``passes`` (or ``quality="final"``, four) at least as large as the workers.

Workers are Ray actors that restart when their process dies, and a pass a dead worker was
rendering is rendered again (Ray retries it): the image is still complete and identical.
The scene is read from the same path on every machine (a shared folder), or with
``ship=True`` its folder is sent through Ray's object store.
"""

from __future__ import annotations

import inspect
import os
import socket
import time
from typing import Any, Callable, Dict, List, Optional

from . import Image, PathLike, RenderError, SceneError, SettingsError, _native, load
from . import render as _render
from . import _render_options

__all__ = ["render"]

#: The keywords of manylights.render that a distributed render passes on.
_RENDER_KEYWORDS = {
    name: p.default
    for name, p in inspect.signature(_render).parameters.items()
    if name not in ("scene", "progress", "cancel")
}


def _reachable(address: str, timeout: float) -> None:
    """A clear error, within `timeout`, for a Ray address nothing answers at."""
    target = address.split("://", 1)[-1]
    if target == "auto":
        return
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"Ray address {address!r}: expected HOST:PORT (or 'auto')")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as e:
        raise ConnectionError(
            f"no Ray cluster answers at {address} within {timeout:g} s ({e})"
        ) from None


#: The most a shipped scene folder may hold, packed.
SHIP_LIMIT = 2 << 30


def _pack(path: str) -> bytes:
    """The scene file's folder (and everything below it) as a zip, for the object store."""
    import io
    import zipfile

    root = os.path.dirname(path)
    buf = io.BytesIO()
    total = 0
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for d, _, files in os.walk(root):
            for f in files:
                full = os.path.join(d, f)
                total += os.path.getsize(full)
                if total > SHIP_LIMIT:
                    raise ValueError(
                        f"ship: the scene's folder {root} holds more than {SHIP_LIMIT >> 30} GiB; "
                        "put it on a path every machine shares instead"
                    )
                z.write(full, os.path.relpath(full, root))
    return buf.getvalue()


def _unpack(data: bytes, name: str) -> str:
    """The shipped folder unpacked into a temporary folder; the scene file's path there."""
    import io
    import tempfile
    import zipfile

    root = tempfile.mkdtemp(prefix="manylights-scene-")
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        for m in z.namelist():
            target = os.path.realpath(os.path.join(root, m))
            if not target.startswith(os.path.realpath(root) + os.sep):
                raise ValueError(f"ship: a member outside the scene's folder: {m!r}")
        z.extractall(root)
    return os.path.join(root, name)


def _worker_class(ray: Any) -> Any:
    @ray.remote(max_restarts=-1, max_task_retries=-1)
    class _Worker:
        """Loads the scene once; renders the passes it is given."""

        def __init__(
            self,
            path: str,
            load_kwargs: Dict[str, Any],
            options: Dict[str, Any],
            shipped: Optional[List[Any]] = None,
        ):
            import manylights  # the worker's own, not a copy of the driver's

            if shipped is not None:
                # (a list, so that Ray hands the reference over instead of resolving it)
                path = _unpack(ray.get(shipped[0]), os.path.basename(path))
            self.native = manylights._native
            self.scene = manylights.load(path, **load_kwargs)
            self.options = options

        def render_pass(self, index: int) -> Dict[str, Any]:
            out = self.native.render_pass(self.scene, self.options, index)
            out["pid"] = os.getpid()
            return out

    return _Worker


def _cause(e: BaseException) -> str:
    """The message of the exception a worker raised, without Ray's traceback around it."""
    text = str(e)
    for marker in ("SceneError: ", "SettingsError: ", "RenderError: ", "FileNotFoundError: "):
        if marker in text:
            return text.rsplit(marker, 1)[1].strip().splitlines()[0]
    return text.strip().splitlines()[-1] if text.strip() else type(e).__name__


def render(
    scene: PathLike,
    *,
    workers: Optional[int] = None,
    address: Optional[str] = None,
    threads_per_worker: int = 1,
    load_options: Optional[Dict[str, Any]] = None,
    ship: bool = False,
    connect_timeout: float = 10.0,
    progress: Optional[Callable[[float], Any]] = None,
    **render_kwargs: Any,
) -> Image:
    """Renders the scene at path ``scene`` on Ray and returns the image
    ``manylights.render(scene, **render_kwargs)`` returns, bit for bit.

    workers: Ray actors to render with (default: the cluster's CPUs over
        ``threads_per_worker``, at most the passes). Without ``address`` and without a Ray
        already initialised, a local Ray of ``workers × threads_per_worker`` CPUs is
        started for the render and stopped after it.
    address: a running cluster's ``HOST:PORT`` (or ``"auto"``); nothing answering within
        ``connect_timeout`` seconds is a ConnectionError.
    threads_per_worker: each worker's render threads (and the CPUs it asks Ray for).
    load_options: keywords of ``manylights.load`` (scene parameters, ``sun``, …).
    ship: send the scene's folder (the scene file's and everything below it, at most
        ``SHIP_LIMIT``) through Ray's object store, for machines that do not share the
        path; each worker unpacks it into a temporary folder.
    progress: called with the fraction of passes done.
    render_kwargs: ``manylights.render``'s (``integrator``, ``quality``, ``spp``,
        ``passes``, ``seed``, …), except ``time``: a time budget has no planned passes.

    ``image.stats`` adds ``workers``, ``distributed`` (seconds to start the cluster and
    the workers, to load the scene on them, to render, to merge) and each pass's
    ``pass_seconds``.
    """
    t_start = time.perf_counter()
    unknown = sorted(set(render_kwargs) - set(_RENDER_KEYWORDS))
    if unknown:
        raise TypeError(f"render() got unexpected keyword arguments: {', '.join(unknown)}")
    if workers is not None and (
        not isinstance(workers, int) or isinstance(workers, bool) or workers < 1
    ):
        raise ValueError(f"workers must be a positive integer, not {workers!r}")
    if not isinstance(threads_per_worker, int) or threads_per_worker < 1:
        raise ValueError(f"threads_per_worker must be a positive integer, not {threads_per_worker!r}")
    if render_kwargs.get("time") is not None:
        raise SettingsError(
            "time: a distributed render splits planned passes; give spp and passes (or a "
            "quality) instead of a time budget"
        )
    given = dict(_RENDER_KEYWORDS, **render_kwargs)
    if given["threads"] in (None, 0):
        given["threads"] = threads_per_worker
    options = _render_options(given)
    path = os.path.abspath(os.fspath(scene))
    load_kwargs = dict(load_options or {})
    # the driver loads the scene too: the loader's errors come from here, before any
    # cluster starts, and merging needs the session
    local = load(path, **load_kwargs)
    # the automatic pipeline decides here, once (its pilot measures time): the workers
    # render what it chose
    options = _native.pinned_options(local, options)
    planned = _native.planned_passes(local, options)
    if planned is None:
        raise SettingsError("the render has no planned passes (a time budget)")

    try:
        import ray
    except ImportError:
        raise ImportError(
            'manylights.distributed needs Ray: pip install "manylights[distributed]"'
        ) from None

    started = False
    if address is not None:
        _reachable(address, connect_timeout)
        if not ray.is_initialized():
            ray.init(address=address, log_to_driver=False, configure_logging=False)
            started = True
    elif not ray.is_initialized():
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        ray.init(
            address="local",  # a Ray of its own, not one this machine already runs
            num_cpus=(workers or 1) * threads_per_worker,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
        started = True
    try:
        if workers is None:
            cpus = int(ray.cluster_resources().get("CPU", 1))
            workers = max(1, cpus // threads_per_worker)
        n = min(workers, planned)
        Worker = _worker_class(ray)
        shipped = [ray.put(_pack(path))] if ship else None
        actors = [
            Worker.options(num_cpus=threads_per_worker).remote(
                path, load_kwargs, options, shipped
            )
            for _ in range(n)
        ]
        t_ready = time.perf_counter()
        results: List[Dict[str, Any]] = []
        todo = list(range(planned))
        running: Dict[Any, Any] = {}

        def give(actor: Any) -> None:
            if todo:
                running[actor.render_pass.remote(todo.pop(0))] = actor

        for a in actors:
            give(a)
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            ref = done[0]
            actor = running.pop(ref)
            try:
                results.append(ray.get(ref))
            except ray.exceptions.RayActorError as e:
                raise SceneError(f"a worker could not start: {_cause(e)}") from None
            except ray.exceptions.RayTaskError as e:
                raise RenderError(f"a worker failed: {_cause(e)}") from None
            if progress is not None:
                progress(len(results) / planned)
            give(actor)
        t_rendered = time.perf_counter()
        rgb, aovs, metadata, stats = _native.merge(
            local, options, results, t_rendered - t_start
        )
        t_merged = time.perf_counter()
    finally:
        if started:
            ray.shutdown()
    first_pass = min(r["seconds"] for r in results)
    stats["workers"] = n
    stats["pass_seconds"] = [r["seconds"] for r in sorted(results, key=lambda r: r["index"])]
    stats["distributed"] = {
        "start": t_ready - t_start,
        "render": t_rendered - t_ready,
        "merge": t_merged - t_rendered,
        "total": t_merged - t_start,
        "fastest_pass": first_pass,
    }
    metadata["workers"] = str(n)
    return Image(rgb, aovs, metadata, stats)


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m manylights.distributed``: what ``manylights render --ray`` runs."""
    import argparse
    import json
    import sys

    p = argparse.ArgumentParser(
        prog="python -m manylights.distributed",
        description="Render one image across a Ray cluster (see manylights.distributed).",
    )
    p.add_argument("scene", help="scene file, at the same path on every machine")
    p.add_argument("-o", "--output", required=True, help="EXR to write (a PNG beside it)")
    p.add_argument("--address", help="HOST:PORT of a running cluster (default: a local Ray)")
    p.add_argument("--workers", type=int, help="Ray actors (default: the cluster's CPUs)")
    p.add_argument("--threads-per-worker", type=int, default=1)
    p.add_argument("--options", default="{}", help="manylights.render's keywords, as JSON")
    p.add_argument("--load-options", default="{}", help="manylights.load's keywords, as JSON")
    p.add_argument("--exposure", type=float, default=0.0, help="of the PNG, in stops")
    p.add_argument("--ship", action="store_true", help="send the scene's folder to the workers")
    p.add_argument("--stats", help="write the render's statistics here, as JSON")
    p.add_argument("-q", "--quiet", action="store_true")
    a = p.parse_args(argv)
    options = json.loads(a.options)
    if options.get("resolution") is not None:
        options["resolution"] = tuple(options["resolution"])
    out = a.output if a.output.lower().endswith(".exr") else a.output + ".exr"
    show = None if a.quiet else (lambda f: print(f"\rrendering on Ray: {f:.0%}", end="", file=sys.stderr))
    try:
        img = render(
            a.scene,
            address=a.address,
            workers=a.workers,
            threads_per_worker=a.threads_per_worker,
            load_options=json.loads(a.load_options),
            ship=a.ship,
            progress=show,
            **options,
        )
        img.save(out)
        img.save(out[: -len(".exr")] + ".png", exposure=a.exposure)
        if a.stats:
            with open(a.stats, "w") as f:
                json.dump(img.stats, f, default=str)
    except (OSError, ValueError, TypeError, SceneError, SettingsError, RenderError) as e:
        print(f"\nerror: {e}", file=sys.stderr)
        return 1
    if not a.quiet:
        d = img.stats["distributed"]
        print(
            f"\n{img.width}x{img.height} at {img.stats['spp']} spp ({img.stats['method']}) on "
            f"{img.stats['workers']} Ray workers in {d['total']:.2f} s (merge "
            f"{1000 * d['merge']:.1f} ms); wrote {out}",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
