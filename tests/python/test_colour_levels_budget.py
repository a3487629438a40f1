"""A textured colour bakes once per colour level and holds every level's radiance grid until they are
combined (bridge._bake_levels): that memory is checked against the one budget after the first level,
before the other levels allocate theirs."""

import numpy as np
import pytest

import _addon


def _job_and_settings(contract, k, budget):
    job = contract.BakeJob(object='Marble', mesh='Marble', vertices=np.zeros((3, 3), np.float32),
                           triangles=np.zeros((1, 3), np.int32), media=[{'sigma_t': [1, 1, 1]}])
    job.colour_levels = {'media': [{'sigma_t': [1, 1, 1]} for _ in range(k)], 'levels': np.eye(3)[:1].repeat(k, 0)}
    settings = contract.BakeSettings(memory_budget=budget, return_volume=True)
    return job, settings


def test_colour_levels_over_the_budget_are_refused_after_the_first_bake(monkeypatch):
    bridge = _addon.module('bridge')
    contract = _addon.module('contract')
    bakes = []

    def bake_once(job, settings, progress, state):
        bakes.append(job)
        return {'volume': np.zeros((64, 64, 64, 3), np.float32), 'radiance': np.zeros((3, 3), np.float32),
                'times': {'total': 1.0}}

    monkeypatch.setattr(bridge, '_bake_once', bake_once)
    monkeypatch.setattr(bridge, '_load', lambda: None)
    per_level = 64 ** 3 * 3 * 4
    job, settings = _job_and_settings(contract, 5, 3 * per_level)  # room for 3 of the 5 grids
    with pytest.raises(bridge.BridgeError, match="5 colour levels' radiance grids"):
        bridge._bake_levels(job, settings, None)
    assert len(bakes) == 1  # the other four levels were never baked
