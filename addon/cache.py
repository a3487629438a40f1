"""Per-frame radiance caches on disk, and playback from them.

Layout of a cache folder (docs/caching.md):

    <root>/objects/<safe object name>/<frame:06d>-<key tag>.npz   one file per object, frame and key
    <root>/frames/<frame:06d>.json                                the frame's manifest, written LAST

A frame counts as cached only when its manifest exists and names the object with the same input
hash and point count as the object file holds. Every file is written to a temporary name and
renamed into place (os.replace is atomic on POSIX), and a frame's manifest is written after all of
its object files: a bake that is cancelled, crashes or runs out of disk never leaves a frame that
looks complete. An object file is named by its key, so a rebake writes beside the file the
manifest names and a failed rebake never touches it (issue 17). Chunked farm jobs write disjoint
frames, so they never write the same manifest.

A manifest is read as untrusted: any damage (wrong shape, wrong types, a path that leaves the
cache folder, a file too big) makes it 'corrupt', never an exception.

This module is the file format and does not import bpy; playback.py finds the cache folder and
plays the caches back inside Blender.
"""

import hashlib
import io
import json
import os
import re
import stat
import tempfile

import numpy as np

if __package__:
    from . import files
else:
    # Loaded outside the package: by farm.py's finalize from the add-on folder, or by its path alone
    # (tests/fuzz's cache.lookup generator). files.py sits beside this file either way.
    import importlib.util

    _spec = importlib.util.spec_from_file_location("files", os.path.join(os.path.dirname(__file__), "files.py"))
    files = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(files)

FORMAT_VERSION = 1
MANIFEST_DIR = "frames"
OBJECTS_DIR = "objects"
# A manifest holds a few hundred bytes per object; anything bigger is not one (and a link to an
# endless file such as /dev/zero must not be read whole).
MAX_MANIFEST_BYTES = 16 << 20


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

def _key_tag(key):
    """A short file-name-safe tag of a cache key (keys are hex digests; tests pass any string)."""
    return hashlib.blake2b(str(key).encode("utf-8"), digest_size=8).hexdigest()


def object_path(root, obj_name, frame, key=None):
    """The object file of obj_name on frame baked with key. key None: the frame's file of that
    object that is there (the only one outside a rebake), or the key-less name of older caches."""
    if key is None:
        there = object_files(root, obj_name, frame)
        if there:
            return os.path.join(root, there[-1])
        return os.path.join(root, OBJECTS_DIR, safe_name(obj_name), f"{int(frame):06d}.npz")
    return os.path.join(root, OBJECTS_DIR, safe_name(obj_name), f"{int(frame):06d}-{_key_tag(key)}.npz")


def _frame_file(name, frame):
    """True when name is an object file of frame (of any key, or the key-less name of older caches)."""
    return re.fullmatch(rf"{int(frame):06d}(-[0-9a-f]{{16}})?\.npz", name) is not None


def object_files(root, obj_name, frame):
    """The object files of obj_name on frame, relative to root, sorted (normally one)."""
    sub = os.path.join(OBJECTS_DIR, safe_name(obj_name))
    try:
        names = os.listdir(os.path.join(root, sub))
    except OSError:
        return []
    return sorted(os.path.join(sub, n) for n in names if _frame_file(n, frame))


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
    path = object_path(root, obj_name, frame, key)
    meta = json.dumps({"version": FORMAT_VERSION, "object": obj_name, "frame": int(frame), "hash": key})

    # Zipped in memory (P x C float32, megabytes), then written in one go: a write that fails (a full
    # disk, a file-size limit) then fails in atomic_write, not inside a half-closed zip file whose
    # destructor would print a second error.
    buf = io.BytesIO()
    np.savez(buf, radiance=rad, meta=np.frombuffer(meta.encode(), np.uint8))
    files.atomic_write(path, lambda f: f.write(buf.getbuffer()))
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


def _inside(root, sub, rel):
    """True when rel is a relative path that stays inside root/sub, links resolved."""
    if not isinstance(rel, str) or not rel or os.path.isabs(rel) or ".." in rel.replace("\\", "/").split("/"):
        return False
    base = os.path.realpath(os.path.join(root, sub))
    return os.path.realpath(os.path.join(root, rel)).startswith(base + os.sep)


def _count(value):
    return type(value) is int and value >= 0  # not bool, not float (json reads NaN as a float)


def entry_problem(root, entry):
    """Why a manifest entry cannot be used, or None. Checks its shape and that its file stays inside
    root/objects (not absolute, no '..', no link out); does not read the file."""
    if not isinstance(entry, dict):
        return "the entry is not a JSON object"
    if not _inside(root, OBJECTS_DIR, entry.get("file")):
        return f"its file {entry.get('file')!r} is not a path inside the cache's {OBJECTS_DIR}/ folder"
    if not isinstance(entry.get("hash"), str):
        return "its hash is not a string"
    if not _count(entry.get("num_points")):
        return "its num_points is not a count"
    if entry.get("channels") not in (1, 3) or type(entry.get("channels")) is not int:
        return "its channels is not 1 or 3"
    return None


