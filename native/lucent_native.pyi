"""Type stub for lucent_native, the Lucent engine (native/bindings). Arrays are numpy arrays in
world metres unless a name says otherwise; shapes are given in the docstrings of the module."""
from typing import Callable, ClassVar, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Vec3 = Tuple[float, float, float]
Progress = Optional[Callable[[float], Optional[bool]]]


class Cancelled(RuntimeError):
    """The progress callback asked to stop (returned True)."""


class Model:
    PAPER: ClassVar["Model"]
    CALIBRATED: ClassVar["Model"]
    DIFFUSION: ClassVar["Model"]
    name: str
    value: int
    def __init__(self, value: int) -> None: ...
    def __int__(self) -> int: ...


class Backend:
    CPU: ClassVar["Backend"]
    GPU: ClassVar["Backend"]
    name: str
    value: int
    def __init__(self, value: int) -> None: ...
    def __int__(self) -> int: ...


class Light:
    type: str  # 'SUN', 'POINT', 'SPOT', 'AREA'
    position: Vec3
    direction: Vec3
    color: Vec3
    strength: float
    spot_angle: float
    spot_blend: float
    area_u: Vec3
    area_v: Vec3
    area_samples: int
    def __init__(self, *, type: str = 'SUN', position: ArrayLike = ..., direction: ArrayLike = ...,
                 color: ArrayLike = ..., strength: float = 1.0, spot_angle: float = ..., spot_blend: float = 0.0,
                 area_u: ArrayLike = ..., area_v: ArrayLike = ..., area_samples: int = 4) -> None: ...


class Medium:
    sigma_t: Vec3
    albedo: Vec3
    anisotropy: float
    ior: float
    diffuse_entry: bool  # True: entered through a subsurface BSDF (cosine lobe); False: a volume's boundary
    def __init__(self, *, sigma_t: Union[float, ArrayLike] = 100.0, albedo: Union[float, ArrayLike] = 0.0,
                 anisotropy: float = 0.0, ior: float = 1.4, diffuse_entry: bool = True) -> None: ...


class BakeParams:
    resolution: int
    voxel_size: float
    margin: float
    rsm_factor: int
    connectivity: int
    cutoff: float
    channels: int
    model: Model
    backend: Backend
    return_volume: bool
    threads: int
    memory_budget: int
    def __init__(self, *, resolution: int = 64, voxel_size: float = 0.0, margin: float = 1.0, rsm_factor: int = 2,
                 connectivity: int = 18, cutoff: float = ..., channels: int = 3,
                 model: Union[Model, str] = ..., backend: Union[Backend, str] = ..., return_volume: bool = False,
                 threads: int = 0, memory_budget: int = ...) -> None: ...
    @staticmethod
    def limits() -> dict: ...


class DiffusionState:
    frames: int
    warm: bool
    iterations: int
    residual: float
    def __init__(self) -> None: ...


class MediumSource:
    kind: str  # 'NONE', 'WORLD_GRID', 'REST_FIELD', 'VERTEX_FIELD'
    data: Optional[np.ndarray]
    index_to_world: Optional[np.ndarray]
    background: float
    rest_vertices: Optional[np.ndarray]
    values: Optional[np.ndarray]
    strength: float
    inclusions: list
    def __init__(self, *, kind: str = 'NONE', data: ArrayLike = ..., index_to_world: ArrayLike = ...,
                 background: float = 1.0, rest_vertices: ArrayLike = ..., values: ArrayLike = ...,
                 strength: float = 1.0,
                 inclusions: Sequence[Tuple[ArrayLike, ArrayLike, Union[float, ArrayLike]]] = ...) -> None: ...


class Digest:
    """XXH3-128 of a byte stream (gather.input_hash)."""
    def __init__(self) -> None: ...
    def update(self, data: Union[bytes, np.ndarray]) -> None: ...
    def hexdigest(self) -> str: ...

class BakeWorkspace:
    def __init__(self, cap_bytes: float = ...) -> None: ...
    def release(self) -> None: ...
    @property
    def bytes(self) -> int: ...
    @property
    def cap_bytes(self) -> int: ...
    @property
    def bakes(self) -> int: ...
    @property
    def maps(self) -> int: ...
    @property
    def releases(self) -> int: ...


class Grid:
    @property
    def solid(self) -> np.ndarray: ...
    @property
    def surface(self) -> np.ndarray: ...
    @property
    def origin(self) -> np.ndarray: ...
    @property
    def voxel_size(self) -> float: ...
    @property
    def shape(self) -> Tuple[int, int, int]: ...
    @property
    def closed(self) -> bool: ...
    @property
    def inside_test(self) -> str: ...
    @property
    def ambiguous(self) -> int: ...


