"""Structured inputs for every public function of lucent_native and every file reader (issue 17).

One table, GENERATORS: name -> function(rng, ctx) returning a Call (the function to run and its
arguments). Every input is drawn from numpy's Generator alone, so (seed, index) reproduces it.
The values are hostile on purpose: NaN, Inf, denormals, 1e+-30 scales, degenerate triangles, bad
indices, wrong dtypes and shapes, non-contiguous and empty arrays, huge resolutions, bad dicts,
hostile callbacks (raise, return a non-bool, cancel, re-enter) and truncated or bit-flipped files.

The bake entry follows docs/contract.md: with ln.BakeParams bound it calls the typed signature
bake(vertices, triangles, lights, media, params, points=, triangle_media=, medium=, progress=),
otherwise the keyword one it replaces. Only that adapter knows the difference.
"""
import os

import numpy as np


class FuzzCallbackError(Exception):
    """What a hostile callback raises: it must come back to the caller as itself."""


class Call:
    def __init__(self, name, fn, args=(), kwargs=None, note=''):
        self.name, self.fn, self.args, self.kwargs, self.note = name, fn, tuple(args), dict(kwargs or {}), note

    def describe(self, limit=4000):
        def show(v):
            if isinstance(v, np.ndarray):
                head = np.array2string(v.ravel()[:12], precision=4, threshold=12)
                return (f'ndarray(shape={v.shape}, dtype={v.dtype}, contiguous={v.flags.c_contiguous}, '
                        f'first={head})')
            if callable(v):
                return f'<callback {getattr(v, "__name__", type(v).__name__)}>'
            r = repr(v)
            return r if len(r) < 300 else r[:300] + '...'
        parts = [show(a) for a in self.args] + [f'{k}={show(v)}' for k, v in self.kwargs.items()]
        text = f'{self.name}({", ".join(parts)})' + (f'  # {self.note}' if self.note else '')
        return text[:limit]


# ---------------------------------------------------------------------------------------------
# Scalars and arrays.
SPECIAL = [np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, 1e-310, 1e-30, -1e-30, 1e30, -1e30, 1e308, 1.0, -1.0,
           0.5, 2.0, 1e-6, 3.4e38]


def number(rng, lo=-4.0, hi=4.0):
    """A float: usually ordinary, one time in three special."""
    if rng.random() < 0.35:
        return float(SPECIAL[rng.integers(len(SPECIAL))])
    return float(rng.uniform(lo, hi))


def any_value(rng):
    """Something that is the wrong kind of thing about half the time."""
    k = rng.integers(12)
    return [None, 'x', b'\x00', [], {}, (1, 2), object(), True, -1, 2**70, np.float64(np.nan),
            np.zeros((2, 2))][k]


def positive(rng, typical=0.05):
    r = rng.random()
    if r < 0.7:
        return float(typical * rng.uniform(0.3, 3.0))
    return number(rng)


def integer(rng, typical=(4, 32)):
    r = rng.random()
    if r < 0.75:
        return int(rng.integers(*typical))
    return int([0, -1, 1, 2, 3, 2**31 - 1, -2**31, 2**31, 2**40, 10**6, 4096, 2049][rng.integers(12)])


def mangle(rng, a, allow_dtype=True):
    """The same data in a hostile layout: other dtype, non-contiguous, Fortran order, NaN, etc."""
    r = rng.random()
    if r < 0.45:
        return a
    if r < 0.55 and allow_dtype:
        dt = [np.float64, np.float16, np.int64, np.int8, np.uint32, np.bool_, np.complex64, object, 'U3'][
            rng.integers(9)]
        try:
            return a.astype(dt)
        except (ValueError, TypeError, OverflowError):
            return a
    if r < 0.62:
        big = np.repeat(a, 2, axis=0) if a.ndim else a
        return big[::2] if a.ndim else a  # a strided view of the same values
    if r < 0.68:
        return np.asfortranarray(a)
    if r < 0.74:
        return a.reshape(-1) if a.size else a  # wrong shape
    if r < 0.79:
        return a[:0]  # empty
    if r < 0.84:
        return a[None]  # one more axis
    if r < 0.92 and a.dtype.kind == 'f' and a.size:
        b = a.copy()
        idx = rng.integers(b.size, size=max(1, b.size // 50))
        b.ravel()[idx] = [number(rng) for _ in idx]
        return b
    if r < 0.96:
        return a.tolist()  # a list instead of an array
    return any_value(rng)


def mesh(rng):
    """(vertices (V,3) float32, triangles (T,3) int32): a box, a sphere-ish blob, a single or
    degenerate triangle, or one with bad indices; scaled by 1e-30..1e30 now and then."""
    kind = rng.integers(8)
    if kind <= 2:
        lo, hi = np.zeros(3), np.ones(3)
        c = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], np.float32)
        v = (lo + c * (hi - lo)).astype(np.float32)
        t = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                      [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], np.int32)
        if kind == 1:
            t = t[:-2]  # open
        if kind == 2:
            v = v + rng.normal(0, 0.02, v.shape).astype(np.float32)
    elif kind == 3:
        n = int(rng.integers(1, 40))
        v = rng.normal(0, 1, (n, 3)).astype(np.float32)
        t = rng.integers(0, n, (int(rng.integers(1, 60)), 3)).astype(np.int32)
    elif kind == 4:
        v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
        t = np.array([[0, 1, 2]], np.int32)
    elif kind == 5:  # degenerate: collinear, repeated vertices, zero area
        v = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [0, 0, 0]], np.float32)
        t = np.array([[0, 1, 2], [0, 0, 0], [3, 0, 1]], np.int32)
    elif kind == 6:  # an icosahedron-ish closed blob
        phi = (1 + 5 ** 0.5) / 2
        v = np.array([[-1, phi, 0], [1, phi, 0], [-1, -phi, 0], [1, -phi, 0], [0, -1, phi], [0, 1, phi],
                      [0, -1, -phi], [0, 1, -phi], [phi, 0, -1], [phi, 0, 1], [-phi, 0, -1], [-phi, 0, 1]],
                     np.float32) * 0.5
        t = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                      [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                      [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], np.int32)
    else:  # empty
        v = np.zeros((0, 3), np.float32)
        t = np.zeros((0, 3), np.int32)
    r = rng.random()
    if r < 0.08:
        v = v * np.float32([1e-30, 1e-20, 1e20, 1e30][rng.integers(4)])
    elif r < 0.12:
        v = v + np.float32([1e6, 1e30, -3e38][rng.integers(3)])
    if rng.random() < 0.08 and t.size:
        t = t.copy()
        t.ravel()[rng.integers(t.size)] = [-1, len(v), 2**31 - 1, -2**31][rng.integers(4)]
    if rng.random() < 0.06 and v.size:
        v = v.copy()
        v.ravel()[rng.integers(v.size)] = [np.nan, np.inf, -np.inf][rng.integers(3)]
    return mangle(rng, v), mangle(rng, t)


