"""Type stubs of the native module (the public API is in ``manylights``)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

VERSION: str
INTEGRATORS: List[str]
QUALITIES: List[str]

class SceneError(Exception): ...
class SettingsError(ValueError): ...
class RenderError(RuntimeError): ...
class ImageError(Exception): ...

class Scene:
    """A loaded scene, immutable and shared by every render of it."""
    def info(self) -> Dict[str, Any]: ...
    @property
    def camera(self) -> Dict[str, Any]: ...
    @property
    def resolution(self) -> Tuple[int, int]: ...
    @property
    def spp(self) -> int: ...
    @property
    def source(self) -> str: ...
    @property
    def warnings(self) -> List[str]: ...

class RenderProgress:
    """Where a render stands."""
    done: int
    total: int
    fraction: float
    pass_index: int
    passes: Optional[int]
    elapsed: float
    eta: Optional[float]

def load(
    path: Union[str, PathLike[str]],
    params: Sequence[Tuple[str, str]],
    camera: Optional[str] = None,
    no_default_sky: bool = False,
    sun: Optional[str] = None,
    sky: Optional[float] = None,
    up: str = "y",
) -> Scene: ...
Options = Dict[str, Any]
Pass = Dict[str, Any]
FilmTuple = Tuple[np.ndarray, Dict[str, np.ndarray], Dict[str, str], Dict[str, Any]]

def render(
    scene: Scene,
    options: Options,
    progress: Optional[Callable[[RenderProgress], Any]] = None,
    cancel: Optional[Any] = None,
) -> FilmTuple:
    """``manylights.render``'s keywords as a dict, checked there (see its docstring)."""
    ...

def planned_passes(scene: Scene, options: Options) -> Optional[int]: ...
def render_pass(
    scene: Scene,
    options: Options,
    index: int,
    progress: Optional[Callable[[RenderProgress], Any]] = None,
    cancel: Optional[Any] = None,
) -> Pass: ...
def merge(scene: Scene, options: Options, passes: Sequence[Pass], seconds: float) -> FilmTuple: ...
def read_image(path: Union[str, PathLike[str]]) -> np.ndarray: ...
def write_exr(
    path: Union[str, PathLike[str]],
    rgb: np.ndarray,
    aovs: Sequence[Tuple[str, np.ndarray]],
    metadata: Sequence[Tuple[str, str]],
) -> None: ...
def write_png(path: Union[str, PathLike[str]], rgb: np.ndarray, exposure: float) -> None: ...
def encode_png(rgb: np.ndarray, exposure: float) -> bytes: ...
def compare(image: np.ndarray, reference: np.ndarray) -> Dict[str, Any]: ...
