"""One set of bake defaults and ranges: the UI's properties (defaults, min/max, enum items,
presets, preferences) and the command line's options are addon/contract.py's, which
tests/python/test_addon_contract.py checks against the engine's ln.BakeParams."""

import bpy


def _rna(cls, name):
    return cls.bl_rna.properties[name]


def test_scene_properties_are_the_contracts(lucent):
    from lucent import contract, properties
    D, L = contract.DEFAULTS, contract.LIMITS
    S = properties.LucentSceneSettings
    for name in ('resolution', 'rsm_factor'):
        p = _rna(S, name)
        assert (p.default, p.hard_min, p.hard_max) == (getattr(D, name),) + L[name], name
    p = _rna(properties.LucentObjectSettings, 'resolution')
    assert (p.default, p.hard_min, p.hard_max) == (D.resolution,) + L['resolution']
    conn = _rna(S, 'connectivity')
    assert conn.default == str(D.connectivity)
    assert [int(i.identifier) for i in conn.enum_items] == list(L['connectivity'])
    for name, values in (('model', contract.MODELS), ('backend', contract.BACKENDS)):
        p = _rna(S, name)
        assert p.default.upper() == getattr(D, name), name
        assert [i.identifier.upper() for i in p.enum_items] == list(values), name
    assert _rna(S, 'preset').default == 'PREVIEW'


def test_preferences_are_the_contracts(lucent):
    from lucent import contract, preferences
    P = preferences.LucentPreferences
    assert _rna(P, 'threads').default == contract.DEFAULTS.threads
    assert _rna(P, 'memory_budget_mb').default << 20 == contract.DEFAULTS.memory_budget
    assert preferences.DEFAULTS['memory_budget_mb'] << 20 == contract.DEFAULTS.memory_budget


def test_a_new_scene_bakes_with_the_contract_defaults(lucent):
    from lucent import contract, gather, preferences
    sc = bpy.data.scenes.new("defaults")
    try:
        assert gather.bake_settings(sc, prefs=preferences.DEFAULTS) == contract.DEFAULTS
    finally:
        bpy.data.scenes.remove(sc)


def test_presets_set_the_contracts_values(scene):
    from lucent import contract, gather
    assert set(contract.PRESETS) | {'CUSTOM'} == {i.identifier for i in _rna(type(scene.lucent), 'preset').enum_items}
    for name, values in contract.PRESETS.items():
        scene.lucent.preset = name
        s = gather.bake_settings(scene)
        for k, v in values.items():
            assert getattr(s, k) == v, (name, k)
        assert scene.lucent.preset == name  # applying a preset does not mark it custom


def test_cli_options_are_the_contracts(lucent):
    from lucent import batch, contract
    actions = batch.make_parser()._option_string_actions
    assert list(actions['--backend'].choices) == [b.lower() for b in contract.BACKENDS]
    lo, hi = contract.LIMITS['resolution']
    assert f"{lo}-{hi}" in actions['--resolution'].help
    # No option has a default of its own: unset, the scene's settings (and so the contract's) apply.
    assert actions['--resolution'].default is None and actions['--backend'].default is None
