"""The benchmarks' way into lucent_native.bake: plain light and medium dicts and keyword settings,
through the one helper the module tests use (tests/python/conftest.py, bake_with_settings), so the
tests and the benchmarks share one conversion to the typed call."""

import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_spec = importlib.util.spec_from_file_location('_lucent_test_conftest',
                                               os.path.join(ROOT, 'tests', 'python', 'conftest.py'))
conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(conftest)

bake_with_settings = conftest.bake_with_settings
read_ply = conftest.read_ply
