"""Damaged and hostile caches (issue 17) without Blender: a manifest of the wrong shape, truncated
or with wrong types is 'corrupt' and never an exception; a manifest's paths never leave the cache
folder; a killed job's temporary files are removed, and only those. The CLI's side (a damaged cache
is rebaked, exit 0) is tests/blender/test_cli_safety.py's."""
import json
import os
import time

import numpy as np
import pytest

import _addon
from _cache_damage import DAMAGE, damage, with_value


@pytest.fixture(scope="module")
def cache():
    return _addon.module("cache", with_engine=False)


def good_cache(cache, root, frame=3, name="Obj"):
    """A one-object frame that looks up as a hit; returns (manifest dict, key)."""
    r = np.random.default_rng(frame).random((20, 3)).astype(np.float32)
    key = cache.input_hash(np.zeros((20, 3)), np.zeros((1, 3), int), {"frame": frame})
    entry = cache.write_object(root, name, frame, r, key)
    cache.write_manifest(root, frame, {name: entry})
    assert cache.lookup(root, name, frame, key=key)[1] == "hit"
    with open(cache.manifest_path(root, frame)) as f:
        return json.load(f), key


def _entry(doc):
    return doc["objects"]["Obj"]


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_a_damaged_manifest_is_corrupt_and_never_raises(cache, tmp_path, kind):
    root = str(tmp_path)
    doc, key = good_cache(cache, root)
    damage(cache.manifest_path(root, 3), kind)
    for k in (key, None):
        rad, status = cache.lookup(root, "Obj", 3, key=k, num_points=20)
        assert rad is None and status == "corrupt", (kind, status)
    # The sequence bake asks the manifest which entries to keep: none, and no exception.
    assert cache.valid_entries(root, 3) == {}


def test_the_damage_table_covers_at_least_sixteen_kinds():
    assert len(DAMAGE) >= 16


def test_a_huge_or_special_manifest_is_not_read(cache, tmp_path):
    root = str(tmp_path)
    good_cache(cache, root)
    path = cache.manifest_path(root, 3)
    os.unlink(path)
    os.symlink("/dev/zero", path)  # an endless file: read_manifest must not try to read it all
    assert cache.lookup(root, "Obj", 3)[1] == "corrupt"
    os.unlink(path)
    with open(path, "wb") as f:
        f.truncate(cache.MAX_MANIFEST_BYTES + 1)
    assert cache.lookup(root, "Obj", 3)[1] == "corrupt"


@pytest.mark.parametrize("where", ["absolute", "dot-dot", "dot-dot inside", "symlinked file", "symlinked folder",
                                   "another frame's folder"])
def test_a_manifest_path_never_leaves_the_cache_folder(cache, tmp_path, where):
    root = str(tmp_path / "cache")
    os.makedirs(root)
    doc, key = good_cache(cache, root)
    outside = tmp_path / "outside"
    outside.mkdir()
    # A valid object file outside the cache: following the path would give a 'hit'.
    theirs = os.path.join(root, _entry(doc)["file"])
    target = str(outside / "000003.npz")
    with open(theirs, "rb") as f, open(target, "wb") as g:
        g.write(f.read())
    rel = {"absolute": target,
           "dot-dot": os.path.join("..", "outside", "000003.npz"),
           "dot-dot inside": os.path.join("objects", "..", "..", "outside", "000003.npz"),
           "symlinked file": os.path.join("objects", "link.npz"),
           "symlinked folder": os.path.join("objects", "linkdir", "000003.npz"),
           "another frame's folder": os.path.join("frames", "000003.json")}[where]
    if where == "symlinked file":
        os.symlink(target, os.path.join(root, rel))
    if where == "symlinked folder":
        os.symlink(str(outside), os.path.join(root, "objects", "linkdir"))
    bad = with_value(doc, ["objects", "Obj", "file"], rel)
    with open(cache.manifest_path(root, 3), "w") as f:
        json.dump(bad, f)
    assert cache.lookup(root, "Obj", 3, key=key) == (None, "corrupt")