def dims(rng, small=(1, 12)):
    if rng.random() < 0.9:
        return tuple(int(x) for x in rng.integers(*small, size=3))
    return tuple(integer(rng) for _ in range(3))


def field(rng, d, channels=None):
    shape = d + ((channels,) if channels and channels > 1 else ())
    a = rng.uniform(0, 5, shape).astype(np.float32)
    return mangle(rng, a)


def origin(rng):
    if rng.random() < 0.8:
        return np.array([number(rng, -1, 0) if rng.random() < 0.1 else float(rng.uniform(-1, 0))
                         for _ in range(3)])
    return mangle(rng, np.array([number(rng) for _ in range(3)]))


def light(rng):
    d = {'type': ['SUN', 'POINT', 'SPOT', 'AREA', 'sun', 'LASER', 7][rng.integers(7) if rng.random() < 0.2 else
                                                                   rng.integers(4)]}
    keys = ['position', 'direction', 'color', 'strength', 'spot_angle', 'spot_blend', 'area_u', 'area_v',
            'area_samples', 'name']
    for k in keys:
        if rng.random() < 0.6:
            if k in ('position', 'direction', 'color', 'area_u', 'area_v'):
                base = {'position': [0.5, 0.5, 3.0], 'direction': [0, 0, -1], 'color': [1, 1, 1]}.get(k, [0.2, 0, 0])
                d[k] = mangle(rng, np.array(base, np.float64)) if rng.random() < 0.3 else base
            elif k == 'area_samples':
                d[k] = integer(rng, (1, 4)) if rng.random() < 0.8 else any_value(rng)
            elif k == 'name':
                d[k] = 'fuzz'
            else:
                d[k] = (float(rng.uniform(0.1, 3)) if rng.random() < 0.7 else
                        (number(rng) if rng.random() < 0.6 else any_value(rng)))
    if rng.random() < 0.05:
        d['bogus_key'] = 1
    if rng.random() < 0.03:
        return any_value(rng)
    return d


def medium(rng):
    d = {}
    for k in ('sigma_t', 'albedo', 'anisotropy', 'ior', 'name'):
        if rng.random() < 0.6:
            if k == 'sigma_t':
                d[k] = [float(rng.uniform(1, 200))] * 3 if rng.random() < 0.7 else mangle(rng, np.array(
                    [number(rng, 0, 100)] * int(rng.integers(1, 5))))
            elif k == 'albedo':
                d[k] = float(rng.uniform(0, 1)) if rng.random() < 0.7 else (number(rng) if rng.random() < 0.5
                                                                           else any_value(rng))
            elif k == 'name':
                d[k] = 'm'
            else:
                d[k] = (float(rng.uniform(1.0, 1.8)) if k == 'ior' else float(rng.uniform(-0.5, 0.5))) \
                    if rng.random() < 0.7 else (number(rng) if rng.random() < 0.5 else any_value(rng))
    if rng.random() < 0.2:
        d['diffuse_entry'] = bool(rng.random() < 0.5) if rng.random() < 0.8 else any_value(rng)
    if rng.random() < 0.04:
        d['sigma'] = 3
    if rng.random() < 0.03:
        return any_value(rng)
    return d


