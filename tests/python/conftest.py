"""Shared fixtures for the module tests.

ln: the lucent_native module, imported from $LUCENT_BUILD/native (what `make build` makes) or from
$LUCENT_BUILD itself (a private CMake build directory such as build/<name>). LUCENT_BUILD defaults to
build. mesh_dir: a folder with the real meshes of tests/data/meshes (xz-compressed in the repository,
unpacked once per session), so a fresh clone needs nothing beside it. read_ply (also the fixture `ply`): path ->
(V float32 (N,3), F int32 (T,3)). ROOT and _native_dir() are imported by some test modules.
"""
import glob
import importlib
import lzma
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _native_dir():
    """The directory that holds lucent_native*.so."""
    build = os.environ.get('LUCENT_BUILD', 'build')
    if not os.path.isabs(build):
        build = os.path.join(ROOT, build)
    for d in (os.path.join(build, 'native'), build):
        if glob.glob(os.path.join(d, 'lucent_native*.so')):
            return d
    raise RuntimeError(f'lucent_native is not built under {build} (looked in {build}/native and {build})')


@pytest.fixture(scope='session')
def ln():
    d = _native_dir()
    if d not in sys.path:
        sys.path.insert(0, d)
    return importlib.import_module('lucent_native')


MESH_DATA = os.path.join(ROOT, 'tests', 'data', 'meshes')


@pytest.fixture(scope='session')
def mesh_dir(tmp_path_factory):
    packed = sorted(glob.glob(os.path.join(MESH_DATA, '*.ply.xz')))
    if not packed:
        raise RuntimeError(f'no test meshes in {MESH_DATA}')
    d = tmp_path_factory.mktemp('meshes')
    for p in packed:
        with lzma.open(p) as src:
            (d / os.path.basename(p)[:-3]).write_bytes(src.read())
    return str(d)


def read_ply(path):
    """Binary little-endian PLY with float x y z and uchar-count int faces (the shared meshes)."""
    with open(path, 'rb') as f:
        header = b''
        while not header.endswith(b'end_header\n'):
            c = f.read(1)
            if not c:
                raise ValueError(f'{path}: no end_header')
            header += c
        lines = header.decode('ascii').split('\n')
        nv = int(next(l for l in lines if l.startswith('element vertex')).split()[-1])
        nf = int(next(l for l in lines if l.startswith('element face')).split()[-1])
        V = np.frombuffer(f.read(nv * 12), dtype='<f4').reshape(-1, 3)
        R = np.frombuffer(f.read(nf * 13), dtype=[('n', 'u1'), ('i', '<i4', (3,))])
    if not (R['n'] == 3).all():
        raise ValueError(f'{path}: only triangles are supported')
    return V.astype(np.float32), R['i'].astype(np.int32)


@pytest.fixture(scope='session', name='read_ply')
def read_ply_fixture():
    return read_ply


@pytest.fixture(scope='session')
def ply():
    return read_ply


# Many module tests, and the benchmarks (bench/engine_calls.py), bake from plain dicts and keyword
# settings, as they were written before issue 9 made bake take typed settings. bake_kw keeps those
# call sites and their assertions: it builds ln.Light / ln.Medium / ln.BakeParams from the dicts and
# keywords (leaving out the 'name' key that the add-on's light dicts carry), with the defaults those
# tests were written against (model PAPER, connectivity 26), and gives a density on a grid of its own
# (density, density_origin, density_voxel_size) as a WORLD_GRID MediumSource (sample (i,j,k) at that
# grid's voxel centre, 1 outside it).
_OLD_DEFAULTS = {'model': 'paper', 'connectivity': 26}


def density_source(ln, density, origin, voxel_size, **kw):
    h = float(voxel_size)
    M = np.diag([h, h, h, 1.0])
    M[:3, 3] = np.asarray(origin, np.float64).reshape(3) + 0.5 * h
    return ln.MediumSource(kind='WORLD_GRID', data=density, index_to_world=M, **kw)


def bake_kw(ln, vertices, triangles, lights, media=None, *, points=None, triangle_media=None, density=None,
            density_origin=None, density_voxel_size=None, medium=None, progress=None, workspace=None, **settings):
    def typed(cls, x):
        return x if isinstance(x, cls) else cls(**{k: v for k, v in x.items() if k != 'name'})

    lights = [typed(ln.Light, light) for light in lights]
    if media is None:
        media = [ln.Medium()]
    elif isinstance(media, (dict, ln.Medium)):
        media = [media]
    media = [typed(ln.Medium, m) for m in media]
    if settings.get('voxel_size') is None:
        settings.pop('voxel_size', None)
    params = ln.BakeParams(**dict(_OLD_DEFAULTS, **settings))
    if density is not None:
        medium = density_source(ln, density, density_origin, density_voxel_size)
    return ln.bake(vertices, triangles, lights, media, params, points=points, triangle_media=triangle_media,
                   medium=medium, progress=progress, workspace=workspace)
