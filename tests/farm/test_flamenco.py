"""The Flamenco job type that `farm.py flamenco` writes: its syntax (node --check) and its
compileJob, run under node with a recorded author API (flamenco_harness.js), against farm.py's
plan. Not run on a Flamenco Manager (docs/farm.md says so)."""

import json
import os
import shutil
import subprocess

import pytest

HARNESS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "flamenco_harness.js")


@pytest.fixture(scope="module")
def job_type(farm_module, tmp_path_factory):
    if shutil.which("node") is None:
        pytest.fail("node is needed for the Flamenco job type's check (make deps installs nodejs)")
    path = str(tmp_path_factory.mktemp("flamenco") / "lucent_bake.js")
    assert farm_module.main(["flamenco", path, "--addon", "/shared/lucent", "--python", "/usr/bin/python3"]) == 0
    subprocess.run(["node", "--check", path], check=True)
    return path


def compile_job(path, **settings):
    p = subprocess.run(["node", HARNESS, path, json.dumps(settings)], capture_output=True, text=True, check=True)
    return json.loads(p.stdout)


@pytest.mark.parametrize("frames,chunks", [("1-24", 4), ("1-10,20-31", 7), ("5", 1)])
def test_compile_job_is_the_farm_plan(farm_module, job_type, frames, chunks):
    r = compile_job(job_type, frames=frames, chunks=chunks, out="/shared/bake", resolution=96,
                    blendfile="/shared/shot.blend")
    assert r["error"] is None
    assert [s["key"] for s in r["job_type"]["settings"]] == ["frames", "chunks", "out", "resolution", "blendfile"]
    bake = [t for t in r["tasks"] if t["type"] == "blender"]
    plan = farm_module.chunk_plan(farm_module.parse_frames(frames), chunks)
    assert len(bake) == chunks
    for k, (task, part) in enumerate(zip(bake, plan), start=1):
        assert task["name"] == f"bake-{k}of{chunks}-frames-{part[0]}-{part[-1]}"
        (cmd,) = task["commands"]
        p = cmd["parameters"]
        assert cmd["type"] == "blender-render" and p["blendfile"] == "/shared/shot.blend"
        assert p["args"][:7] == ["--factory-startup", "-noaudio", "--python-exit-code", "1", "-P",
                                 "/shared/lucent/cli.py", "--"]
        assert p["args"][7:] == ["--frames", frames, "--out", "/shared/bake", "--resolution", "96",
                                 "--chunk", f"{k}/{chunks}"]
        assert task["dependencies"] == ["plan"]
    (plan_task,) = [t for t in r["tasks"] if t["name"] == "plan"]
    assert plan_task["commands"][0]["parameters"]["args"][:2] == ["/shared/lucent/farm.py", "submit"]
    (final,) = [t for t in r["tasks"] if t["name"] == "finalize"]
    assert final["commands"][0]["parameters"] == {"exe": "/usr/bin/python3",
                                                  "args": ["/shared/lucent/farm.py", "finalize", "/shared/bake"]}
    assert final["dependencies"] == [t["name"] for t in bake]


def test_compile_job_refuses_bad_input(job_type):
    assert "bad frame range" in compile_job(job_type, frames="9-3", chunks=2, out="/o", resolution=0,
                                            blendfile="/b")["error"]
    assert "chunks must be in [1, 3]" in compile_job(job_type, frames="1-3", chunks=4, out="/o", resolution=0,
                                                     blendfile="/b")["error"]
    r = compile_job(job_type, frames="1-3", chunks=3, out="/o", resolution=0, blendfile="/b")
    assert "--resolution" not in r["tasks"][0]["commands"][0]["parameters"]["args"]