# ---------------------------------------------------------------------------------------------
# Callbacks: the progress argument of every long function.
def callback(rng, ctx, reenter=None):
    k = rng.integers(10)
    if k <= 3:
        return None
    if k == 4:
        def ok(f):
            return False
        return ok
    if k == 5:
        left = [int(rng.integers(0, 4))]  # calls before it cancels

        def cancel(f):
            left[0] -= 1
            return left[0] < 0
        return cancel
    if k == 6:
        left = [int(rng.integers(0, 3))]  # calls before it raises

        def raises(f):
            left[0] -= 1
            if left[0] < 0:
                raise FuzzCallbackError('hostile callback raised')
            return False
        return raises
    if k == 7:
        bad = [np.array([1, 2]), 'yes', object(), 2.5, float('nan'), [None]][rng.integers(6)]

        def non_bool(f, _bad=bad):
            return _bad
        return non_bool
    if k == 8 and reenter is not None:
        depth = [0]

        def reenters(f):
            if depth[0] < 2:
                depth[0] += 1
                try:
                    reenter()
                finally:
                    depth[0] -= 1
            return False
        return reenters

    def slow_then_ok(f):
        return None
    return slow_then_ok


# ---------------------------------------------------------------------------------------------
# Files: written fresh by the worker in ctx.tmp, then damaged.
def damage(rng, data):
    b = bytearray(data)
    k = rng.integers(7)
    if not b:
        return bytes(b)
    if k == 0:
        return bytes(b[:int(rng.integers(0, len(b)))])  # truncated
    if k == 1:
        for _ in range(int(rng.integers(1, 8))):
            i = int(rng.integers(len(b)))
            b[i] ^= 1 << int(rng.integers(8))
        return bytes(b)
    if k == 2:  # an int64 field overwritten (sizes and counts: the unzipFromStream reproducer)
        i = int(rng.integers(max(1, len(b) - 8)))
        v = int([-3206, -1, 2**62, 2**31, -2**40, 0, 1 << 20][rng.integers(7)])
        b[i:i + 8] = v.to_bytes(8, 'little', signed=True)
        return bytes(b)
    if k == 3:
        i = int(rng.integers(len(b)))
        n = int(rng.integers(1, 64))
        b[i:i + n] = bytes(n)
        return bytes(b)
    if k == 4:
        i = int(rng.integers(len(b)))
        return bytes(b[:i] + b[i:][::-1])
    if k == 5:
        return bytes(rng.integers(0, 256, len(b), dtype=np.uint8))
    i = int(rng.integers(len(b)))
    return bytes(b[:i] + b[i:i + 1] * int(rng.integers(2, 5000)) + b[i:])


class Context:
    """Per-worker state: a temp folder and base files made once by the module itself."""

    def __init__(self, ln, tmp):
        self.ln, self.tmp = ln, tmp
        self._bases = None
        self.counter = 0

    def path(self, ext):
        self.counter += 1
        return os.path.join(self.tmp, f'in{self.counter % 8}.{ext}')

    def cache_module(self):
        """addon/cache.py as the farm imports it: from the add-on folder, outside the package (its
        sibling modules, such as files.py, on sys.path). Loaded once per worker."""
        if getattr(self, '_cache', None) is None:
            import importlib
            import sys
            addon = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'addon')
            if addon not in sys.path:
                sys.path.insert(0, addon)
            self._cache = importlib.import_module('cache')
        return self._cache

    def vdb_bases(self):
        if self._bases is None:
            self._bases = []
            g = np.linspace(0, 3, 6 * 5 * 4, dtype=np.float32).reshape(6, 5, 4)
            for i, grids in enumerate(({'density': g}, {'density': g, 'color': np.stack([g, g, g], -1)},
                                       {'temperature': g[:2, :2, :2]})):
                p = os.path.join(self.tmp, f'base{i}.vdb')
                self.ln.write_vdb(p, grids, (0.0, 0.0, 0.0), 0.1)
                with open(p, 'rb') as f:
                    self._bases.append(f.read())
        return self._bases


# ---------------------------------------------------------------------------------------------
# One generator per public function.
def g_voxelize(rng, ctx):
    ln = ctx.ln
    v, t = mesh(rng)
    kw = {}
    if rng.random() < 0.8:
        kw['resolution'] = integer(rng, (4, 40)) if rng.random() < 0.85 else int(
            [2049, 10**5, 2**31 - 1, -5, 3, 0][rng.integers(6)])
    if rng.random() < 0.2:
        kw['voxel_size'] = positive(rng, 0.05) if rng.random() < 0.7 else any_value(rng)
    if rng.random() < 0.2:
        kw['margin'] = number(rng, 0, 3)
    if rng.random() < 0.3:
        kw['inside'] = ['auto', 'parity', 'winding', 'vote', 'VOTE', ''][rng.integers(6)]
    if rng.random() < 0.2:
        kw['memory_budget'] = [1e30, 1.0, 0.0, -1.0, np.nan, 1e6, 2**63, 5e-324][rng.integers(8)]
    kw['progress'] = callback(rng, ctx, lambda: ln.voxelize(v, t, resolution=8))
    return Call('voxelize', ln.voxelize, (v, t), kw)


