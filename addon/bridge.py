"""The only module that imports the native engine (lucent_native, next to __init__.py).

It turns a gathered job (plain numpy arrays and dicts, see gather.py) into one engine call and maps
the engine's errors onto the add-on's: BridgeError (a message for the user) and Cancelled.
Worker threads may call bake(); nothing here touches bpy."""

import importlib
import os
import sys

_MODULE = None
_IMPORT_ERROR = None


class BridgeError(RuntimeError):
    """The engine refused or failed; str() is a message for the user."""


class Cancelled(Exception):
    """The bake was cancelled through the progress callback (Esc) or Ctrl-C."""


def _load():
    global _MODULE, _IMPORT_ERROR
    if _MODULE is not None:
        return _MODULE
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        if __package__:
            _MODULE = importlib.import_module('.lucent_native', __package__)
        else:  # imported as a plain module (tests outside Blender)
            _MODULE = importlib.import_module('lucent_native')
    except ImportError as e:
        _IMPORT_ERROR = e
        raise BridgeError(
            f"the Lucent engine (lucent_native.cpython-{sys.version_info.major}{sys.version_info.minor}-*.so) "
            f"is missing or does not load from {here}: {e}. Build it with 'make build' and install "
            f"build/lucent.zip, or use a Blender whose Python is {sys.version_info.major}.{sys.version_info.minor}.") from e
    return _MODULE


def available():
    """(True, version) when the engine loads, else (False, the reason)."""
    try:
        m = _load()
    except BridgeError as e:
        return False, str(e)
    return True, getattr(m, '__version__', '?')


def native():
    """The engine module itself (for callers that need more than bake, e.g. write_vdb)."""
    return _load()


def bake(job, settings, progress=None, return_volume=False):
    """One engine bake of one gathered object.

    job: dict from gather.gather_object with 'vertices' (V,3) float32 metres, 'triangles' (T,3)
      int32, 'points' (P,3) float32, 'media' list of dicts, 'triangle_media' (T,) int32 or None,
      'lights' list of dicts.
    settings: dict with resolution, rsm_factor, connectivity, backend, model, threads, memory_budget
      (bytes or None).
    progress: callable(fraction) -> bool, True cancels.
    Returns the engine's result dict ('radiance' (P,3) float32, 'times', 'grid', ...).
    Raises Cancelled, or BridgeError with the engine's message."""
    m = _load()
    kwargs = dict(
        media=job['media'], points=job['points'], triangle_media=job.get('triangle_media'),
        resolution=int(settings.get('resolution', 64)), rsm_factor=int(settings.get('rsm_factor', 2)),
        connectivity=int(settings.get('connectivity', 26)), channels=3,
        model=settings.get('model', 'paper'), backend=settings.get('backend', 'cpu'),
        return_volume=bool(return_volume), threads=int(settings.get('threads', 0)), progress=progress)
    if settings.get('memory_budget'):
        kwargs['memory_budget'] = float(settings['memory_budget'])
    for key in ('density', 'density_origin', 'density_voxel_size', 'cutoff'):
        if job.get(key) is not None:
            kwargs[key] = job[key]
    try:
        return m.bake(job['vertices'], job['triangles'], job['lights'], **kwargs)
    except m.Cancelled as e:
        raise Cancelled(str(e)) from e
    except KeyboardInterrupt as e:
        raise Cancelled("interrupted") from e
    except MemoryError as e:
        raise BridgeError(f"not enough memory for this bake ({e}); lower the resolution or raise the memory "
                          f"budget in the add-on preferences") from e
    except (ValueError, OSError, RuntimeError) as e:
        raise BridgeError(str(e)) from e
