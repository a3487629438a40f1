"""The add-on's side of the engine boundary (docs/contract.md): one set of bake settings with their
defaults and ranges, one per-object job, one medium-source description, validated once.

No bpy and no lucent_native here: properties.py (the UI's defaults, ranges and presets), cli.py
(its options), gather.py (which fills the jobs) and bridge.py (which hands them to the engine as
ln.BakeParams, ln.Light, ln.Medium and ln.MediumSource) all read this module, and
tests/python/test_addon_contract.py checks it against ln.BakeParams() and ln.BakeParams.limits()."""

import dataclasses
import math
from dataclasses import dataclass, field

# Ranges, as ln.BakeParams.limits() states them: (min, max) for numbers (None: unbounded; voxel_size
# 0 means "use the resolution", else finite > 0), the allowed values for choices. The engine's
# standalone ln.voxelize may keep a wider resolution range; a bake may not.
LIMITS = {
    'resolution': (4, 1024),
    'voxel_size': (0.0, math.inf),
    'margin': (0.0, math.inf),
    'rsm_factor': (1, 16),
    'connectivity': (6, 18, 26),
    'cutoff': (0.0, math.inf),
    'channels': (1, 3),
    # The engine's enums by name (ln.Model, ln.Backend). More models may join (a diffusion model).
    'model': ('PAPER', 'CALIBRATED', 'DIFFUSION'),
    'backend': ('CPU', 'GPU'),
    'threads': (0, None),
    'memory_budget': (1, None),
}
MODELS = LIMITS['model']
BACKENDS = LIMITS['backend']
MEDIUM_KINDS = ('NONE', 'WORLD_GRID', 'REST_FIELD', 'VERTEX_FIELD')

# Engine stages, each timed as '<stage>_ms' in the bake's 'times' (the Scene panel lists them).
STAGES = ('voxelize', 'medium', 'rsm', 'inject', 'solve', 'radiance', 'sample', 'total')


class ContractError(ValueError):
    """A setting or job field outside the contract; str() names the field."""


@dataclass(frozen=True)
class BakeSettings:
    """How one object is baked. The defaults are the Preview preset.

    resolution: voxels on the longest axis, used when voxel_size is 0; voxel_size: metres;
    margin: empty voxels around the mesh; rsm_factor: RSM texels per voxel along each axis;
    connectivity: neighbours per voxel in the path graph; cutoff: optical-path cutoff (inf: none);
    channels: 1 (grey) or 3 (rgb); model, backend: names of ln.Model / ln.Backend; threads: 0 is
    OpenMP's default; memory_budget: bytes the voxel grid may take; return_volume: also return the
    radiance volume and the optical paths (VDB export)."""
    resolution: int = 64
    voxel_size: float = 0.0
    margin: float = 1.0
    rsm_factor: int = 2
    connectivity: int = 18
    cutoff: float = math.inf
    channels: int = 3
    model: str = 'DIFFUSION'
    backend: str = 'CPU'
    threads: int = 0
    memory_budget: int = 4 << 30
    return_volume: bool = False

    def validate(self):
        """Returns self; raises ContractError naming the first field out of range."""
        def bad(name, want):
            raise ContractError(f"bad setting {name}: {want}, got {getattr(self, name)!r}")

        def integer(name):
            v = getattr(self, name)
            return isinstance(v, int) and not isinstance(v, bool)

        for name in ('resolution', 'rsm_factor'):
            lo, hi = LIMITS[name]
            if not integer(name) or not lo <= getattr(self, name) <= hi:
                bad(name, f"an integer in [{lo}, {hi}]")
        for name in ('connectivity', 'channels'):
            if not integer(name) or getattr(self, name) not in LIMITS[name]:
                bad(name, f"one of {', '.join(map(str, LIMITS[name]))}")
        if not _number(self.voxel_size) or not (self.voxel_size == 0 or 0 < self.voxel_size < math.inf):
            bad('voxel_size', "0 (use the resolution) or a finite length > 0 in metres")
        if not _number(self.margin) or not 0 <= self.margin < math.inf:
            bad('margin', "a finite number of voxels >= 0")
        if not _number(self.cutoff) or not self.cutoff >= 0:
            bad('cutoff', "a number >= 0 or inf")
        if self.model not in MODELS:
            bad('model', f"one of {', '.join(MODELS)}")
        if self.backend not in BACKENDS:
            bad('backend', f"one of {', '.join(BACKENDS)}")
        if not integer('threads') or self.threads < LIMITS['threads'][0]:
            bad('threads', "an integer >= 0")
        if not integer('memory_budget') or self.memory_budget < LIMITS['memory_budget'][0]:
            bad('memory_budget', "a number of bytes > 0")
        if not isinstance(self.return_volume, bool):
            bad('return_volume', "True or False")
        return self

    def replace(self, **changes):
        """A copy with changes (None values are ignored), spelled as the contract spells them:
        model and backend in capitals, connectivity an int. Not validated: call validate()."""
        changes = {k: v for k, v in changes.items() if v is not None}
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ContractError(f"unknown setting(s): {', '.join(sorted(unknown))}")
        for k in ('model', 'backend'):
            if isinstance(changes.get(k), str):
                changes[k] = changes[k].upper()
        if isinstance(changes.get('connectivity'), str) and changes['connectivity'].isdigit():
            changes['connectivity'] = int(changes['connectivity'])
        return dataclasses.replace(self, **changes)

    def as_dict(self):
        return dataclasses.asdict(self)

    # How the engine runs, not what it computes: the radiance is the same for any thread count (the
    # engine is deterministic; tests/python/test_bake.py bakes with 1 and 2 threads) and under any
    # budget that lets it run; return_volume only adds outputs. So they stay out of cache keys (issue 17).
    NOT_IN_RESULT = ('threads', 'memory_budget', 'return_volume')

    def result_dict(self):
        """as_dict() without the fields that do not change the result (NOT_IN_RESULT): what a cache key holds."""
        return {k: v for k, v in self.as_dict().items() if k not in self.NOT_IN_RESULT}


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v)


