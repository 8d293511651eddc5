"""Type stubs of the isospline extension module (python/*.cpp): exact B-spline isosurface ray
tracing of volume data. Arrays are indexed [z, y, x]; coordinates are x, y, z, world space LPS:
world = origin + direction @ diag(spacing) @ (x, y, z)."""

import os
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Tuple, TypedDict, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, os.PathLike[str]]
_Vec3 = Union[Sequence[float], npt.ArrayLike]
_Points = npt.ArrayLike  # (N, 3) or (..., 3)
_Progress = Callable[[int, int], Any]

class Volume:
    """A scalar volume on a regular grid (float32 samples plus the geometry)."""

    def __init__(
        self,
        array: npt.ArrayLike,
        spacing: _Vec3 = (1.0, 1.0, 1.0),
        origin: _Vec3 = (0.0, 0.0, 0.0),
        direction: Optional[npt.ArrayLike] = None,
        allow_nonfinite: bool = False,
    ) -> None: ...
    @property
    def shape(self) -> Tuple[int, int, int]:
        """(nz, ny, nx)."""
    @property
    def spacing(self) -> Tuple[float, float, float]: ...
    @property
    def origin(self) -> Tuple[float, float, float]: ...
    @property
    def direction(self) -> npt.NDArray[np.float64]:
        """3x3; columns are the world directions of the x, y, z index axes."""
    @property
    def world_from_index(self) -> npt.NDArray[np.float64]:
        """4x4 homogeneous matrix."""
    @property
    def range(self) -> Tuple[float, float]: ...
    @property
    def world_bounds(self) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]: ...
    @property
    def array(self) -> npt.NDArray[np.float32]:
        """Read-only [z, y, x] view of the samples (no copy)."""
    @property
    def source_type(self) -> str: ...
    @property
    def format(self) -> str: ...
    @property
    def source(self) -> str: ...

def load(
    path: _Path,
    *,
    raw: Optional[Sequence[int]] = None,
    type: Optional[str] = None,
    endian: Optional[str] = None,
    spacing: Optional[_Vec3] = None,
    offset: Optional[int] = None,
    allow_nonfinite: bool = False,
) -> Volume:
    """Reads NRRD, NIfTI-1/2, MetaImage, DICOM folders or raw data (raw=(nx, ny, nz), ...)."""

class Field:
    """The reconstructed field: value, gradient and Hessian at world (or index) points."""

    def __init__(self, volume: Volume, reconstruction: str = "bspline-interp", boundary: str = "mirror") -> None: ...
    def value(self, points: _Points, index: bool = False) -> npt.NDArray[np.float64]:
        """(N,) values; NaN outside the grid."""
    def gradient(self, points: _Points, normals: str = "analytic", index: bool = False) -> npt.NDArray[np.float64]:
        """(N, 3); normals: "analytic" | "icd" | "cd"."""
    def hessian(self, points: _Points, index: bool = False) -> npt.NDArray[np.float64]:
        """(N, 3, 3)."""
    @property
    def volume(self) -> Volume: ...
    @property
    def reconstruction(self) -> str: ...
    @property
    def boundary(self) -> str: ...

class RenderResult(TypedDict):
    rgba: npt.NDArray[np.float32]  # (H, W, 4), linear
    depth: npt.NDArray[np.float32]  # (H, W), inf on a miss
    normal: npt.NDArray[np.float32]  # (H, W, 3)
    position: npt.NDArray[np.float32]  # (H, W, 3)
    cell: npt.NDArray[np.int32]  # (H, W, 3), -1 on a miss
    stats: dict[str, Union[int, float]]

class Hits(TypedDict):
    t: npt.NDArray[np.float64]  # (N,), inf on a miss
    hit: npt.NDArray[np.bool_]  # (N,)
    cell: npt.NDArray[np.int32]  # (N, 3), -1 on a miss
    normal: npt.NDArray[np.float64]  # (N, 3)
    position: npt.NDArray[np.float64]  # (N, 3)
    surface: npt.NDArray[np.int32]  # (N,), -1 on a miss

_Scene = Union[None, _Path, Mapping[str, Any]]
_VolumeArg = Union[None, Volume, _Path]

def compare(
    scene: Union[None, str, os.PathLike, Dict[str, Any]] = None,
    volume: Union[None, Volume, str, os.PathLike] = None,
    refine: Sequence[int] = (1, 2, 4),
    images: Union[None, str, os.PathLike] = None,
    **overrides: Any,
) -> Dict[str, Any]: ...

def render(
    scene: _Scene = None, volume: _VolumeArg = None, progress: Optional[_Progress] = None, **overrides: Any
) -> RenderResult:
    """Ray-traces a scene (None: the built-in default; a path; a dict in the scene schema).
    Overrides: the scene's top-level keys, plus iso, width, height, samples_per_pixel, threads."""

class Renderer:
    """Keeps the volume, field and cell bounds for repeated renders."""

    def __init__(self, scene: _Scene = None, volume: _VolumeArg = None, **overrides: Any) -> None: ...
    def render(self, progress: Optional[_Progress] = None, **overrides: Any) -> RenderResult: ...
    def update(self, **overrides: Any) -> None: ...
    @property
    def scene(self) -> dict[str, Any]: ...
    @property
    def volume(self) -> Volume: ...

def write_image(
    image: Union[RenderResult, Mapping[str, Any], npt.ArrayLike], path: _Path, aovs: Optional[Sequence[str]] = None
) -> None:
    """PNG/JPEG/TIFF (8-bit sRGB) or EXR (linear float + AOVs), as the command line writes them."""

def first_hits(
    field: Union[Field, Renderer],
    origins: _Points,
    directions: _Points,
    iso: Union[float, Sequence[float]],
    normals: Optional[str] = None,
) -> Hits:
    """Exact first roots of field = iso along world rays."""

_Mesh = Tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32], npt.NDArray[np.float32]]

def mesh(
    field_or_volume: Union[Field, Volume], iso: float, refine: int = 1, snap: bool = False, samples: bool = False
) -> _Mesh:
    """Marching cubes: (vertices (V, 3), faces (F, 3), normals (V, 3))."""

@overload
def mesh_report(
    field_or_volume: Union[Field, Volume],
    iso: float,
    refine: int = 1,
    snap: bool = False,
    samples: bool = False,
    self_intersect: bool = False,
) -> dict[str, Any]: ...
@overload
def mesh_report(
    field_or_volume: Union[_Mesh, Tuple[npt.ArrayLike, npt.ArrayLike]],
    iso: None = None,
    refine: int = 1,
    snap: bool = False,
    samples: bool = False,
    self_intersect: bool = False,
) -> dict[str, Any]: ...
