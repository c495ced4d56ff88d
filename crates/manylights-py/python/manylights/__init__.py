"""manylights: physically based rendering with many-light methods, from Python.

>>> import manylights as ml
>>> scene = ml.load("scenes/cbox/cbox.xml")
>>> img = ml.render(scene, quality="preview", resolution=(128, 128))
>>> img.rgb.shape, img.rgb.dtype
((128, 128, 3), dtype('float32'))
>>> img.save("cbox.exr")

Every render goes through the renderer's one session API, as the command line's does: the
same settings and seed give the same image, bit for bit. While it renders, the interpreter
is released (other Python threads run), a ``progress`` callback receives its progress on
the calling thread, and Ctrl-C stops it between tiles (``KeyboardInterrupt``).
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, Mapping, Optional, Tuple, Union

import numpy as np

from . import _manylights as _native
from ._manylights import (
    ImageError,
    RenderError,
    RenderProgress,
    Scene,
    SceneError,
    SettingsError,
)

__all__ = [
    "INTEGRATORS",
    "QUALITIES",
    "Image",
    "ImageError",
    "RenderError",
    "RenderProgress",
    "Scene",
    "SceneError",
    "SettingsError",
    "compare",
    "load",
    "read_image",
    "render",
]

__version__: str = _native.VERSION

#: Integrator names ``render(integrator=…)`` accepts (``auto``, ``path``, ``mdlc``, …).
INTEGRATORS: Tuple[str, ...] = tuple(_native.INTEGRATORS)
#: Quality levels of the automatic pipeline, fastest first.
QUALITIES: Tuple[str, ...] = tuple(_native.QUALITIES)

PathLike = Union[str, "os.PathLike[str]"]


def _param(name: str, value: Any) -> Tuple[str, str]:
    if isinstance(value, bool):
        return name, "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return name, str(value)
    if isinstance(value, (tuple, list)) and all(isinstance(v, (int, float)) for v in value):
        return name, ", ".join(str(v) for v in value)
    raise TypeError(
        f"scene parameter {name!r}: expected a number, string, bool or a sequence of "
        f"numbers, got {type(value).__name__}"
    )


def load(
    path: PathLike,
    *,
    camera: Optional[str] = None,
    no_default_sky: bool = False,
    sun: Optional[str] = None,
    sky: Optional[float] = None,
    up: str = "y",
    params: Optional[Mapping[str, Any]] = None,
    **kwparams: Any,
) -> Scene:
    """Loads a scene: Mitsuba 3/0.6 XML, glTF 2.0 (.gltf/.glb), pbrt-v4, OBJ/MTL or PLY.

    Keyword arguments other than those below are the scene's parameters (``$name`` in a
    Mitsuba file), e.g. ``load("scene.xml", spp=64, wall="0.2, 0.4, 0.8")``; ``params``
    passes the same as a dict (for names that are Python keywords or clash with these).

    camera: the camera to use by name, for formats with several (glTF).
    no_default_sky: do not light a file without emitters by a uniform white sky.
    sun: light by the sun (and sky): ``"ELEVATION,AZIMUTH"`` in degrees, a place and
        local time ``"YYYY-MM-DDTHH:MM@LAT,LON,TZ"``, or ``"off"`` for the sky alone.
    sky: light by the sky (and sun) of this turbidity (1 clear – 10 hazy).
    up: the scene's up axis for ``sun``/``sky``: ``"y"`` or ``"z"``.

    Raises FileNotFoundError for a path that does not exist, SceneError (naming the file
    and line) for a file that cannot be loaded, SettingsError for a bad ``sun``/``sky``.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"scene file {path!r} does not exist")
    merged = dict(params or {})
    merged.update(kwparams)
    pairs = [_param(str(k), v) for k, v in merged.items()]
    return _native.load(
        path,
        pairs,
        camera=camera,
        no_default_sky=no_default_sky,
        sun=sun,
        sky=sky,
        up=up,
    )