def g_shortest_paths(rng, ctx):
    ln = ctx.ln
    d = dims(rng, (1, 14))
    c = int(rng.choice([1, 1, 3, 2])) if rng.random() < 0.9 else integer(rng)
    ok = all(1 <= x <= 64 for x in d) and 1 <= c <= 16
    sigma = field(rng, d, c) if ok else rng.random(3).astype(np.float32)
    seeds = np.full(d + ((c,) if c > 1 else ()), np.inf, np.float32) if ok else np.zeros(3, np.float32)
    if ok and seeds.size:
        seeds.ravel()[rng.integers(seeds.size, size=3)] = rng.uniform(-1, 1, 3)
        seeds = mangle(rng, seeds)
    kw = {}
    if rng.random() < 0.3:
        kw['connectivity'] = [6, 18, 26, 0, 7, -26][rng.integers(6)]
    if rng.random() < 0.2 and ok:
        kw['mask'] = mangle(rng, rng.random(d) < 0.8)
    if rng.random() < 0.2:
        kw['cutoff'] = number(rng, 0, 10)
    if rng.random() < 0.1:
        kw['backend'] = ['cpu', 'gpu', 'GPU', 'tpu'][rng.integers(4)] if rng.random() < 0.3 else 'cpu'
    if rng.random() < 0.2:
        kw['threads'] = [0, 1, 2, 40000, 100000, -1, 2**31 - 1][rng.integers(7)]
    small = (np.ones((20, 20, 20), np.float32), np.where(np.arange(8000).reshape(20, 20, 20) == 0, 0, np.inf)
             .astype(np.float32))
    kw['progress'] = callback(rng, ctx, lambda: ln.shortest_paths(small[0], small[1], 0.1))
    return Call('shortest_paths', ln.shortest_paths, (sigma, seeds, positive(rng, 0.05)), kw)


def g_fresnel(rng, ctx):
    if rng.random() < 0.5:
        return Call('fresnel_transmittance', ctx.ln.fresnel_transmittance, (number(rng, 1, 2), number(rng, 0, 1)))
    return Call('diffuse_transmittance', ctx.ln.diffuse_transmittance,
                (number(rng, 1, 2) if rng.random() < 0.9 else any_value(rng),))


def g_sample_points(rng, ctx):
    d = dims(rng, (1, 10))
    ok = all(1 <= x <= 64 for x in d)
    c = int(rng.choice([1, 3]))
    f = field(rng, d, c) if ok else np.zeros(3, np.float32)
    valid = mangle(rng, rng.random(d) < 0.7) if ok else np.zeros(3, bool)
    pts = mangle(rng, rng.uniform(-1, 1, (int(rng.integers(0, 50)), 3)).astype(np.float32))
    return Call('sample_points', ctx.ln.sample_points, (f, valid, origin(rng), positive(rng, 0.2), pts))


def g_render_rsm(rng, ctx):
    v, t = mesh(rng)
    return Call('render_rsm', ctx.ln.render_rsm,
                (v, t, light(rng), origin(rng), positive(rng, 0.1), dims(rng, (1, 16))),
                {'factor': integer(rng, (1, 4))} if rng.random() < 0.5 else {})


def g_render_rsm_batch(rng, ctx):
    v, t = mesh(rng)
    lights = [light(rng) for _ in range(int(rng.integers(0, 5)))]
    if rng.random() < 0.1:
        lights = any_value(rng)  # not a list of lights
    kw = {}
    if rng.random() < 0.5:
        kw['factor'] = integer(rng, (1, 4))
    if rng.random() < 0.3:
        kw['threads'] = integer(rng, (0, 4))
    return Call('render_rsm_batch', ctx.ln.render_rsm_batch,
                (v, t, lights, origin(rng), positive(rng, 0.1), dims(rng, (1, 16))), kw)


def _rgb(rng):
    return [float(x) for x in rng.uniform(0, 1, 3)]


