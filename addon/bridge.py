"""The only module that imports the native engine (lucent_native, next to __init__.py). No bpy.

bake() turns one contract.BakeJob and its contract.BakeSettings into one engine call (one per colour
level for a textured colour, material_field.combine_levels), and maps the engine's errors onto the
add-on's: BridgeError (a message for the user) and Cancelled. Worker threads may call bake()."""

import dataclasses
import importlib
import os
import re
import sys
import threading

import numpy as np

from . import material_field, memory

_MODULE = None
# object name -> (ln.BakeWorkspace, its lock): the engine's memory kept between one object's bakes
# (issue 16), so a live preview or a sequence reuses its pages frame to frame.
_WORKSPACES = {}
_WORKSPACES_LOCK = threading.Lock()

# Light and medium dict keys that are the add-on's own (for messages), not the engine's.
_LIGHT_EXTRA = ('name',)
_MEDIUM_EXTRA = ('name',)


class BridgeError(RuntimeError):
    """The engine refused or failed; str() is a message for the user."""


class Cancelled(Exception):
    """The bake was cancelled through the progress callback (Esc) or Ctrl-C."""


def _load():
    global _MODULE
    if _MODULE is not None:
        return _MODULE
    here = os.path.dirname(os.path.abspath(__file__))
    # libgomp's default spin-wait makes each parallel region cost milliseconds when another process
    # holds the second core (issue 16); a passive wait costs microseconds. libgomp reads this once,
    # when it is loaded, so it takes effect where the engine is the first to load it (a plain Python
    # process); Blender links libgomp itself and has read its own environment already
    # (OMP_WAIT_POLICY=PASSIVE blender ... sets it there).
    os.environ.setdefault('OMP_WAIT_POLICY', 'PASSIVE')
    try:
        if __package__:
            _MODULE = importlib.import_module('.lucent_native', __package__)
        else:  # imported as a plain module (tests outside Blender)
            _MODULE = importlib.import_module('lucent_native')
    except ImportError as e:
        py = f"{sys.version_info.major}.{sys.version_info.minor}"
        raise BridgeError(
            f"the Lucent engine (lucent_native.cpython-{py.replace('.', '')}-*.so) is missing or does not load "
            f"from {here}: {e}. Build it with 'make build' and install build/lucent.zip, or use a Blender whose "
            f"Python is {py}.") from e
    return _MODULE


def available():
    """(True, version) when the engine loads, else (False, the reason)."""
    try:
        m = _load()
    except BridgeError as e:
        return False, str(e)
    return True, getattr(m, '__version__', '?')


def native():
    """The engine module itself (for callers that need more than bake, e.g. write_vdb, read_vdb)."""
    return _load()


def digest():
    """A new lucent_native.Digest: XXH3-128 of the bytes it is fed (gather.input_hash)."""
    return _load().Digest()


def has_grid_texture():
    """True when the engine has the grid-texture functions (pad_grid, pack_slices, write_exr_half)."""
    m = _load()
    return all(hasattr(m, f) for f in ('pad_grid', 'pack_slices', 'write_exr_half'))


def pad_grid(volume, mask, rings=1):
    """The radiance volume padded outward from the medium mask (ln.pad_grid)."""
    return _load().pad_grid(volume, mask, rings)


def pack_slices(volume):
    """(rgba (H, W, 4) float32, layout dict): the z-slice atlas of a volume (ln.pack_slices)."""
    return _load().pack_slices(volume)


def write_exr_half(path, rgba):
    """A half-float, ZIP-compressed OpenEXR file of an (H, W, 4) image (ln.write_exr_half)."""
    try:
        _load().write_exr_half(path, rgba, 'zip')
    except (OSError, ValueError) as e:
        raise BridgeError(str(e)) from e


def params(settings):
    """ln.BakeParams of a contract.BakeSettings (field for field)."""
    m = _load()
    return m.BakeParams(**settings.as_dict())


def _lights(m, lights):
    return [m.Light(**{k: v for k, v in d.items() if k not in _LIGHT_EXTRA}) for d in lights]


