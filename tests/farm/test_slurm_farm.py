"""A 24-frame bake in 4 chunks on a real (local, one-node) Slurm, compared byte for byte, frame by
frame, with one process baking the same frames; then one array task killed mid-frame by the
scheduler, `resubmit --failed`, and the same comparison again. No mock of sbatch: the daemons are
Debian's slurm-wlm and munge, started by slurm_local.sh (conftest.slurm)."""

import glob
import json
import os
import re
import subprocess
import time

import pytest

from conftest import ADDON

BLENDER = ["env", "-u", "DISPLAY", "-u", "WAYLAND_DISPLAY", "EGL_PLATFORM=surfaceless", "blender", "-b"]
FLAGS = ["--factory-startup", "-noaudio", "--python-exit-code", "1"]
FRAMES, CHUNKS = "1-24", 4
# Frames long enough (~0.3-1 s each here) that a kill lands inside a frame, short enough for CI.
RESOLUTION = 96

SAVE_DEMO = """
import sys, bpy, addon_utils
sys.path.insert(0, {parent!r})
addon_utils.enable("lucent", default_set=True, handle_error=None)
from lucent import demo
demo.build_scene(bpy.context)
bpy.ops.wm.save_as_mainfile(filepath={path!r})
"""


def farm(*args, check=True):
    p = subprocess.run(["/usr/bin/python3", os.path.join(ADDON, "farm.py"), *args], capture_output=True, text=True,
                       timeout=120)
    if check and p.returncode != 0:
        raise AssertionError(f"farm.py {' '.join(args)} -> {p.returncode}\n{p.stdout}\n{p.stderr}")
    return p


def squeue(ids):
    p = subprocess.run(["squeue", "-h", "-r", "-j", ",".join(ids), "-o", "%i %T"], capture_output=True, text=True)
    return p.stdout.split("\n") if p.stdout.strip() else []


def wait_gone(ids, timeout=600):
    """Waits until none of the jobs (or array tasks) is pending or running."""
    t = time.time()
    while squeue(ids):
        if time.time() - t > timeout:
            raise AssertionError(f"jobs {ids} still queued after {timeout} s: {squeue(ids)}")
        time.sleep(0.5)


def submissions(farm_module, out):
    return farm_module.load_job(out)["submissions"]


def cache_files(root):
    """{relative path: bytes} of a cache's frames and object files (not the summaries or farm/)."""
    files = {}
    for pattern in ("frames/*.json", "objects/*/*.npz"):
        for path in glob.glob(os.path.join(root, pattern)):
            with open(path, "rb") as f:
                files[os.path.relpath(path, root)] = f.read()
    return files