def g_bake(rng, ctx):
    ln = ctx.ln
    v, t = mesh(rng)
    lights = [light(rng) for _ in range(int(rng.integers(0, 3)))] if rng.random() < 0.95 else any_value(rng)
    media = [medium(rng) for _ in range(int(rng.integers(1, 3)))] if rng.random() < 0.9 else any_value(rng)
    kw = {}
    if rng.random() < 0.15:
        kw['points'] = [np.zeros((0, 3), np.float32), np.zeros((0, 3)), mangle(rng, np.zeros((5, 3))),
                        np.ones((2, 4), np.float32), (0, 3)][rng.integers(5)]
    if rng.random() < 0.1:
        tt = np.asarray(t) if isinstance(t, np.ndarray) else np.zeros((0, 3))
        kw['triangle_media'] = mangle(rng, rng.integers(-1, 3, len(tt)).astype(np.int32))
    settings = {}
    if rng.random() < 0.9:
        settings['resolution'] = integer(rng, (4, 24)) if rng.random() < 0.9 else int(
            [2049, 1025, 10**6, 0, -4][rng.integers(5)])
    if rng.random() < 0.15:
        settings['rsm_factor'] = integer(rng, (1, 3))
    if rng.random() < 0.15:
        settings['connectivity'] = [6, 18, 26, 5][rng.integers(4)]
    if rng.random() < 0.1:
        settings['channels'] = [1, 3, 2, 0][rng.integers(4)]
    if rng.random() < 0.1:
        settings['cutoff'] = number(rng, 0, 20)
    if rng.random() < 0.1:
        settings['threads'] = [0, 1, 40000, 100000, -3][rng.integers(5)]
    if rng.random() < 0.1:
        settings['memory_budget'] = [1e30, 1e3, -1.0, np.nan, 2.0**64][rng.integers(5)]
    if rng.random() < 0.1:
        settings['return_volume'] = bool(rng.random() < 0.5)
    if rng.random() < 0.08:
        settings['model'] = ['paper', 'calibrated', 'CALIBRATED', 'diffusion'][rng.integers(4)]
    progress = callback(rng, ctx, lambda: ln.voxelize(np.eye(3, dtype=np.float32), [[0, 1, 2]], resolution=4))
    if hasattr(ln, 'BakeParams'):  # the typed contract (docs/contract.md)
        if rng.random() < 0.25:
            kw['medium'] = medium_source(rng, ln, len(v) if hasattr(v, '__len__') else 8)
        return Call('bake', _bake_typed(ln), (v, t, lights, media, settings),
                    dict(kw, progress=progress), note='typed')
    if 'model' in settings:
        settings['model'] = str(settings['model']).lower() if rng.random() < 0.8 else settings['model']
    return Call('bake', ln.bake, (v, t, lights), dict(kw, media=media, progress=progress, **settings))


def medium_source_kwargs(rng, n_vertices):
    kind = ['NONE', 'WORLD_GRID', 'REST_FIELD', 'VERTEX_FIELD', 'world_grid', 7][
        rng.integers(6) if rng.random() < 0.15 else rng.integers(4)]
    kw = {'kind': kind}
    d = dims(rng, (1, 8))
    if rng.random() < 0.9 and all(1 <= x <= 64 for x in d):
        kw['data'] = field(rng, d, int(rng.choice([1, 3])))
    m = np.eye(4) * np.array([positive(rng, 0.2)] * 3 + [1.0])
    m[:3, 3] = rng.uniform(-1, 0, 3)
    if rng.random() < 0.15:
        m.ravel()[rng.integers(16)] = number(rng)
    if rng.random() < 0.9:
        kw['index_to_world'] = mangle(rng, m)
    if rng.random() < 0.5:
        kw['background'] = number(rng, 0, 1)
    if kind == 'REST_FIELD' or rng.random() < 0.1:
        kw['rest_vertices'] = mangle(rng, rng.uniform(0, 1, (n_vertices, 3)).astype(np.float32))
    if kind == 'VERTEX_FIELD' or rng.random() < 0.1:
        c = int(rng.choice([1, 3]))
        kw['values'] = mangle(rng, rng.uniform(0, 2, (n_vertices, c) if c > 1 else (n_vertices,)).astype(np.float32))
    if rng.random() < 0.3:
        kw['strength'] = number(rng, 0, 3)
    if rng.random() < 0.25:
        iv, it = mesh(rng)
        kw['inclusions'] = [(iv, it, [float(x) for x in rng.uniform(0, 3, 3)])] if rng.random() < 0.9 else \
            any_value(rng)
    if rng.random() < 0.03:
        kw['bogus'] = 1
    return kw


def medium_source(rng, ln, n_vertices):
    kw = medium_source_kwargs(rng, n_vertices)
    try:
        return ln.MediumSource(**kw)
    except Exception:  # a bad source is the constructor's test (g_types); here keep going with none
        return None


def g_types(rng, ctx):
    """The bound contract types' keyword constructors, with hostile keys and values."""
    ln = ctx.ln
    if not hasattr(ln, 'BakeParams'):
        return Call('calibrated_params', ln.calibrated_params)
    k = rng.integers(7)
    if k == 6 and hasattr(ln, 'Digest'):  # issue 16: the input hash, fed hostile buffers
        data = [b'', b'abc', np.arange(12, dtype=np.float32), np.arange(12, dtype=np.float32)[::2],
                np.zeros((3, 4), np.int32).T, 'text', None, 3.5, memoryview(b'xyz')][rng.integers(9)]
        return Call('Digest', lambda x: ln.Digest().update(x), (data,), {})
    if k == 4 and hasattr(ln, 'BakeWorkspace'):  # issue 16: its cap, hostile values included
        cap = [1.0, 2.0**31, 0.0, -1.0, np.nan, 2.0**70, 'x'][rng.integers(7)]
        return Call('BakeWorkspace', ln.BakeWorkspace, (), {'cap_bytes': cap} if rng.random() < 0.8 else {})
    if k == 5 and hasattr(ln, 'DiffusionState'):
        return Call('DiffusionState', ln.DiffusionState, (), {})
    if k == 0:
        d = light(rng)
        return Call('Light', ln.Light, (), d if isinstance(d, dict) else {'type': d})
    if k == 1:
        d = medium(rng)
        return Call('Medium', ln.Medium, (), d if isinstance(d, dict) else {'sigma_t': d})
    if k == 2:
        keys = {'resolution': lambda: integer(rng, (4, 64)), 'voxel_size': lambda: number(rng, 0, 1),
                'margin': lambda: number(rng, 0, 3), 'rsm_factor': lambda: integer(rng, (1, 17)),
                'connectivity': lambda: [6, 18, 26, 5][rng.integers(4)], 'cutoff': lambda: number(rng, 0, 9),
                'channels': lambda: [1, 3, 2][rng.integers(3)], 'model': lambda: ['paper', 'CALIBRATED', 'x'][
                    rng.integers(3)], 'backend': lambda: ['cpu', 'GPU', 'tpu'][rng.integers(3)],
                'return_volume': lambda: bool(rng.random() < 0.5), 'threads': lambda: integer(rng, (0, 3)),
                'memory_budget': lambda: [1e30, 1e9, 0.0, -1.0, np.nan, 2.0**64][rng.integers(6)]}
        kw = {}
        for name, make in keys.items():
            if rng.random() < 0.3:
                kw[name] = make() if rng.random() < 0.85 else any_value(rng)
        if rng.random() < 0.05:
            kw['resolutoin'] = 64
        return Call('BakeParams', ln.BakeParams, (), kw)
    return Call('MediumSource', ln.MediumSource, (), medium_source_kwargs(rng, int(rng.integers(1, 20))))


