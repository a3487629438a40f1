"""Per-frame radiance caches on disk, and playback from them.

Layout of a cache folder (docs/caching.md):

    <root>/objects/<safe object name>/<frame:06d>.npz   one file per object per frame
    <root>/frames/<frame:06d>.json                      the frame's manifest, written LAST

A frame counts as cached only when its manifest exists and names the object with the same input
hash and point count as the object file holds. Every file is written to a temporary name and
renamed into place (os.replace is atomic on POSIX), and a frame's manifest is written after all of
its object files: a bake that is cancelled, crashes or runs out of disk never leaves a frame that
looks complete. Chunked farm jobs write disjoint frames, so they never write the same manifest.

This module is the file format and does not import bpy; playback.py finds the cache folder and
plays the caches back inside Blender.
"""

import hashlib
import json
import os
import re
import tempfile

import numpy as np

if __package__:
    from . import files
else:  # imported from the add-on folder by farm.py's finalize, outside the package
    import files

FORMAT_VERSION = 1
MANIFEST_DIR = "frames"
OBJECTS_DIR = "objects"


class CacheError(Exception):
    """A cache folder that cannot be used (unwritable, not a folder)."""


# ---------------------------------------------------------------------------------------------
# Keys.

def safe_name(name):
    """A file-system-safe folder name for an object name, unique per name.

    Object names may hold '/', spaces or non-ASCII; the short hash keeps 'a/b' and 'a_b' apart.
    """
    clean = re.sub(r"[^A-Za-z0-9._-]", "_", name)[:48] or "_"
    tag = hashlib.blake2b(name.encode("utf-8"), digest_size=4).hexdigest()
    return f"{clean}-{tag}"


def _canonical(value):
    """JSON-able, order-stable form of settings, lights and media (numpy arrays -> rounded lists)."""
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return _canonical(value.tolist())
    if isinstance(value, (np.floating, float)):
        # 9 significant digits: float32 round-trips, float noise below that does not change the key.
        return float(f"{float(value):.9g}")
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return str(value)


def input_hash(vertices, triangles, params=None):
    """The key of one object's bake: everything that determines its radiance.

    vertices: float (V,3) world-space positions, metres; triangles: int (T,3); params: a dict of
    everything else (lights, media, per-triangle media ids, quality settings, engine version).
    Returns a 32-character hex digest. Geometry is hashed bit-exactly as float32/int32.
    """
    h = hashlib.blake2b(digest_size=16)
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    t = np.ascontiguousarray(triangles, dtype=np.int32)
    h.update(f"v{FORMAT_VERSION}:{v.shape}:{t.shape}".encode())
    h.update(v.tobytes())
    h.update(t.tobytes())
    extra = {}
    for k, val in (params or {}).items():
        if isinstance(val, np.ndarray) and val.size > 64:
            h.update(k.encode())
            h.update(np.ascontiguousarray(val).tobytes())
        else:
            extra[k] = val
    h.update(json.dumps(_canonical(extra), sort_keys=True).encode())
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------
# Files.

def object_path(root, obj_name, frame):
    return os.path.join(root, OBJECTS_DIR, safe_name(obj_name), f"{int(frame):06d}.npz")


def manifest_path(root, frame):
    return os.path.join(root, MANIFEST_DIR, f"{int(frame):06d}.json")


def check_writable(root):
    """Creates root if needed and proves it writable with a probe file. Raises CacheError."""
    try:
        if os.path.exists(root) and not os.path.isdir(root):
            raise CacheError(f"cache folder '{root}' exists and is not a folder")
        os.makedirs(root, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=root)
        os.close(fd)
        os.unlink(probe)
    except CacheError:
        raise
    except OSError as e:
        raise CacheError(f"cache folder '{root}' is not writable: {e.strerror or e}") from e