def _media(m, media):
    return [m.Medium(**{k: v for k, v in d.items() if k not in _MEDIUM_EXTRA}) for d in media]


def medium_source(spec):
    """ln.MediumSource of a contract.MediumSpec (None stays None)."""
    if spec is None:
        return None
    m = _load()
    kw = {'kind': spec.kind, 'strength': float(spec.strength), 'inclusions': list(spec.inclusions)}
    if spec.kind in ('WORLD_GRID', 'REST_FIELD'):
        kw.update(data=spec.data, index_to_world=spec.index_to_world, background=float(spec.background))
    if spec.kind == 'REST_FIELD':
        kw['rest_vertices'] = spec.rest_vertices
    if spec.kind == 'VERTEX_FIELD':
        kw['values'] = spec.values
    return m.MediumSource(**kw)


def _name_inclusions(message, names):
    """The engine names an inclusion by its index; the user knows it by its object's name."""
    def sub(match):
        i = int(match.group(1))
        return f"inclusion '{names[i]}'" if 0 <= i < len(names) else match.group(0)
    return re.sub(r"inclusion (\d+)", sub, message)


def _workspace(m, name):
    """(workspace, lock) of the object `name`, made on first use."""
    with _WORKSPACES_LOCK:
        entry = _WORKSPACES.get(name)
        if entry is None:
            entry = _WORKSPACES[name] = (m.BakeWorkspace(), threading.Lock())
        return entry


def release_workspaces():
    """Gives back the memory every object's workspace keeps (a new file, the preview turned off,
    unregister). A workspace in use by a running bake is left to it and dropped from the table."""
    with _WORKSPACES_LOCK:
        entries = list(_WORKSPACES.values())
        _WORKSPACES.clear()
    for ws, lock in entries:
        if lock.acquire(blocking=False):
            try:
                ws.release()
            finally:
                lock.release()


def workspace_bytes():
    """Bytes the kept workspaces hold now (for the panel and the tests)."""
    with _WORKSPACES_LOCK:
        return sum(ws.bytes for ws, _ in _WORKSPACES.values())


def diffusion_state():
    """A new ln.DiffusionState: what the live preview keeps per object between frames under the
    diffusion model (the solver's hierarchy and the last fluence, the next solve's start)."""
    return _load().DiffusionState()


def bake(job, settings, progress=None, diffusion_state=None):
    """One engine bake of one gathered object: ln.bake(...) once, or once per colour level when
    job.colour_levels is set (_bake_levels).

    job: contract.BakeJob with vertices, triangles, points, media, triangle_media, lights and
    medium (a MediumSpec or None). settings: contract.BakeSettings (validated where it was made).
    progress: callable(fraction) -> bool, True cancels. diffusion_state: the object's
    diffusion_state() for a warm start from its previous frame (model DIFFUSION; None: from zero).
    Returns the engine's result dict ('radiance' (P,C) float32, 'times', 'grid', and with
    settings.return_volume 'volume' and 'paths', and 'density' when there is a medium).
    Raises Cancelled, or BridgeError with the engine's message."""
    if job.colour_levels is not None:
        return _bake_levels(job, settings, progress)
    return _bake_once(job, settings, progress, diffusion_state)