def _bake_typed(ln):
    def bake(v, t, lights, media, settings, **kw):
        params = ln.BakeParams(**settings)
        # Dicts become the bound types (their 'name' is the add-on's, not a Light keyword); one time
        # in ten a dict is passed as it is, which the typed signature must refuse by name.
        def typed(cls, x):
            if isinstance(x, dict) and (sum(len(str(k)) for k in x) + len(x)) % 10:
                return cls(**{k: v for k, v in x.items() if k != 'name'})
            return x
        if isinstance(lights, list):
            lights = [typed(ln.Light, x) for x in lights]
        if isinstance(media, list):
            media = [typed(ln.Medium, x) for x in media]
        return ln.bake(v, t, lights, media, params, **kw)
    bake.__name__ = 'bake'
    return bake


def _mask_grid(rng):
    d = dims(rng, (1, 10))
    ok = all(1 <= x <= 64 for x in d)
    return (mangle(rng, rng.random(d) < 0.7) if ok else np.zeros((2, 2), bool)), d


def g_material_coords(rng, ctx):
    v, t = mesh(rng)
    numeric = isinstance(v, np.ndarray) and v.dtype.kind in 'fiub'  # mangle may have made it strings
    rest = mangle(rng, np.asarray(v, dtype=np.float32) * 1.1) if numeric else v
    mask, _ = _mask_grid(rng)
    return Call('material_coords', ctx.ln.material_coords, (v, t, rest, origin(rng), positive(rng, 0.2), mask))


def g_carry_vertex_field(rng, ctx):
    v, t = mesh(rng)
    n = len(v) if hasattr(v, '__len__') else 3
    c = int(rng.choice([0, 1, 1, 3, 17])) if rng.random() < 0.95 else 1
    vals = mangle(rng, rng.uniform(0, 1, (n, c) if c != 1 else (n,)).astype(np.float32))
    mask, _ = _mask_grid(rng)
    kw = {'outside': number(rng, 0, 1)} if rng.random() < 0.3 else {}
    return Call('carry_vertex_field', ctx.ln.carry_vertex_field, (v, t, vals, origin(rng), positive(rng, 0.2), mask),
                kw)


def g_sample_grid(rng, ctx):
    d = dims(rng, (1, 10))
    ok = all(1 <= x <= 64 for x in d)
    data = field(rng, d, int(rng.choice([1, 3]))) if ok else np.zeros(2, np.float32)
    m = np.eye(4) * np.array([positive(rng, 0.1)] * 3 + [1.0])
    m[:3, 3] = rng.uniform(-1, 1, 3)
    if rng.random() < 0.2:
        m.ravel()[rng.integers(16)] = number(rng)
    pts = mangle(rng, rng.uniform(-1, 1, (int(rng.integers(0, 40)), 3)).astype(np.float32))
    kw = {'background': number(rng)} if rng.random() < 0.3 else {}
    return Call('sample_grid', ctx.ln.sample_grid, (data, mangle(rng, m), pts), kw)


def _vdb_file(rng, ctx):
    if rng.random() < 0.05:
        return [os.path.join(ctx.tmp, 'missing.vdb'), ctx.tmp, '', '\x00bad', '/proc/self/mem'][rng.integers(5)]
    base = ctx.vdb_bases()[rng.integers(len(ctx.vdb_bases()))]
    data = damage(rng, base) if rng.random() < 0.9 else base
    p = ctx.path('vdb')
    with open(p, 'wb') as f:
        f.write(data)
    return p


def g_list_vdb_grids(rng, ctx):
    return Call('list_vdb_grids', ctx.ln.list_vdb_grids, (_vdb_file(rng, ctx),))


def g_read_vdb(rng, ctx):
    kw = {}
    if rng.random() < 0.3:
        kw['name'] = ['density', 'color', 'temperature', 'nope', ''][rng.integers(5)]
    kw['max_bytes'] = [64e6, 64e6, 64e6, 1e30, 16.0, 0.0, -1.0, np.nan][rng.integers(8)]
    return Call('read_vdb', ctx.ln.read_vdb, (_vdb_file(rng, ctx),), kw)