class Image:
    """A rendered (or read) image: linear RGB with named AOV planes and metadata.

    rgb: float32 array of shape (height, width, 3), linear radiance.
    aovs: planes by name, float32 arrays of shape (height, width): ``error.Y`` (standard
        error of the pixel's luminance over the passes, with two or more), ``cut.Y``
        (lights or clusters each gather point evaluated, many-light methods), …
    metadata: the name–value pairs written into the EXR header (scene, integrator,
        samples, seed, seconds, renderer).
    stats: how the render went: ``method``, ``spp``, ``passes``, ``seconds``,
        ``cancelled``, ``predicted_rel_mse``, ``notes``, ray counts and, for a many-light
        method, its virtual lights and cuts.
    """

    def __init__(
        self,
        rgb: np.ndarray,
        aovs: Optional[Mapping[str, np.ndarray]] = None,
        metadata: Optional[Mapping[str, str]] = None,
        stats: Optional[Mapping[str, Any]] = None,
    ) -> None:
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ImageError(f"rgb must have shape (height, width, 3), not {rgb.shape}")
        self.rgb: np.ndarray = rgb
        self.aovs: Dict[str, np.ndarray] = dict(aovs or {})
        self.metadata: Dict[str, str] = dict(metadata or {})
        self.stats: Dict[str, Any] = dict(stats or {})

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def cancelled(self) -> bool:
        """The render was stopped (by ``cancel``) before it finished: the image is what it
        had (the mean of the passes that completed)."""
        return bool(self.stats.get("cancelled", False))

    def _rgb32(self) -> np.ndarray:
        return np.ascontiguousarray(self.rgb, dtype=np.float32)

    def save(self, path: PathLike, exposure: float = 0.0) -> None:
        """Writes the image: ``.exr`` (float32, with its AOV planes and metadata) or
        ``.png`` (8-bit sRGB at ``exposure`` stops). Atomic: never a half-written file."""
        path = os.fspath(path)
        ext = os.path.splitext(path)[1].lower()
        if ext == ".exr":
            planes = [
                (str(k), np.ascontiguousarray(v, dtype=np.float32)) for k, v in self.aovs.items()
            ]
            meta = [(str(k), str(v)) for k, v in self.metadata.items()]
            _native.write_exr(path, self._rgb32(), planes, meta)
        elif ext == ".png":
            _native.write_png(path, self._rgb32(), float(exposure))
        else:
            raise ImageError(f"{path}: the file name must end in .exr or .png")

    @classmethod
    def read(cls, path: PathLike) -> "Image":
        """Reads an EXR, PNG, JPEG, HDR or PFM file as linear RGB."""
        return cls(_native.read_image(os.fspath(path)))

    def png(self, exposure: float = 0.0) -> bytes:
        """The image as PNG bytes (8-bit sRGB at ``exposure`` stops)."""
        return _native.encode_png(self._rgb32(), float(exposure))

    def _repr_png_(self) -> bytes:
        return self.png()

    def __repr__(self) -> str:
        extra = ""
        if "method" in self.stats:
            extra = f", {self.stats['method']} at {self.stats.get('spp')} spp in {self.stats.get('seconds', 0):.2f} s"
        planes = ", ".join(["rgb", *self.aovs])
        return f"<manylights.Image {self.width}x{self.height} [{planes}]{extra}>"


def read_image(path: PathLike) -> Image:
    """Reads an image file (EXR, PNG, JPEG, HDR, PFM) as linear RGB."""
    return Image.read(path)


_INT, _NUM, _STR, _BOOL = "an integer", "a number", "a string", "True or False"
_RENDER_TYPES = {
    "quality": _STR, "time": _NUM, "integrator": _STR, "spp": _INT, "seed": _INT,
    "threads": _INT, "max_depth": _INT, "sampler": _STR, "vpls": _INT, "passes": _INT,
    "clamp": _STR, "compensate": _BOOL, "vsl": _BOOL, "vpl_rejection": _BOOL,
    "direct": _STR, "error": _NUM, "max_cut": _INT, "reconstruct": _BOOL, "rows": _INT,
    "columns": _INT, "budget": _STR,
}  # fmt: skip


def _check_type(name: str, value: Any, kind: str) -> None:
    """A TypeError naming the keyword, for a value of the wrong type (None: not given)."""
    if value is None:
        return
    is_int = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    ok = {
        _INT: is_int,
        _NUM: is_int or isinstance(value, (float, np.floating)),
        _STR: isinstance(value, str),
        _BOOL: isinstance(value, (bool, np.bool_)),
    }[kind]
    if not ok:
        raise TypeError(f"render(): {name} must be {kind}, not {type(value).__name__} {value!r}")


def _render_options(given: Mapping[str, Any]) -> Dict[str, Any]:
    """The render keywords of `given` (render's locals), each checked by type, as the
    native module takes them (NumPy scalars as Python's)."""
    for name, kind in _RENDER_TYPES.items():
        _check_type(name, given[name], kind)
    resolution = given["resolution"]
    if resolution is not None:
        if not (
            isinstance(resolution, (tuple, list))
            and len(resolution) == 2
            and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in resolution)
        ):
            raise TypeError(f"resolution must be (width, height) integers, not {resolution!r}")
        resolution = (int(resolution[0]), int(resolution[1]))
    options = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in given.items()
               if k in _RENDER_TYPES}  # fmt: skip
    options["resolution"] = resolution
    return options


