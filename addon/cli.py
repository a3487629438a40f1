"""Headless Lucent: bake a frame range from the command line (docs/cli.md).

    blender -b scene.blend --python-exit-code 1 -P build/addon/lucent/cli.py -- \\
        --frames 1-24 --out DIR [--objects A,B] [--chunk K/N] [--resolution R] [--backend cpu|gpu] \\
        [--vdb] [--exr] [--demo] [--render] [--sheet PNG]

This file is the script Blender runs: it enables the add-on from the folder it is in and hands
over to the add-on's batch.py, which parses the options, checks everything that can fail before
the first frame (objects, lights, settings, a writable DIR), bakes through the sequence bake,
writes the caches (and exports) into DIR, and prints one line of JSON with the timings per frame
and per stage. Any failure prints `lucent: error: ...` on stderr, a JSON line with "ok": false,
and exits with the code of its kind (sequence.EXIT_*; docs/cli.md). A frame counts as cached only
once its manifest is in DIR/frames, so a failed or killed job never leaves a frame that looks
complete. Standard library only: the add-on is not importable until this has enabled it.
"""

import json
import os
import sys

EXIT_INTERNAL = 10


def _enable_addon():
    """Puts the add-on folder this file lives in on sys.path and enables it; returns the package."""
    import addon_utils

    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [here]
    env = os.environ.get("LUCENT_ADDON_PATH")
    if env:
        candidates.insert(0, os.path.join(env, "lucent") if os.path.basename(env) != "lucent" else env)
    # Run from the source tree (addon/cli.py): use the assembled package from `make build`.
    candidates.append(os.path.join(os.path.dirname(here), "build", "addon", "lucent"))
    pkg_dir = next((c for c in candidates if os.path.basename(c) == "lucent"
                    and os.path.isfile(os.path.join(c, "__init__.py"))), None)
    if pkg_dir is None:
        raise RuntimeError(f"cannot find the add-on package 'lucent' (looked in {', '.join(candidates)}); "
                           f"run make build")
    parent = os.path.dirname(pkg_dir)
    if parent not in sys.path:
        sys.path.insert(0, parent)
    mod = addon_utils.enable("lucent", default_set=True, handle_error=None)
    if mod is None:
        raise RuntimeError("addon_utils.enable('lucent') failed")
    return mod


if __name__ == "__main__":
    try:
        _enable_addon()
    except Exception as e:  # noqa: BLE001 - no add-on, no bake: say why and exit non-zero (as batch.fail)
        message = f"{type(e).__name__}: {e}"
        print(f"lucent: error: {message}", file=sys.stderr)
        print(json.dumps({"ok": False, "tool": "lucent-cli", "code": EXIT_INTERNAL, "error": message},
                         separators=(",", ":")))
        sys.exit(EXIT_INTERNAL)
    import lucent.batch
    lucent.batch.main()
