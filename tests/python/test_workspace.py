"""ln.BakeWorkspace (issue 16): kept between bakes of one object, reused frame to frame with results
bit-identical to a fresh bake, and given back on a resolution change, on release() and past its cap."""
import os

import numpy as np
import pytest

from conftest import bake_kw

SUN = [{'type': 'SUN', 'direction': (0.0, 1.0, 0.0), 'strength': 5.0, 'color': (1, 1, 1)}]


@pytest.fixture(scope='module')
def bunny(mesh_dir, read_ply):
    V, F = read_ply(os.path.join(mesh_dir, 'bunny.ply'))
    ext = float((V.max(0) - V.min(0)).max())
    return V, F, {'sigma_t': (20.0 / ext, 40.0 / ext, 80.0 / ext), 'ior': 1.4}


def _bake(ln, bunny, ws, resolution=32, shift=0.0, **kw):
    V, F, medium = bunny
    return bake_kw(ln, V + np.float32(shift), F, SUN, medium, resolution=resolution, return_volume=True,
                   workspace=ws, **kw)


def _same(a, b):
    for key in ('radiance', 'volume', 'paths'):
        assert a[key].tobytes() == b[key].tobytes(), key


def test_reused_across_frames_and_bit_identical(ln, bunny):
    ws = ln.BakeWorkspace()
    fresh = _bake(ln, bunny, None)
    fresh_moved = _bake(ln, bunny, None, shift=0.013)
    _same(_bake(ln, bunny, ws), fresh)
    maps = ws.maps
    assert maps > 0 and ws.bytes > 0
    # A moved mesh (another frame of an animation) reuses the buffers the first frame filled.
    _same(_bake(ln, bunny, ws, shift=0.013), fresh_moved)
    _same(_bake(ln, bunny, ws), fresh)
    assert ws.maps == maps, 'a frame of the same size mapped new buffers'
    assert ws.bakes == 3 and ws.releases == 0


def test_two_threads_and_one_give_the_same_bits_with_a_workspace(ln, bunny):
    ws = ln.BakeWorkspace()
    _same(_bake(ln, bunny, ws, threads=2), _bake(ln, bunny, ws, threads=1))


def test_released_on_a_resolution_change_and_on_release(ln, bunny):
    ws = ln.BakeWorkspace()
    _bake(ln, bunny, ws, resolution=32)
    small = ws.bytes
    r = _bake(ln, bunny, ws, resolution=48)
    assert ws.releases == 1 and ws.bytes > small
    _same(r, _bake(ln, bunny, None, resolution=48))
    ws.release()
    assert ws.bytes == 0 and ws.releases == 2


def test_cap_gives_memory_back_after_each_bake(ln, bunny):
    ws = ln.BakeWorkspace(cap_bytes=1)
    _same(_bake(ln, bunny, ws), _bake(ln, bunny, None))
    assert ws.bytes == 0


def test_bad_workspace_and_cap_are_value_errors(ln, bunny):
    with pytest.raises(ValueError, match='workspace must be a lucent_native.BakeWorkspace'):
        _bake(ln, bunny, object())
    with pytest.raises(ValueError, match='cap_bytes'):
        ln.BakeWorkspace(cap_bytes=-1)