DEFAULTS = BakeSettings()

# Quality presets (Scene > Lucent > Quality), from the Pareto front over the three models at 32-128
# voxels on the 14 harness scenes (docs/fidelity.md, "Three models"; mean rel. L1 against Cycles and
# thread-CPU ms per frame): diffusion 32 (0.50, 16 ms), diffusion 64 (0.37, 51 ms), diffusion 128
# (0.32, 377 ms). The front also holds calibrated 48-96 between them; Draft stays on diffusion so the
# playback draft (handlers.py) keeps the preview's look, and on the thick scenes diffusion 32 (0.56)
# beats calibrated at every resolution (best 0.61). RSM factor 3 and 26-connectivity bought nothing
# (issue 4's sweep); connectivity is unused by diffusion. PREVIEW is the defaults (test_addon_contract).
PRESETS = {
    'DRAFT': {'resolution': 32, 'rsm_factor': 1, 'connectivity': 6, 'model': 'DIFFUSION'},
    'PREVIEW': {'resolution': 64, 'rsm_factor': 2, 'connectivity': 18, 'model': 'DIFFUSION'},
    'FINAL': {'resolution': 128, 'rsm_factor': 2, 'connectivity': 18, 'model': 'DIFFUSION'},
}

# The walk-cap absorption floor b of the calibrated fit, which the diffusion bake adds to 1 - albedo
# (docs/model.md); ln.calibrated_params()['absorption_floor'] (test_addon_contract checks it).
WALK_CAP_FLOOR = 0.0044555

# Auto quality ("model only what the scene requires"): the preset for an object's optical size
# X = sigma_tr * mean chord (optical_size), as (X upper bound, preset) bins in increasing X. Each
# bin's preset is the cheapest whose largest measured rel. L1 over the harness scenes with X within
# a factor 2 is within 0.05 of FINAL's there (bench/fidelity/models.py auto_table prints this table
# and docs/fidelity.md has its measurements); outside the measured range the nearest bin holds.
# Rederived on diffusion-v6 (2026-12-25): FINAL no longer gains 0.05 on the thick scans (PREVIEW 0.45,
# FINAL 0.44 there), so they bake at PREVIEW; the thin slabs keep FINAL (0.27 against 0.11).
AUTO_QUALITY = ((1.22, 'FINAL'), (math.inf, 'PREVIEW'))


def optical_size(media, chord):
    """X = sigma_tr * chord: media: medium dicts (sigma_t (3,) 1/m, albedo (3,), anisotropy);
    chord: the mesh's mean chord 4V/A, metres. sigma_tr = sigma_t sqrt(3 (1 - albedo + b)(1 - g albedo))
    of the most transmissive channel of any medium (the light that travels farthest), b =
    WALK_CAP_FLOOR. 0 for no media or chord <= 0."""
    best = math.inf
    for m in media:
        g = float(m.get('anisotropy', 0.0))
        for st, a in zip(m['sigma_t'], m['albedo']):
            st, a = float(st), float(a)
            best = min(best, st * math.sqrt(max(3.0 * (1.0 - a + WALK_CAP_FLOOR) * (1.0 - g * a), 0.0)))
    return best * chord if math.isfinite(best) and chord > 0 else 0.0


