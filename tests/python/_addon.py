"""The add-on folder (addon/) imported as the package `lucent` without Blender.

The add-on's __init__.py registers classes with Blender and so imports bpy; the format-layer
modules (contract, materials, units, bridge, cache, export, ...) do not. Rather than make
__init__.py guess whether it runs inside Blender, the tests register a bare package module named
`lucent` whose __path__ is the add-on folder: `import lucent.contract` then loads addon/contract.py
alone, and a module that did import bpy would fail here (there is no bpy outside Blender).
bridge.py loads the engine as `lucent.lucent_native`; it gets the lucent_native that conftest.py
imports from the build (one copy of the extension per process)."""

import importlib
import os
import sys
import types

from conftest import ROOT, _native_dir

ADDON = os.path.join(ROOT, 'addon')


def package(with_engine=True):
    """The bare `lucent` package (made once per process); with_engine also puts the built
    lucent_native under it."""
    pkg = sys.modules.get('lucent')
    if pkg is None:
        pkg = types.ModuleType('lucent')
        pkg.__path__ = [ADDON]
        pkg.__package__ = 'lucent'
        sys.modules['lucent'] = pkg
    assert list(pkg.__path__) == [ADDON], f"another 'lucent' package is imported: {pkg.__path__}"
    if with_engine and 'lucent.lucent_native' not in sys.modules:
        d = _native_dir()
        if d not in sys.path:
            sys.path.insert(0, d)
        sys.modules['lucent.lucent_native'] = importlib.import_module('lucent_native')
    return pkg


def module(name, with_engine=True):
    """lucent.<name>, imported from addon/<name>.py."""
    package(with_engine)
    return importlib.import_module(f'lucent.{name}')
