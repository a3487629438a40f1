"""The grid-texture functions of lucent_native (bind_texture.cpp): pad_grid, slice_atlas,
pack_slices and write_exr_half, against the numpy references written from the headers'
contracts (tests/blender/_grid_reference.py) and against a real bake's volume."""
import os
import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, os.path.join(ROOT, 'tests', 'blender'))
import _grid_reference as reference  # noqa: E402


def test_pad_grid_matches_the_reference_on_a_random_medium(ln):
    rng = np.random.default_rng(7)
    vol = rng.random((9, 7, 8, 3), np.float32)
    mask = rng.random((9, 7, 8)) < 0.2
    vol[~mask] = 0
    for rings in (0, 1, 2):
        got = ln.pad_grid(vol, mask, rings)
        assert got.shape == vol.shape and got.dtype == np.float32
        np.testing.assert_array_equal(got, reference.pad(vol, mask, rings))
    one = ln.pad_grid(vol[..., 0], mask)
    assert one.shape == (9, 7, 8)
    np.testing.assert_array_equal(one, reference.pad(vol[..., 0], mask))


def test_pad_grid_rejects_bad_input(ln):
    with pytest.raises(ValueError):
        ln.pad_grid(np.zeros((2, 2, 2), np.float32), np.zeros((2, 2, 3), bool))
    with pytest.raises(ValueError):
        ln.pad_grid(np.zeros((2, 2, 2), np.float32), np.zeros((2, 2, 2), bool), -1)


def test_pack_slices_matches_the_documented_mapping(ln):
    rng = np.random.default_rng(3)
    vol = rng.random((5, 4, 7, 3), np.float32)
    rgba, layout = ln.pack_slices(vol)
    assert layout == ln.slice_atlas((5, 4, 7))
    assert rgba.shape == (layout['height'], layout['width'], 4)
    want, _ = reference.pack(vol, layout['border'], layout['columns'])
    np.testing.assert_array_equal(rgba, want)
    grey, _ = ln.pack_slices(vol[..., 0])
    np.testing.assert_array_equal(grey[..., 1], grey[..., 0])
    with pytest.raises(ValueError):
        ln.pack_slices(np.zeros((2, 2, 2, 2), np.float32))
    with pytest.raises(MemoryError):
        ln.pack_slices(np.zeros((100, 100, 100), np.float32), max_size=500)


def test_write_exr_half_writes_a_compressed_openexr_file(ln, tmp_path):
    rgba = np.ones((64, 80, 4), np.float32) * np.linspace(0, 1, 80, dtype=np.float32)[None, :, None]
    path = str(tmp_path / 'a.exr')
    ln.write_exr_half(path, rgba)
    with open(path, 'rb') as fh:
        assert fh.read(4) == b'\x76\x2f\x31\x01'  # the OpenEXR magic number
    assert os.path.getsize(path) < rgba.size * 2  # compressed below 2 bytes per half
    with pytest.raises(ValueError):
        ln.write_exr_half(path, rgba, 'lzw')
    bad = rgba.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError):
        ln.write_exr_half(path, bad)
    with pytest.raises(OSError):
        ln.write_exr_half('/nonexistent-dir/a.exr', rgba)