def test_a_rebake_keeps_the_files_the_manifest_names_until_it_is_replaced(cache, tmp_path):
    # Object files are named by their key: a rebake with other inputs writes beside the cached
    # file, and discarding a failed frame's files never removes one the manifest still names.
    root = str(tmp_path)
    doc, key = good_cache(cache, root)
    r = np.ones((20, 3), np.float32)
    new_key = cache.input_hash(np.ones((20, 3)), np.zeros((1, 3), int))
    same = cache.write_object(root, "Obj", 3, np.asarray(cache.lookup(root, "Obj", 3)[0]), key)
    other = cache.write_object(root, "Obj", 3, r, new_key)
    assert other["file"] != _entry(doc)["file"] and same["file"] == _entry(doc)["file"]
    assert cache.lookup(root, "Obj", 3, key=key)[1] == "hit"  # the manifest is not replaced yet
    cache.discard(root, 3, [same["file"], other["file"]])  # the frame failed
    assert cache.lookup(root, "Obj", 3, key=key)[1] == "hit"
    assert not os.path.exists(os.path.join(root, other["file"]))
    # A replaced manifest drops the files it no longer names.
    other = cache.write_object(root, "Obj", 3, r, new_key)
    cache.write_manifest(root, 3, {"Obj": other})
    cache.prune(root, 3)
    assert cache.lookup(root, "Obj", 3, key=new_key)[1] == "hit"
    assert cache.object_files(root, "Obj", 3) == [other["file"]]


def test_stale_temporaries_are_removed_and_only_those(cache, tmp_path):
    root = str(tmp_path)
    good_cache(cache, root)
    files = cache.files
    folder = os.path.join(root, "frames")
    sub = os.path.join(root, "objects", os.listdir(os.path.join(root, "objects"))[0])
    host = files.host_tag()
    dead = 2 ** 22 + 12345  # above Linux's default pid_max (4194304 is the hard limit): never alive
    names = {
        "dead writer": os.path.join(folder, f".tmp-{host}.{dead}-abc.part"),
        "old, no owner": os.path.join(sub, ".tmp-x1y2z3.part"),
        "live writer": os.path.join(folder, f".tmp-{host}.{os.getpid()}-abc.part"),
        "new, no owner": os.path.join(sub, ".tmp-q9w8.part"),
        "another host, new": os.path.join(folder, ".tmp-elsewhere.1-abc.part"),
        "not ours": os.path.join(folder, "notes.part"),
        "a manifest-like name": os.path.join(folder, ".tmp-notes.txt"),
    }
    for p in names.values():
        with open(p, "wb") as f:
            f.write(b"x")
    old = time.time() - 2 * files.STALE_AGE_S
    os.utime(names["old, no owner"], (old, old))
    link_target = tmp_path / "precious.part"
    link_target.write_bytes(b"keep")
    link = os.path.join(folder, f".tmp-{host}.{dead}-lnk.part")
    os.symlink(str(link_target), link)
    removed = cache.clean_temporaries(root)
    assert sorted(removed) == sorted([names["dead writer"], names["old, no owner"]])
    for k in ("live writer", "new, no owner", "another host, new", "not ours", "a manifest-like name"):
        assert os.path.exists(names[k]), k
    assert os.path.islink(link) and link_target.read_bytes() == b"keep"  # a link is never ours
    assert cache.lookup(root, "Obj", 3)[1] == "hit"


def test_atomic_write_names_its_temporary_file_by_host_and_process(cache, tmp_path):
    seen = []

    def write(f):
        seen.extend(os.listdir(tmp_path))  # the temporary file, the only one there
        f.write(b"1")

    cache.files.atomic_write(str(tmp_path / "x.bin"), write)
    assert len(seen) == 1 and cache.files.temporary_owner(seen[0]) == (cache.files.host_tag(), os.getpid())
