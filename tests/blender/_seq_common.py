"""Shared helpers of the sequence/cache/export/CLI tests (run inside headless Blender by run.py).

The add-on is enabled from the assembled package in $LUCENT_ADDON_PATH (a folder holding lucent/;
run.py sets it, default build/addon), as conftest.py does.
"""
import json
import os
import subprocess
import sys

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
ADDON_PARENT = os.path.abspath(os.environ.get("LUCENT_ADDON_PATH", os.path.join(REPO, "build", "addon")))
CLI = os.path.join(ADDON_PARENT, "lucent", "cli.py")
RES = 24  # voxels on the longest axis: small, so each frame bakes in milliseconds


def enable():
    import addon_utils

    if ADDON_PARENT not in sys.path:
        sys.path.insert(0, ADDON_PARENT)
    mod = addon_utils.enable("lucent", default_set=True, handle_error=None)
    assert mod is not None, f"cannot enable lucent from {ADDON_PARENT}"
    return mod


def demo_scene(resolution=RES):
    import bpy
    from lucent import demo

    scene = demo.build_scene(bpy.context)
    scene.lucent.preset = "CUSTOM"
    scene.lucent.resolution = resolution
    scene.lucent.rsm_factor = 1
    return scene


def blender_env():
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    env["EGL_PLATFORM"] = "surfaceless"
    return env


def cli_command(args, blend=None):
    cmd = [os.environ.get("BLENDER", "blender"), "-b"]
    if blend:
        cmd.append(blend)
    return cmd + ["--factory-startup", "-noaudio", "--python-exit-code", "1", "-P", CLI, "--"] + list(args)


def summary_of(stdout):
    """The CLI's JSON summary line in its stdout, or None."""
    summary = None
    for line in stdout.splitlines():
        if line.startswith("{") and '"tool":"lucent-cli"' in line:
            summary = json.loads(line)
    return summary


def run_cli(args, blend=None, timeout=240, preexec_fn=None):
    """Runs cli.py in a fresh headless Blender. Returns (exit code, the JSON summary or None, stderr).
    preexec_fn: run in the child before Blender starts (resource limits)."""
    p = subprocess.run(cli_command(args, blend), capture_output=True, text=True, timeout=timeout, env=blender_env(),
                       preexec_fn=preexec_fn)
    return p.returncode, summary_of(p.stdout), p.stderr