def assert_identical(ref, out):
    a, b = cache_files(ref), cache_files(out)
    assert a, "the reference bake wrote nothing"
    assert sorted(a) == sorted(b), f"files differ: only in one {sorted(set(a) ^ set(b))}"
    for frame in range(1, 25):
        # frames/NNNNNN.json and objects/<name>/NNNNNN-<key>.npz (object files are named by key)
        names = [n for n in a if re.search(rf"(^|/){frame:06d}[.-]", n)]
        assert len(names) == 2, names  # the manifest and Suzanne's radiance
        for n in names:
            assert a[n] == b[n], f"frame {frame}: {n} differs from the single-process bake"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """The CLI's demo scene (Suzanne, back-lit, deforming), saved to a .blend, and a single-process
    bake of its 24 frames."""
    d = tmp_path_factory.mktemp("scene")
    blend, script = str(d / "scene.blend"), str(d / "save.py")
    with open(script, "w") as f:
        f.write(SAVE_DEMO.format(parent=os.path.dirname(ADDON), path=blend))
    subprocess.run(BLENDER + FLAGS + ["-P", script], check=True, capture_output=True, timeout=300)
    ref = str(d / "ref")
    p = subprocess.run(BLENDER + [blend] + FLAGS + ["-P", os.path.join(ADDON, "cli.py"), "--", "--frames", FRAMES,
                                                     "--out", ref, "--resolution", str(RESOLUTION)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return blend, ref


def submit(blend, out):
    return farm("submit", blend, "--frames", FRAMES, "--chunks", str(CHUNKS), "--out", out,
                "--resolution", str(RESOLUTION), "--name", os.path.basename(out))


def test_farm_bake_equals_one_process(slurm, farm_module, scene, tmp_path):
    blend, ref = scene
    out = str(tmp_path / "farm")
    submit(blend, out)
    sub = submissions(farm_module, out)[-1]
    wait_gone([sub["array_job"], sub["finalize_job"]])
    final_log = os.path.join(out, "farm", "logs", f"finalize_{sub['finalize_job']}.log")
    assert os.path.exists(final_log), "the finalize job did not run (a chunk failed?)"
    assert "all 24 frames verified" in open(final_log).read()
    man = json.load(open(os.path.join(out, "farm", "manifest.json")))
    assert man["ok"] and man["cached"] == 24 and man["failed_chunks"] == []
    assert [c["frames"] for c in man["chunks"]] == [[1, 6], [7, 12], [13, 18], [19, 24]]
    assert all(c["rc"] == 0 for c in man["chunks"])
    assert [r["frame"] for r in man["per_frame"]] == list(range(1, 25))
    assert "24/24 frames cached" in farm("status", out).stdout
    assert_identical(ref, out)


def test_killed_task_then_resubmit_failed(slurm, farm_module, scene, tmp_path):
    blend, ref = scene
    out = str(tmp_path / "killed")
    submit(blend, out)
    sub = submissions(farm_module, out)[-1]
    # Chunk 2 (array index 1) bakes frames 7-12: once frame 7's manifest is in, it is inside frame 8.
    first = os.path.join(out, "frames", "000007.json")
    t = time.time()
    while not os.path.exists(first):
        assert time.time() - t < 300, "chunk 2 never cached its first frame"
        time.sleep(0.02)
    subprocess.run(["scancel", f"{sub['array_job']}_1"], check=True)  # SIGTERM, then SIGKILL: as a time limit
    wait_gone([sub["array_job"], sub["finalize_job"]])
    # The finalize job never ran: its afterok dependency failed, and it was removed.
    assert not os.path.exists(os.path.join(out, "farm", "logs", f"finalize_{sub['finalize_job']}.log"))
    ok, missing, corrupt = farm_module.verify_frames(out, range(1, 25))
    assert corrupt == [], "a killed task left a frame that looks cached but does not verify"
    assert 7 in ok and missing and set(missing) <= set(range(8, 13)), (sorted(ok), missing)
    status = farm("status", out).stdout
    assert "chunk   2/4 (index 1) frames 7-12" in status and "failed" in status, status
    p = farm("finalize", out, check=False)
    assert p.returncode == 1 and f"missing frames {farm_module.ranges(missing)}" in p.stderr, p.stderr
    assert "failed chunks 2 (array indices 1)" in p.stderr, p.stderr

    p = farm("resubmit", "--failed", out)
    assert "resubmitted array indices 1 (chunks 2)" in p.stdout, p.stdout
    again = submissions(farm_module, out)[-1]
    assert again["indices"] == [1] and again["array_job"] != sub["array_job"]
    wait_gone([again["array_job"], again["finalize_job"]])
    man = json.load(open(os.path.join(out, "farm", "manifest.json")))
    assert man["ok"] and man["cached"] == 24, man["missing"]
    assert [c["array_job_id"] for c in man["chunks"]] == [sub["array_job"], again["array_job"]] + [sub["array_job"]] * 2
    # Nothing of the killed task is left: no temporary file in the cache.
    assert not glob.glob(os.path.join(out, "**", ".tmp-*"), recursive=True)
    assert "no failed chunk" in farm("resubmit", "--failed", out).stdout
    assert_identical(ref, out)


def test_resubmit_while_other_tasks_run(slurm, farm_module, scene, tmp_path):
    """A resubmission made while the rest of the array still runs: its finalize job waits for the
    new task and for those of the first submission that are still pending or running."""
    blend, ref = scene
    out = str(tmp_path / "early")
    submit(blend, out)
    sub = submissions(farm_module, out)[-1]
    first = os.path.join(out, "frames", "000001.json")
    t = time.time()
    while not os.path.exists(first):
        assert time.time() - t < 300, "chunk 1 never cached its first frame"
        time.sleep(0.02)
    subprocess.run(["scancel", f"{sub['array_job']}_0"], check=True)
    t = time.time()
    while f"{sub['array_job']}_0" in " ".join(squeue([sub["array_job"]])):
        assert time.time() - t < 60, "the cancelled task is still queued"
        time.sleep(0.1)
    p = farm("resubmit", "--failed", out)
    assert "resubmitted array indices 0 (chunks 1)" in p.stdout, p.stdout
    again = submissions(farm_module, out)[-1]
    # Chunks 2-4 were pending or running (two task slots on this node), so the new finalize waits for them.
    assert again["indices"] == [0] and again["after"], again
    assert set(again["after"]) <= {f"{sub['array_job']}_{i}" for i in (1, 2, 3)}
    wait_gone([sub["array_job"], again["array_job"], again["finalize_job"]])
    log = os.path.join(out, "farm", "logs", f"finalize_{again['finalize_job']}.log")
    assert "all 24 frames verified" in open(log).read()
    assert_identical(ref, out)


def test_cancel(slurm, farm_module, scene, tmp_path):
    blend, _ = scene
    out = str(tmp_path / "cancelled")
    submit(blend, out)
    sub = submissions(farm_module, out)[-1]
    assert squeue([sub["array_job"], sub["finalize_job"]])
    p = farm("cancel", out)
    assert f"cancelled {sub['array_job']}, {sub['finalize_job']}" in p.stdout, p.stdout
    wait_gone([sub["array_job"], sub["finalize_job"]], timeout=60)
    report = json.loads(farm("status", "--json", out).stdout)
    assert [c["state"] for c in report["chunks"]] == ["failed"] * 4, report["chunks"]
    assert report["cached"] < 24 and report["finalize"]["job"] == sub["finalize_job"]
