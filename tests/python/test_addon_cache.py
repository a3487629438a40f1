"""The cache file format (addon/cache.py) without Blender: a frame is cached only with its
manifest, stale / topology / corrupt entries are told apart, writes are atomic, an unwritable folder
is reported. Playback inside Blender is tests/blender/test_cache.py's."""
import os

import numpy as np
import pytest

import _addon


@pytest.fixture(scope="module")
def cache():
    return _addon.module("cache", with_engine=False)


def test_files_without_their_manifest_or_damaged_are_not_a_cache(cache, tmp_path):
    root = str(tmp_path)
    r = np.random.default_rng(1).random((50, 3)).astype(np.float32)
    key = cache.input_hash(np.zeros((50, 3)), np.zeros((1, 3), int), {"s": 1})
    entry = cache.write_object(root, "Obj", 9, r, key)
    assert cache.lookup(root, "Obj", 9, key=key) == (None, "missing")  # no manifest yet
    cache.write_manifest(root, 9, {"Obj": entry})
    got, status = cache.lookup(root, "Obj", 9, key=key, num_points=50)
    assert status == "hit" and np.array_equal(got, r)
    assert cache.lookup(root, "Obj", 9, key="other")[1] == "stale"
    assert cache.lookup(root, "Obj", 9, key=key, num_points=49)[1] == "topology"
    path = os.path.join(root, entry["file"])
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)
    assert cache.lookup(root, "Obj", 9, key=key)[1] == "corrupt"
    cache.clear(root)
    assert cache.cached_frames(root) == [] and not os.path.exists(path)


def test_write_is_atomic_when_the_writer_fails(cache, tmp_path):
    root = str(tmp_path)
    with pytest.raises(ValueError):
        cache.write_object(root, "Obj", 1, np.array([[np.nan, 0, 0]], np.float32), "k")
    with pytest.raises(ZeroDivisionError):
        cache.files.atomic_write(os.path.join(root, "x.bin"), lambda f: (f.write(b"half"), 1 / 0))
    assert [n for _, _, fs in os.walk(root) for n in fs] == []


def test_unwritable_cache_folder_is_reported(cache, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(cache.CacheError):
        cache.check_writable(str(blocker))
    with pytest.raises(cache.CacheError):
        cache.check_writable(str(blocker / "sub"))