def g_voxelize_on(rng, ctx):
    v, t = mesh(rng)
    shape = dims(rng, (1, 16)) if rng.random() < 0.9 else any_value(rng)
    kw = {}
    if rng.random() < 0.3:
        kw['inside'] = ['auto', 'parity', 'winding', 'vote', 'x'][rng.integers(5)]
    if rng.random() < 0.3:
        kw['require_closed'] = bool(rng.random() < 0.5)
    return Call('voxelize_on', ctx.ln.voxelize_on, (v, t, origin(rng), positive(rng, 0.1), shape), kw)


def g_write_vdb(rng, ctx):
    d = dims(rng, (1, 8))
    ok = all(1 <= x <= 64 for x in d)
    grids = {'density': field(rng, d, int(rng.choice([1, 3, 2])))} if ok else {'density': np.zeros(2)}
    if rng.random() < 0.1:
        grids = [{}, {'a': 'b'}, {1: np.zeros((2, 2, 2))}, any_value(rng)][rng.integers(4)]
    vs = positive(rng, 0.1) if rng.random() < 0.8 else [1e-30, 5e-324, 1e30, 0.0][rng.integers(4)]
    path = ctx.path('vdb') if rng.random() < 0.9 else [os.path.join(ctx.tmp, 'no', 'dir.vdb'), '', ctx.tmp][
        rng.integers(3)]
    return Call('write_vdb', ctx.ln.write_vdb, (path, grids, origin(rng), vs))


def g_write_exr(rng, ctx):
    h, w = int(rng.integers(0, 12)), int(rng.integers(0, 12))
    img = mangle(rng, rng.uniform(0, 2, (h, w, 4)).astype(np.float32))
    path = ctx.path('exr') if rng.random() < 0.9 else [os.path.join(ctx.tmp, 'no', 'x.exr'), '', ctx.tmp][
        rng.integers(3)]
    return Call('write_exr', ctx.ln.write_exr, (path, img))


def g_model(rng, ctx):
    ln = ctx.ln
    k = rng.integers(6)
    if k == 0:
        return Call('calibrated_edge_sigma', ln.calibrated_edge_sigma, (medium(rng),))
    if k == 1:
        return Call('calibrated_normalization', ln.calibrated_normalization, (medium(rng),))
    if k == 2:
        return Call('calibrated_params', ln.calibrated_params)
    if k == 3:
        media = [medium(rng) for _ in range(int(rng.integers(0, 3)))]
        return Call('auto_resolution', ln.auto_resolution, (number(rng, 0, 3), media),
                    {'mean_chord': number(rng, 0, 1), 'min_res': integer(rng, (4, 20)),
                     'max_res': integer(rng, (20, 300))})
    if k == 4:
        v, t = mesh(rng)
        return Call('mean_chord_length', ln.mean_chord_length, (v, t))
    return Call('display_cutoff', ln.display_cutoff, (number(rng, 0, 10), number(rng, 1, 2)),
                {'bits': integer(rng, (1, 16)), 'normalization': number(rng, 0, 2)})


def g_texture(rng, ctx):
    """The radiance grid as a texture (bind_texture.cpp): padding, the slice atlas, the half EXR."""
    ln = ctx.ln
    k = rng.integers(4)
    d = dims(rng, (1, 10))
    ok = all(1 <= x <= 64 for x in d)
    volume = field(rng, d, int(rng.choice([1, 3, 2]))) if ok else np.zeros(2, np.float32)
    border = integer(rng, (0, 3)) if rng.random() < 0.9 else any_value(rng)
    max_size = integer(rng, (16, 4096)) if rng.random() < 0.9 else any_value(rng)
    if k == 0:
        mask = mangle(rng, rng.random(d) < 0.5) if ok else np.zeros(2, bool)
        return Call('pad_grid', ln.pad_grid, (volume, mask), {'rings': integer(rng, (0, 4))})
    if k == 1:
        shape = d if rng.random() < 0.8 else [d, 'abc', (1.5, 2, 3), (4, 4), None, (2**40, 1, 1)][rng.integers(6)]
        return Call('slice_atlas', ln.slice_atlas, (shape,), {'border': border, 'max_size': max_size})
    if k == 2:
        return Call('pack_slices', ln.pack_slices, (volume,), {'border': border, 'max_size': max_size})
    h, w = int(rng.integers(0, 12)), int(rng.integers(0, 12))
    img = mangle(rng, rng.uniform(-1e5, 1e5, (h, w, 4)).astype(np.float32))
    path = ctx.path('exr') if rng.random() < 0.9 else [os.path.join(ctx.tmp, 'no', 'x.exr'), '', ctx.tmp][
        rng.integers(3)]
    comp = ['zip', 'piz', 'none', 'ZIP', 'b44'][rng.integers(5)] if rng.random() < 0.9 else any_value(rng)
    return Call('write_exr_half', ln.write_exr_half, (path, img), {'compression': comp})