def auto_preset(x):
    """The preset name AUTO_QUALITY gives an object of optical size x (optical_size)."""
    for edge, name in AUTO_QUALITY:
        if x <= edge:
            return name
    return AUTO_QUALITY[-1][1]


@dataclass
class MediumSpec:
    """A heterogeneous medium as plain arrays; the engine evaluates it on the bake's own grid
    (ln.MediumSource). kind:
      * 'WORLD_GRID': data (nx,ny,nz[,3]) float32 sampled at the voxel centres; index_to_world
        (4,4) row-major places sample (i,j,k) at index_to_world @ (i,j,k,1), world metres.
      * 'REST_FIELD': the same field, but index_to_world leads to the rest pose placed with the
        object's current transform, rest_vertices (V,3) float32 world metres, one per bake vertex
        in the same order: each voxel goes through its nearest deformed triangle to a rest point.
      * 'VERTEX_FIELD': values (V,) or (V,3) per bake vertex, carried inward from the surface.
      * 'NONE': density 1 (inclusions only).
    background: the field's value more than half a voxel outside its grid. strength: multiplies
    the density, clamped to >= 0 first. inclusions: [(vertices (N,3) float32 world metres,
    triangles (M,3) int32, ratio (3,) float32)], closed meshes inside which the density is ratio;
    inclusion_names: their objects, for messages."""
    kind: str = 'NONE'
    data: object = None
    index_to_world: object = None
    background: float = 0.0
    rest_vertices: object = None
    values: object = None
    strength: float = 1.0
    inclusions: list = field(default_factory=list)
    inclusion_names: list = field(default_factory=list)

    def validate(self, num_vertices):
        """Returns self; raises ContractError for a spec the engine would refuse."""
        if self.kind not in MEDIUM_KINDS:
            raise ContractError(f"medium kind must be one of {', '.join(MEDIUM_KINDS)}, got {self.kind!r}")
        if self.kind in ('WORLD_GRID', 'REST_FIELD'):
            if self.data is None or getattr(self.data, 'ndim', 0) not in (3, 4):
                raise ContractError("a grid medium needs data of shape (nx,ny,nz) or (nx,ny,nz,3)")
            if getattr(self.index_to_world, 'shape', None) != (4, 4):
                raise ContractError("a grid medium needs a (4,4) index_to_world matrix")
        if self.kind == 'REST_FIELD' and len(self.rest_vertices) != num_vertices:
            raise ContractError(f"rest_vertices has {len(self.rest_vertices)} rows, the mesh {num_vertices} vertices")
        if self.kind == 'VERTEX_FIELD' and len(self.values) != num_vertices:
            raise ContractError(f"values has {len(self.values)} rows, the mesh {num_vertices} vertices")
        if not _number(self.strength) or not 0 <= self.strength < math.inf:
            raise ContractError(f"medium strength must be a finite number >= 0, got {self.strength!r}")
        return self


@dataclass
class BakeJob:
    """One object's frame, gathered from Blender as plain data (gather.py fills it).

    vertices: (V,3) float32 world metres of the evaluated mesh; triangles: (T,3) int32, outward;
    points: (P,3) float32 where the result is written (None until gathered, and for a job that came
    back unchanged); triangle_media: (T,) int32 ids into media, or None for one medium; media:
    medium dicts (sigma_t 1/m, albedo, anisotropy, ior); lights: light dicts (units.py); medium:
    a MediumSpec or None; medium_key: the JSON-able description of the medium's inputs that the
    hash covers; num_points: the evaluated mesh's vertex count (the points); hash:
    gather.input_hash of the inputs; unchanged: the inputs hash to the result the object already
    holds (nothing else gathered); settings: the BakeSettings this object bakes with.
    colour_levels: None, or for a textured colour (media.py, material_field.combine_levels) a dict:
    'media' the K media that take media[0]'s place in K bakes, 'levels' (K,3) their colours, and
    the colour field: 'grid' (nx,ny,nz,3) float32 with 'index_to_world' (4,4) (a REST_FIELD, through
    medium.rest_vertices) or 'vertex' (V,3) per bake vertex (carried inward)."""
    object: str
    mesh: str
    vertices: object
    triangles: object
    points: object = None
    triangle_media: object = None
    media: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    medium: MediumSpec = None
    medium_key: object = None
    notes: list = field(default_factory=list)
    num_points: int = 0
    unit_scale: float = 1.0
    hash: str = None
    unchanged: bool = False
    settings: BakeSettings = None
    medium_source_ms: float = 0.0  # add-on time spent describing the medium (media.py)
    medium_cached: bool = False    # media.py's cache answered (no Geometry Nodes or VDB read)
    colour_levels: dict = None