def _bake_levels(job, settings, progress):
    """A textured colour (contract.BakeJob.colour_levels, material_field.combine_levels): one bake
    per level medium in media[0]'s place, then per point and per voxel the levels' ln L at that
    element's own colour. The times are summed over the bakes; the rest of the result is the
    middle level's. No warm start (each level is another medium)."""
    m = _load()
    cl = job.colour_levels
    k = len(cl['media'])
    results = []
    for i, medium in enumerate(cl['media']):
        def sub(f, i=i):
            return bool(progress((i + f) / k)) if progress else False
        level = dataclasses.replace(job, media=[dict(medium)] + list(job.media[1:]), colour_levels=None)
        r = _bake_once(level, settings, sub, None)
        if i == 0 and 'volume' in r:
            # The k levels' radiance grids are all held until they are combined: refused here,
            # before the other k - 1 bakes allocate theirs, if they do not fit the one budget.
            try:
                memory.check(k * r['volume'].nbytes, settings.memory_budget, f"{k} colour levels' radiance grids")
            except memory.BudgetError as e:
                raise BridgeError(str(e)) from e
        if i != k // 2:  # only the middle level's paths are returned: do not hold k of them
            r.pop('paths', None)
        results.append(r)
    out = dict(results[k // 2])
    out['times'] = {key: sum(float(r['times'].get(key, 0.0)) for r in results) for key in results[0]['times']}
    try:
        if len(out['radiance']):  # with no sample points (per pixel) there is nothing to combine
            if 'vertex' in cl:
                points = cl['vertex']
            else:
                points = m.sample_grid(cl['grid'], cl['index_to_world'], job.medium.rest_vertices)
            out['radiance'] = material_field.combine_levels([r['radiance'] for r in results], points, cl['levels'])
        if 'volume' in out:
            g = out['grid']
            mask = g.solid | g.surface
            if 'vertex' in cl:
                voxels = m.carry_vertex_field(job.vertices, job.triangles, cl['vertex'], g.origin, g.voxel_size, mask)
            else:
                mc = m.material_coords(job.vertices, job.triangles, job.medium.rest_vertices, g.origin,
                                       g.voxel_size, mask)
                rest = _onto_surface(mc['coords'], mc['triangle'], job.medium.rest_vertices, job.triangles, mask)
                voxels = m.sample_grid(cl['grid'], cl['index_to_world'], rest.reshape(-1, 3)).reshape(rest.shape)
            out['volume'] = material_field.combine_levels([r['volume'] for r in results], voxels, cl['levels'])
    except MemoryError as e:
        raise BridgeError(f"not enough memory for this bake ({e}); lower the resolution or raise the memory "
                          f"budget in the add-on preferences") from e
    except (ValueError, TypeError, RuntimeError) as e:
        raise BridgeError(str(e)) from e
    return out


def _onto_surface(coords, triangle, rest_vertices, triangles, mask):
    """Each masked voxel's rest point moved along its rest triangle's normal onto that triangle's
    plane: the colour a voxel carries is that of the surface above it, as Cycles' walk carries its
    starting point's colour inward. coords (nx,ny,nz,3), triangle (nx,ny,nz) ids (< 0: none)."""
    out = np.array(coords, np.float64)
    t = np.asarray(triangle)
    sel = mask & (t >= 0)
    tri = np.asarray(triangles)[t[sel]]
    r = np.asarray(rest_vertices, np.float64)
    a, b, c = r[tri[:, 0]], r[tri[:, 1]], r[tri[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    p = out[sel]
    out[sel] = p - np.sum((p - a) * n, axis=1, keepdims=True) * n
    return out.astype(np.float32)


def _bake_once(job, settings, progress, diffusion_state):
    m = _load()
    names = job.medium.inclusion_names if job.medium is not None else []
    # The object's kept workspace, unless another bake of the same object holds it (then this one
    # bakes with fresh memory rather than wait).
    ws, lock = _workspace(m, job.object) if hasattr(m, 'BakeWorkspace') else (None, None)
    held = lock is not None and lock.acquire(blocking=False)
    try:
        return m.bake(job.vertices, job.triangles, _lights(m, job.lights), _media(m, job.media), params(settings),
                      points=job.points, triangle_media=job.triangle_media, medium=medium_source(job.medium),
                      progress=progress, workspace=ws if held else None, diffusion_state=diffusion_state)
    except m.Cancelled as e:
        raise Cancelled(str(e)) from e
    except KeyboardInterrupt as e:
        raise Cancelled("interrupted") from e
    except MemoryError as e:
        raise BridgeError(f"not enough memory for this bake ({e}); lower the resolution or raise the memory "
                          f"budget in the add-on preferences") from e
    except (ValueError, TypeError, OSError, RuntimeError) as e:
        raise BridgeError(_name_inclusions(str(e), names)) from e
    finally:
        if held:
            lock.release()