def bake(vertices: ArrayLike, triangles: ArrayLike, lights: Sequence[Light], media: Sequence[Medium],
         params: BakeParams = ..., points: Optional[ArrayLike] = None, triangle_media: Optional[ArrayLike] = None,
         medium: Optional[MediumSource] = None, progress: Progress = None,
         workspace: Optional[BakeWorkspace] = None, diffusion_state: Optional[DiffusionState] = None) -> dict: ...
def voxelize(vertices: ArrayLike, triangles: ArrayLike, resolution: int = 64, voxel_size: Optional[float] = None,
             margin: float = 1.0, inside: str = 'auto', memory_budget: Optional[float] = None,
             progress: Progress = None) -> Grid: ...
def voxelize_on(vertices: ArrayLike, triangles: ArrayLike, origin: ArrayLike, voxel_size: float,
                shape: Tuple[int, int, int], inside: str = 'auto', require_closed: bool = False) -> Grid: ...
def shortest_paths(sigma: ArrayLike, seeds: ArrayLike, voxel_size: float, connectivity: int = 26,
                   mask: Optional[ArrayLike] = None, cutoff: float = ..., backend: str = 'cpu', threads: int = 0,
                   progress: Progress = None) -> np.ndarray: ...
def fresnel_transmittance(eta: float, cos_i: float) -> float: ...
def diffuse_transmittance(eta: float) -> float: ...
def sample_points(field: ArrayLike, valid: ArrayLike, origin: ArrayLike, voxel_size: float,
                  points: ArrayLike) -> np.ndarray: ...
def render_rsm(vertices: ArrayLike, triangles: ArrayLike, light: Union[Light, dict], origin: ArrayLike,
               voxel_size: float, dims: Sequence[int], factor: int = 2) -> dict: ...
def render_rsm_batch(vertices: ArrayLike, triangles: ArrayLike, lights: Sequence[Union[Light, dict]],
                     origin: ArrayLike, voxel_size: float, dims: Sequence[int], factor: int = 2,
                     threads: int = 0) -> list: ...
def material_coords(vertices: ArrayLike, triangles: ArrayLike, rest_vertices: ArrayLike, origin: ArrayLike,
                    voxel_size: float, mask: ArrayLike, progress: Progress = None) -> dict: ...
def carry_vertex_field(vertices: ArrayLike, triangles: ArrayLike, values: ArrayLike, origin: ArrayLike,
                       voxel_size: float, mask: ArrayLike, outside: float = 0.0,
                       progress: Progress = None) -> np.ndarray: ...
def sample_grid(data: ArrayLike, index_to_world: ArrayLike, points: ArrayLike,
                background: float = 0.0) -> np.ndarray: ...
def list_vdb_grids(path: str, progress: Progress = None) -> list: ...
def read_vdb(path: str, name: str = '', max_bytes: Optional[float] = None, progress: Progress = None) -> dict: ...
def write_vdb(path: str, grids: dict, origin: ArrayLike, voxel_size: float) -> None: ...
def write_exr(path: str, image: ArrayLike) -> None: ...
def calibrated_edge_sigma(medium: Union[Medium, dict]) -> Vec3: ...
def calibrated_normalization(medium: Union[Medium, dict]) -> Vec3: ...
def calibrated_params() -> dict: ...
def auto_resolution(extent: float, media: Sequence[Union[Medium, dict]], mean_chord: float = 0.0,
                    voxels_per_length: float = 2.0, voxels_per_chord: float = 6.0, min_res: int = 16,
                    max_res: int = 256) -> int: ...
def mean_chord_length(vertices: ArrayLike, triangles: ArrayLike) -> float: ...
def display_cutoff(max_irradiance: float, eta: float, bits: int = 8, normalization: float = 1.0) -> float: ...
def gpu_info() -> str: ...


# The radiance grid as a texture (issue 10; bind_texture.cpp).
def pad_grid(volume: ArrayLike, mask: ArrayLike, rings: int = 1) -> np.ndarray: ...
def slice_atlas(dims: Sequence[int], border: int = 1, max_size: int = 16384) -> dict: ...
def pack_slices(volume: ArrayLike, border: int = 1, max_size: int = 16384) -> Tuple[np.ndarray, dict]: ...
def write_exr_half(path: str, rgba: ArrayLike, compression: str = 'zip') -> None: ...

# The UV-space texture export's rasterizer (bind_uv_raster.cpp).
def rasterize_uv(uv: ArrayLike, corner_values: ArrayLike, size: int, seam_rings: int = 0,
                 progress: Progress = None) -> Tuple[np.ndarray, np.ndarray]: ...
def fill_seams(values: ArrayLike, covered: ArrayLike, rings: int = 2) -> np.ndarray: ...
