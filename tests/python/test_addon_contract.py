"""addon/contract.py against the engine, without Blender: the add-on's BakeSettings defaults and
ranges are ln.BakeParams()'s and ln.BakeParams.limits()'s, validation refuses what the engine
refuses (naming the field), and bridge.py hands the settings over field for field.

The UI's property defaults and ranges and the CLI's options are checked against the same
contract inside Blender (tests/blender/test_defaults.py)."""

import dataclasses
import os
import math

import numpy as np
import pytest

import _addon


@pytest.fixture(scope='module')
def contract(ln):
    return _addon.module('contract')


@pytest.fixture(scope='module')
def bridge(ln):
    return _addon.module('bridge')


def _engine_value(v):
    return v.name if hasattr(v, 'name') and not isinstance(v, str) else v


def test_defaults_are_the_engines(ln, contract):
    engine = ln.BakeParams()
    fields = [f.name for f in dataclasses.fields(contract.BakeSettings)]
    assert len(fields) == 12
    for name in fields:
        want = getattr(contract.DEFAULTS, name)
        got = _engine_value(getattr(engine, name))
        print(f"RESULT default {name}: contract {want!r} engine {got!r}")
        if isinstance(want, float):
            assert got == pytest.approx(want), name
        else:
            assert got == want, name


def test_limits_are_the_engines(ln, contract):
    engine = {k: tuple(v) for k, v in ln.BakeParams.limits().items()}
    print(f"RESULT limits: {engine}")
    assert engine == contract.LIMITS
    assert contract.MODELS == tuple(ln.Model.__members__) and contract.BACKENDS == tuple(ln.Backend.__members__)


def test_preview_preset_is_the_default(contract):
    for k, v in contract.PRESETS['PREVIEW'].items():
        assert getattr(contract.DEFAULTS, k) == v, k
    for values in contract.PRESETS.values():
        contract.DEFAULTS.replace(**values).validate()


BAD = [('resolution', 3), ('resolution', 1025), ('resolution', 64.0), ('rsm_factor', 0), ('rsm_factor', 17),
       ('connectivity', 8), ('channels', 2), ('voxel_size', -0.01), ('voxel_size', math.inf), ('margin', -1.0),
       ('cutoff', -1.0), ('cutoff', math.nan), ('model', 'DIFFUSE'), ('backend', 'TPU'), ('threads', -1),
       ('memory_budget', 0)]
EDGES = [('resolution', 4), ('resolution', 1024), ('rsm_factor', 1), ('rsm_factor', 16), ('connectivity', 6),
         ('connectivity', 26), ('channels', 1), ('voxel_size', 0.001), ('cutoff', 0.0), ('model', 'PAPER'),
         ('backend', 'GPU'), ('threads', 3), ('memory_budget', 1 << 20)]


def _box(size=0.1):
    """A closed box, (V,3) float32 metres and outward (T,3) int32 triangles."""
    V = (np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32) - 0.5) * size
    T = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    return V, T


@pytest.mark.parametrize('name,value', BAD)
def test_validation_refuses_what_the_engine_refuses(ln, contract, bridge, name, value):
    with pytest.raises(contract.ContractError, match=name):
        dataclasses.replace(contract.DEFAULTS, **{name: value}).validate()
    # The engine checks types when BakeParams is made and ranges when it bakes (docs/contract.md).
    V, T = _box()
    with pytest.raises((ValueError, TypeError), match=name):
        params = ln.BakeParams(**{name: value})
        ln.bake(V, T, [ln.Light(type='SUN', direction=(0, 0, -1))], [ln.Medium()], params)


@pytest.mark.parametrize('name,value', EDGES)
def test_the_ranges_edges_are_accepted_by_both(ln, contract, bridge, name, value):
    s = dataclasses.replace(contract.DEFAULTS, **{name: value}).validate()
    # More threads than the machine has are accepted and clamped to it, with a warning (issue 17).
    expected = min(value, os.cpu_count()) if name == 'threads' else value
    assert _engine_value(getattr(bridge.params(s), name)) == expected


def test_replace_spells_as_the_contract(contract):
    s = contract.DEFAULTS.replace(model='paper', backend='gpu', connectivity='26', resolution=None)
    assert (s.model, s.backend, s.connectivity, s.resolution) == ('PAPER', 'GPU', 26, 64)
    with pytest.raises(contract.ContractError, match='colour'):
        contract.DEFAULTS.replace(colour=1)


def test_bridge_hands_every_field_over(ln, contract, bridge):
    s = contract.BakeSettings(resolution=40, voxel_size=0.0, margin=2.0, rsm_factor=3, connectivity=26, cutoff=5.0,
                              channels=1, model='PAPER', backend='CPU', threads=1, memory_budget=1 << 28,
                              return_volume=True).validate()
    p = bridge.params(s)
    for f in dataclasses.fields(s):
        assert _engine_value(getattr(p, f.name)) == getattr(s, f.name), f.name


def test_one_bake_of_a_job(ln, contract, bridge):
    """bridge.bake of a BakeJob with a medium source: the result has one row per point, and a
    medium that scales the density changes it."""
    V, T = _box()
    job = contract.BakeJob(object='box', mesh='box', vertices=V, triangles=T, points=V,
                           media=[{'sigma_t': (200.0, 200.0, 200.0), 'albedo': (0.9, 0.9, 0.9), 'anisotropy': 0.0,
                                   'ior': 1.4}],
                           lights=[{'type': 'SUN', 'direction': (0.0, 0.0, -1.0), 'color': (1.0, 1.0, 1.0),
                                    'strength': 1.0, 'name': 'sun'}])
    s = contract.DEFAULTS.replace(resolution=16).validate()
    plain = bridge.bake(job, s)['radiance']
    assert plain.shape == (len(V), 3) and np.isfinite(plain).all()
    job.medium = contract.MediumSpec(kind='VERTEX_FIELD', values=np.full(len(V), 4.0, np.float32)).validate(len(V))
    dense = bridge.bake(job, s)['radiance']
    assert dense.shape == plain.shape and dense.sum() < plain.sum()


def test_walk_cap_floor_is_the_engines(ln, contract):
    assert contract.WALK_CAP_FLOOR == ln.calibrated_params()['absorption_floor']


def test_auto_quality_follows_the_measured_bins(contract):
    """optical_size is sigma_tr of the most transmissive channel times the chord; auto_preset reads
    AUTO_QUALITY's bins (in increasing X, the last one unbounded)."""
    b = contract.WALK_CAP_FLOOR
    m = {'sigma_t': (1000.0, 2000.0, 4000.0), 'albedo': (0.99, 0.99, 0.9), 'anisotropy': 0.0}
    want = 1000.0 * math.sqrt(3 * (0.01 + b)) * 0.01
    assert math.isclose(contract.optical_size([m], 0.01), want, rel_tol=1e-12)
    assert contract.optical_size([], 0.01) == 0.0 and contract.optical_size([m], 0.0) == 0.0
    edges = [e for e, _ in contract.AUTO_QUALITY]
    assert edges == sorted(edges) and math.isinf(edges[-1])
    assert all(name in contract.PRESETS for _, name in contract.AUTO_QUALITY)
    for (edge, name), prev in zip(contract.AUTO_QUALITY, [0.0] + edges):
        x = prev + 1e-6 if math.isinf(edge) else edge
        assert contract.auto_preset(x) == name
