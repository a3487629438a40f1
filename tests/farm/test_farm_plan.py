"""farm.py without a scheduler: the chunk plan, the batch scripts, the memory estimate, and the
verification of a cache (written with cache.py's own format functions)."""

import json
import os
import subprocess

import numpy as np
import pytest


def test_plan_is_the_cli_chunking(farm_module):
    farm = farm_module
    frames = farm.parse_frames("1-24")
    plan = farm.chunk_plan(frames, 4)
    assert plan == [list(range(1, 7)), list(range(7, 13)), list(range(13, 19)), list(range(19, 25))]
    # Near-equal contiguous parts that cover every frame once, as sequence.chunk_frames.
    frames = farm.parse_frames("1-10,20-31")
    for n in (1, 3, 7, len(frames)):
        plan = farm.chunk_plan(frames, n)
        assert sum(plan, []) == frames
        assert max(map(len, plan)) - min(map(len, plan)) <= 1
        m = len(frames)
        assert plan == [frames[(k - 1) * m // n:k * m // n] for k in range(1, n + 1)]
    with pytest.raises(farm.FarmError):
        farm.chunk_plan(frames, len(frames) + 1)
    with pytest.raises(farm.FarmError):
        farm.parse_frames("5-2")
    assert farm.ranges([1, 2, 3, 7, 9, 10]) == "1-3,7,9-10"


def test_memory_estimate(farm_module):
    farm = farm_module
    # Capped by the engine's budget: the engine refuses anything larger before allocating it.
    assert farm.task_memory(None) == farm.task_memory(4096) == (512 + 2048)
    small, big = farm.task_memory(32), farm.task_memory(256)
    assert 512 < small < big < 512 + 2048
    # 258^3 voxels at 79 bytes: ~1.3 GiB of bake, plus Blender.
    assert big == -(-(512 + -(-(258 ** 3 * 79) // (1 << 20))) // 64) * 64
    assert farm.task_memory(256, vdb=True) > big


def test_scripts(farm_module, tmp_path):
    farm = farm_module
    blend = tmp_path / "shot.blend"
    blend.write_bytes(b"BLENDER")
    out = tmp_path / "bake"
    rc = farm.main(["submit", str(blend), "--frames", "1-24", "--chunks", "4", "--out", str(out),
                    "--resolution", "48", "--partition", "gpu", "--time", "1:00:00", "--cpus", "4", "--dry-run"])
    assert rc == 0
    job = farm.load_job(str(out))
    assert job["plan"] == [[1, 6], [7, 12], [13, 18], [19, 24]]
    chunks = (out / "farm" / "chunks.sbatch").read_text()
    final = (out / "farm" / "finalize.sbatch").read_text()
    for line in ("#SBATCH --array=0-3", "#SBATCH --partition=gpu", "#SBATCH --time=1:00:00",
                 "#SBATCH --cpus-per-task=4", f"#SBATCH --mem={farm.task_memory(48)}M",
                 "K=$((SLURM_ARRAY_TASK_ID + 1))", '--chunk "$K/$N"', "--resolution 48", str(blend)):
        assert line in chunks, line
    assert "finalize" in final and str(out) in final
    for script in (chunks, final):
        subprocess.run(["bash", "-n"], input=script, text=True, check=True)
    # A second submit into the same folder would mix two jobs' records.
    assert farm.main(["submit", str(blend), "--frames", "1-24", "--chunks", "4", "--out", str(out),
                      "--dry-run"]) == 2


def _bake_fake(cache, root, frame, value):
    rad = np.full((5, 3), value, np.float32)
    entry = cache.write_object(root, "Suzanne", frame, rad, f"key{frame}")
    cache.write_manifest(root, frame, {"Suzanne": entry}, info={"scene": "S", "stages_ms": {"total_ms": value}})


def test_cache_files_are_deterministic(farm_module, tmp_path):
    """Two writes of the same radiance give the same bytes (a farm's chunks and one process must agree):
    no time stamps in the .npz, no timings in the manifest."""
    cache = farm_module._cache()
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    _bake_fake(cache, a, 3, 1.5)
    os.utime(cache.object_path(a, "Suzanne", 3), (0, 0))
    _bake_fake(cache, b, 3, 1.5)
    b_manifest = json.loads(open(cache.manifest_path(b, 3)).read())
    assert "stages_ms" not in b_manifest.get("info", {}) and b_manifest["info"]["scene"] == "S"
    for path in (cache.object_path, lambda r, n, f: cache.manifest_path(r, f)):
        with open(path(a, "Suzanne", 3), "rb") as fa, open(path(b, "Suzanne", 3), "rb") as fb:
            assert fa.read() == fb.read()


def test_verify_and_finalize(farm_module, tmp_path):
    farm = farm_module
    cache = farm._cache()
    out = str(tmp_path / "bake")
    blend = tmp_path / "shot.blend"
    blend.write_bytes(b"BLENDER")
    assert farm.main(["submit", str(blend), "--frames", "1-6", "--chunks", "2", "--out", out, "--dry-run"]) == 0
    for f in range(1, 7):
        _bake_fake(cache, out, f, float(f))
    # A frame whose object file was damaged after its manifest, and one with no manifest.
    with open(cache.object_path(out, "Suzanne", 2), "r+b") as fh:
        fh.seek(40)
        fh.write(b"\xff" * 16)
    os.unlink(cache.manifest_path(out, 5))
    # A killed task's leftover temporary file, which finalize sweeps once no task runs.
    leftover = os.path.join(out, "frames", ".tmp-dead.part")
    open(leftover, "w").write("{")
    ok, missing, corrupt = farm.verify_frames(out, range(1, 7))
    assert sorted(ok) == [1, 3, 4, 6] and missing == [5] and corrupt == [(2, "Suzanne", "corrupt")]
    for k, rc in ((1, 0), (2, 6)):
        rec = {"chunk": k, "rc": rc, "start": 0.0, "end": 2.0, "job_id": str(k), "node": "n",
               "summary": {"bake_s": 1.0, "objects": ["Suzanne"], "per_frame": [], "stage_totals_ms": {"total_ms": 1}}}
        farm._atomic_write_text(farm.task_record_path(out, k), json.dumps(rec))
    p = subprocess.run(["/usr/bin/python3", os.path.join(farm.HERE, "farm.py"), "finalize", out],
                       capture_output=True, text=True, env={**os.environ, "PATH": "/nonexistent"})
    assert p.returncode == 1, p.stderr
    assert "missing frames 5" in p.stderr and "frame 2 (Suzanne: corrupt)" in p.stderr
    assert "failed chunks 1,2" in p.stderr
    man = json.load(open(os.path.join(out, "farm", "manifest.json")))
    assert man["ok"] is False and man["missing"] == "5" and man["failed_chunks"] == [1, 2]
    assert sorted(man["cache"]) == ["1", "3", "4", "6"]
    # The dry run submitted nothing, so no task can be writing: the leftover is gone.
    assert not os.path.exists(leftover) and man["temporaries_removed"] == 1
