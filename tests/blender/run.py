"""Runs pytest inside Blender with a real exit code.

  blender -b --factory-startup -noaudio --python-exit-code 1 --python tests/blender/run.py -- -q tests/blender

Arguments after `--` go to pytest. The add-on is imported from $LUCENT_ADDON_PATH (default
build/addon, which `make build` assembles), put first on sys.path so `import lucent` and
addon_utils.enable('lucent') find it."""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

addon_path = os.path.abspath(os.environ.get("LUCENT_ADDON_PATH", os.path.join(ROOT, "build", "addon")))
if addon_path not in sys.path:
    sys.path.insert(0, addon_path)
os.environ["LUCENT_ADDON_PATH"] = addon_path
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import pytest  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else ["-q", HERE]
# Blender's own cwd may differ: resolve relative paths against the repository root.
os.chdir(ROOT)
# No cache directory in the source tree; -p no:cacheprovider keeps the run side-effect free.
sys.exit(pytest.main(["-p", "no:cacheprovider"] + args))