def write_object(root, obj_name, frame, radiance, key, extra=None):
    """Writes one object's radiance for one frame; returns its manifest entry.

    radiance: float (P,C) in emission-shader units, one row per sample point (the evaluated
    mesh's vertices). key: input_hash() of the inputs. The frame is not cached until
    write_manifest() names this entry.
    """
    rad = np.ascontiguousarray(radiance, dtype=np.float32)
    if rad.ndim != 2 or not np.isfinite(rad).all():
        raise ValueError(f"radiance of '{obj_name}' must be a finite (P,C) array")
    path = object_path(root, obj_name, frame)
    meta = json.dumps({"version": FORMAT_VERSION, "object": obj_name, "frame": int(frame), "hash": key})

    def write(f):
        np.savez(f, radiance=rad, meta=np.frombuffer(meta.encode(), np.uint8))

    files.atomic_write(path, write)
    entry = {"file": os.path.relpath(path, root), "hash": key, "num_points": int(rad.shape[0]),
             "channels": int(rad.shape[1])}
    if extra:
        entry.update(_canonical(extra))
    return entry


# Manifest facts that vary between two bakes of the same inputs; write_manifest drops them.
VOLATILE_INFO = ("stages_ms",)


def write_manifest(root, frame, entries, info=None):
    """Writes the frame's manifest, after every object file of the frame is in place.

    entries: {object name: write_object() entry}. info: extra JSON-able facts (the scene, settings).
    Timings (info["stages_ms"]) are left out: they differ from run to run, and a cache must depend
    on its inputs only, so that a farm's chunks and one process write byte-identical files
    (docs/farm.md). The CLI's summary keeps them.
    """
    doc = {"version": FORMAT_VERSION, "frame": int(frame), "objects": entries}
    info = {k: v for k, v in (info or {}).items() if k not in VOLATILE_INFO}
    if info:
        doc["info"] = _canonical(info)
    data = json.dumps(doc, indent=1, sort_keys=True).encode()
    files.atomic_write(manifest_path(root, frame), lambda f: f.write(data))


def read_manifest(root, frame):
    """The frame's manifest as a dict, or None when the frame is not (completely) cached."""
    try:
        with open(manifest_path(root, frame), "rb") as f:
            doc = json.loads(f.read().decode())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("version") != FORMAT_VERSION or "objects" not in doc:
        return None
    return doc


def cached_frames(root):
    """Sorted frame numbers that have a manifest."""
    folder = os.path.join(root, MANIFEST_DIR)
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return sorted(int(n[:-5]) for n in names if re.fullmatch(r"-?\d+\.json", n))


def lookup(root, obj_name, frame, key=None, num_points=None):
    """Reads one object's cached radiance for a frame.

    Returns (radiance or None, status) with status one of 'hit', 'missing' (no manifest or no
    entry), 'stale' (the input hash differs), 'topology' (the point count differs from num_points)
    or 'corrupt' (the file is unreadable or disagrees with its manifest entry).
    """
    doc = read_manifest(root, frame)
    if doc is None or obj_name not in doc["objects"]:
        return None, "missing"
    entry = doc["objects"][obj_name]
    if num_points is not None and entry.get("num_points") != int(num_points):
        return None, "topology"
    if key is not None and entry.get("hash") != key:
        return None, "stale"
    try:
        with np.load(os.path.join(root, entry["file"]), allow_pickle=False) as z:
            rad = np.array(z["radiance"], dtype=np.float32)
            meta = json.loads(bytes(z["meta"]).decode())
    except Exception:  # OSError, ValueError, zipfile.BadZipFile, KeyError: any damage is 'corrupt'
        return None, "corrupt"
    if (meta.get("hash") != entry.get("hash") or rad.ndim != 2 or rad.shape[0] != entry.get("num_points")
            or not np.isfinite(rad).all()):
        return None, "corrupt"
    return rad, "hit"


def clear(root, frames=None):
    """Removes manifests (first, so nothing looks cached) and then object files for frames (all if None)."""
    frames = cached_frames(root) if frames is None else list(frames)
    for f in frames:
        try:
            os.unlink(manifest_path(root, f))
        except OSError:
            pass
    objects = os.path.join(root, OBJECTS_DIR)
    if os.path.isdir(objects):
        names = {f"{int(f):06d}.npz" for f in frames}
        for sub in os.listdir(objects):
            for n in names:
                try:
                    os.unlink(os.path.join(objects, sub, n))
                except OSError:
                    pass