def _read_json(path, limit):
    """The JSON document in path: a regular file of at most limit bytes, inside the folder it is
    named in (no link out). Raises ValueError for anything else, OSError when it cannot be read."""
    if not os.path.realpath(path).startswith(os.path.realpath(os.path.dirname(path)) + os.sep):
        raise ValueError("it is a link out of its folder")
    with open(path, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_size > limit:
            raise ValueError(f"it is not a regular file of at most {limit} bytes")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"it is over {limit} bytes")
    try:
        return json.loads(data.decode("utf-8"))
    except RecursionError:  # nested deeper than the decoder's stack
        raise ValueError("it is nested too deeply") from None


def load_manifest(root, frame):
    """(manifest dict or None, problem): (doc, None) for a manifest of the right shape, (None, None)
    when the frame has none, and (None, why) when it is damaged. Never raises for a damaged file.
    The entries' own shape is entry_problem's."""
    path = manifest_path(root, frame)
    if not os.path.lexists(path):
        return None, None
    try:
        doc = _read_json(path, MAX_MANIFEST_BYTES)
    except (OSError, ValueError) as e:  # UnicodeDecodeError and json's errors are ValueErrors
        return None, f"unreadable: {e}"
    if not isinstance(doc, dict):
        return None, "not a JSON object"
    if type(doc.get("version")) is not int or doc["version"] != FORMAT_VERSION:
        return None, f"format version {doc.get('version')!r}, not {FORMAT_VERSION}"
    if type(doc.get("frame")) is not int or doc["frame"] != int(frame):
        return None, f"it is the manifest of frame {doc.get('frame')!r}"
    if not isinstance(doc.get("objects"), dict):
        return None, "its objects are not a JSON object"
    return doc, None


def read_manifest(root, frame):
    """The frame's manifest as a dict, or None when the frame is not (completely) cached or its
    manifest is damaged (load_manifest says why)."""
    return load_manifest(root, frame)[0]


def valid_entries(root, frame):
    """{object name: entry} of the frame's manifest entries that entry_problem accepts ({} without
    a usable manifest): what a rebake of some of the frame's objects keeps of the others."""
    doc = read_manifest(root, frame)
    if doc is None:
        return {}
    return {k: v for k, v in doc["objects"].items() if entry_problem(root, v) is None}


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
    doc, problem = load_manifest(root, frame)
    if problem is not None:
        return None, "corrupt"
    if doc is None or obj_name not in doc["objects"]:
        return None, "missing"
    entry = doc["objects"][obj_name]
    if entry_problem(root, entry) is not None:
        return None, "corrupt"
    if num_points is not None and entry["num_points"] != int(num_points):
        return None, "topology"
    if key is not None and entry["hash"] != key:
        return None, "stale"
    try:
        with np.load(os.path.join(root, entry["file"]), allow_pickle=False) as z:
            rad = np.array(z["radiance"], dtype=np.float32)
            meta = json.loads(bytes(z["meta"]).decode())
    except Exception:  # OSError, ValueError, zipfile.BadZipFile, KeyError, MemoryError: any damage is 'corrupt'
        return None, "corrupt"
    if (not isinstance(meta, dict) or meta.get("hash") != entry["hash"] or rad.ndim != 2
            or rad.shape != (entry["num_points"], entry["channels"]) or not np.isfinite(rad).all()):
        return None, "corrupt"
    return rad, "hit"


def _named_files(root, frame):
    """The object files the frame's manifest names (relative, normalised); empty without one."""
    return {os.path.normpath(e["file"]) for e in valid_entries(root, frame).values()}


def discard(root, frame, written):
    """Removes the object files a failed bake of frame wrote (written: paths relative to root),
    except those the frame's manifest still names: a cache hit stays a hit."""
    keep = _named_files(root, frame)
    for rel in written:
        if os.path.normpath(rel) not in keep:
            try:
                os.unlink(os.path.join(root, rel))
            except OSError:
                pass


def prune(root, frame, objects=None):
    """After a manifest is written: removes the frame's files of objects (default: those the
    manifest names) that the manifest no longer names (the files of an earlier key)."""
    doc = read_manifest(root, frame)
    if doc is None:
        return
    keep = _named_files(root, frame)
    for name in doc["objects"] if objects is None else objects:
        for rel in object_files(root, name, frame):
            if os.path.normpath(rel) not in keep:
                try:
                    os.unlink(os.path.join(root, rel))
                except OSError:
                    pass


def clean_temporaries(root, max_age_s=files.STALE_AGE_S):
    """Removes the temporary files that killed jobs left in the cache (files.remove_stale_temporaries,
    in frames/ and each object folder). Returns the removed paths."""
    objects = os.path.join(root, OBJECTS_DIR)
    try:
        subs = [os.path.join(objects, n) for n in sorted(os.listdir(objects))]
    except OSError:
        subs = []
    return files.remove_stale_temporaries([os.path.join(root, MANIFEST_DIR)] + subs, max_age_s)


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
        for sub in os.listdir(objects):
            try:
                names = os.listdir(os.path.join(objects, sub))
            except OSError:
                continue
            for n in names:
                if any(_frame_file(n, f) for f in frames):
                    try:
                        os.unlink(os.path.join(objects, sub, n))
                    except OSError:
                        pass