def _check_callbacks(progress: Any, cancel: Any) -> None:
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable, not {type(progress).__name__}")
    if cancel is not None and not callable(getattr(cancel, "is_set", None)):
        raise TypeError(
            f"cancel must have an is_set() method (a threading.Event), not {type(cancel).__name__}"
        )


def render(
    scene: Union[Scene, PathLike],
    *,
    quality: Optional[str] = None,
    time: Optional[float] = None,
    integrator: Optional[str] = None,
    resolution: Optional[Tuple[int, int]] = None,
    spp: Optional[int] = None,
    seed: int = 0,
    threads: int = 0,
    max_depth: Optional[int] = None,
    sampler: Optional[str] = None,
    vpls: Optional[int] = None,
    passes: Optional[int] = None,
    clamp: Optional[str] = None,
    compensate: bool = False,
    vsl: bool = False,
    vpl_rejection: bool = False,
    direct: Optional[str] = None,
    error: Optional[float] = None,
    max_cut: Optional[int] = None,
    reconstruct: bool = False,
    rows: Optional[int] = None,
    columns: Optional[int] = None,
    budget: Optional[str] = None,
    progress: Optional[Callable[[RenderProgress], Any]] = None,
    cancel: Optional[Any] = None,
) -> Image:
    """Renders a scene (a ``Scene`` from ``load``, or a path to load).

    Most users need only one of:
      quality: ``"preview"``, ``"draft"``, ``"good"`` (the default) or ``"final"`` — the
          automatic pipeline (MDLC with compensation, its settings fixed inside);
      time: a wall-clock budget in seconds: passes are rendered until it is spent.

    For experts and for checking, the keywords of ``manylights render``:
      integrator: ``auto`` (default), ``path``, ``direct``, ``ir``, ``lightcuts``, ``slc``,
          ``mdlc``, ``mrcs``, ``lightslice``, ``visclust``, ``kmeans-vis``, or ``scene``
          (the scene file's own integrator and sample count);
      resolution: (width, height); the field of view is kept along the scene's axis;
      spp: samples (path tracer) or gather points (many-light methods) per pixel per pass;
      seed: equal seeds give equal images; threads: 0 uses every core;
      max_depth: longest path in segments (-1 unlimited); sampler: ``sobol`` or
          ``independent``;
      passes: independent sets of virtual lights (or of ``spp`` samples, path and
          direct) averaged;
      vpls, clamp, compensate, vsl, vpl_rejection, direct: instant radiosity
          (``direct``, ``vpl`` or ``emitters``, also fixes the choice of ``auto``,
          whose pilot otherwise makes it where many emitters light the scene);
      error, max_cut, reconstruct: lightcuts, slc, mdlc;
      rows, columns, budget: the matrix methods.
    An option that does not apply to the integrator raises SettingsError naming it.

    progress: called on this thread as the render goes, with a ``RenderProgress``
        (``fraction``, ``elapsed``, ``eta``, …); an exception it raises stops the render
        and is raised here.
    cancel: an object with ``is_set()`` (a ``threading.Event``): when it is set the render
        stops between tiles and returns what it has, with ``image.cancelled`` true.

    Ctrl-C stops the render between tiles and raises KeyboardInterrupt.
    """
    if not isinstance(scene, Scene):
        scene = load(scene)
    options = _render_options(dict(locals()))
    _check_callbacks(progress, cancel)
    rgb, aovs, metadata, stats = _native.render(scene, options, progress, cancel)
    return Image(rgb, aovs, metadata, stats)


ImageLike = Union[Image, np.ndarray, PathLike]


def _as_rgb(x: ImageLike, what: str) -> np.ndarray:
    if isinstance(x, Image):
        a = x.rgb
    elif isinstance(x, np.ndarray):
        a = x
    elif isinstance(x, (str, os.PathLike)):
        a = Image.read(x).rgb
    else:
        raise TypeError(f"{what}: expected an Image, an array or a path, not {type(x).__name__}")
    if a.ndim != 3 or a.shape[2] != 3:
        raise ImageError(f"{what}: an RGB image has shape (height, width, 3), not {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float32)


def compare(image: ImageLike, reference: ImageLike) -> Dict[str, Any]:
    """Error of ``image`` against ``reference`` (Images, arrays or file paths), as the
    command line's ``compare``: ``rel_mse`` (mean over pixels and channels of
    (x − r)² / (r² + 0.01)), ``rmse``, ``mae`` and ``mean_ratio`` (per channel, image over
    reference)."""
    return _native.compare(_as_rgb(image, "image"), _as_rgb(reference, "reference"))