def g_uv_raster(rng, ctx):
    """The UV-space export's rasterizer (bind_uv_raster.cpp): UVs past [0,1], 1e30 and NaN, zero-area and
    overlapping triangles, many rings, bad shapes, large images; a hostile callback now and then."""
    ln = ctx.ln
    size = integer(rng, (1, 96)) if rng.random() < 0.97 else int(rng.choice([2048, 4096, 16385]))
    large = size > 96 and size != 16385  # the work is T * size^2: few triangles, one channel
    t = int(rng.integers(0, 4 if large else 24)) if rng.random() < 0.95 or large else int(rng.integers(200, 2000))
    c = 1 if large else int(rng.choice([1, 3, 4, 2])) if rng.random() < 0.95 else int(rng.choice([0, 65]))
    scale = 1.0 if rng.random() < 0.8 else float(SPECIAL[rng.integers(len(SPECIAL))])
    uv = (rng.uniform(-0.2, 1.2, (t, 3, 2)) * scale).astype(np.float32)
    if rng.random() < 0.2 and t:
        uv[rng.integers(t)] = uv[rng.integers(t)][0]  # zero area
    values = mangle(rng, rng.uniform(-1e3, 1e3, (t, 3, c)).astype(np.float32))
    rings = integer(rng, (0, 6))
    if rng.random() < 0.5:
        kw = {'seam_rings': rings}
        if rng.random() < 0.1:
            kw['progress'] = callback(rng, ctx)
        return Call('rasterize_uv', ln.rasterize_uv, (mangle(rng, uv), values, size), kw)
    s = size if 0 < size <= 96 else 4
    image = mangle(rng, rng.uniform(-1, 1, (s, s, c)).astype(np.float32))
    covered = mangle(rng, rng.random((s, s)) < rng.uniform(0, 0.3))
    return Call('fill_seams', ln.fill_seams, (image, covered), {'rings': rings})


def g_gpu_info(rng, ctx):
    return Call('gpu_info', ctx.ln.gpu_info)


def g_cache_lookup(rng, ctx):
    """The add-on's cache reader (addon/cache.py, no bpy) on damaged manifests and object files."""
    import json
    cache = ctx.cache_module()
    root = os.path.join(ctx.tmp, 'cache')
    rad = rng.uniform(0, 1, (5, 3)).astype(np.float32)
    entry = cache.write_object(root, 'Obj', 1, rad, 'k')
    cache.write_manifest(root, 1, {'Obj': entry})
    target = cache.manifest_path(root, 1) if rng.random() < 0.6 else cache.object_path(root, 'Obj', 1)
    with open(target, 'rb') as f:
        data = f.read()
    if rng.random() < 0.3 and target.endswith('.json'):
        doc = json.loads(data)
        doc['objects'] = [[], 'Obj', {'Obj': []}, {'Obj': {'file': '/etc/passwd'}}, {'Obj': {'file': 3}}, None][
            rng.integers(6)]
        data = json.dumps(doc).encode()
    else:
        data = damage(rng, data)
    with open(target, 'wb') as f:
        f.write(data)
    return Call('cache.lookup', cache.lookup, (root, 'Obj', 1), {'key': 'k', 'num_points': 5})


GENERATORS = {
    'voxelize': g_voxelize,
    'shortest_paths': g_shortest_paths,
    'fresnel': g_fresnel,
    'sample_points': g_sample_points,
    'render_rsm': g_render_rsm,
    'render_rsm_batch': g_render_rsm_batch,
    'bake': g_bake,
    'material_coords': g_material_coords,
    'carry_vertex_field': g_carry_vertex_field,
    'sample_grid': g_sample_grid,
    'list_vdb_grids': g_list_vdb_grids,
    'read_vdb': g_read_vdb,
    'voxelize_on': g_voxelize_on,
    'write_vdb': g_write_vdb,
    'write_exr': g_write_exr,
    'model': g_model,
    'texture': g_texture,
    'uv_raster': g_uv_raster,
    'gpu_info': g_gpu_info,
    'cache.lookup': g_cache_lookup,
    'types': g_types,
}

# How often each generator runs relative to the others (cheap ones more, the GPU context rarely).
WEIGHTS = {'gpu_info': 0.02, 'bake': 1.5, 'read_vdb': 1.5, 'list_vdb_grids': 1.0, 'cache.lookup': 0.5}

# Functions of the module that a generator above covers (under its own or a group's name).
COVERED = {'voxelize', 'shortest_paths', 'fresnel_transmittance', 'diffuse_transmittance', 'sample_points',
           'render_rsm', 'render_rsm_batch', 'bake', 'material_coords', 'carry_vertex_field', 'sample_grid',
           'list_vdb_grids', 'read_vdb', 'voxelize_on', 'write_vdb', 'write_exr', 'calibrated_edge_sigma',
           'calibrated_normalization', 'calibrated_params', 'auto_resolution', 'mean_chord_length', 'display_cutoff',
           'gpu_info', 'Light', 'Medium', 'BakeParams', 'MediumSource', 'pad_grid', 'slice_atlas', 'pack_slices',
           'write_exr_half', 'rasterize_uv', 'fill_seams', 'BakeWorkspace', 'DiffusionState', 'Digest'}
