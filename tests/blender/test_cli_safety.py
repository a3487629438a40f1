"""The headless command against damaged caches, full disks, read-only folders, file-size limits and
signals (issue 17): each exits with its documented code (docs/cli.md), with no traceback, and every
frame cached before stays a hit. Each case runs cli.py in a fresh headless Blender."""
import os
import resource
import signal
import subprocess
import sys
import time

import pytest

import _seq_common as C

C.enable()
sys.path.insert(0, os.path.join(C.REPO, "tests", "python"))

import bpy  # noqa: E402
from _cache_damage import DAMAGE, damage  # noqa: E402
from lucent import cache, files, sequence  # noqa: E402

RES = ["--resolution", str(C.RES)]


@pytest.fixture(scope="module")
def blend(tmp_path_factory):
    """The demo with the result per vertex: a rebake reuses the frames it has (per pixel it never does),
    so a damaged manifest is read, as the issue's reproducer read it (exit 10 before the fix)."""
    path = str(tmp_path_factory.mktemp("blend") / "demo.blend")
    C.demo_scene().lucent.surface = "VERTEX"
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    return path


def hits(out, frames):
    """{frame: the cached radiance's bytes} for frames that look up as a hit under their manifest's key."""
    got = {}
    for f in frames:
        doc = cache.read_manifest(out, f)
        if doc is None:
            continue
        r, status = cache.lookup(out, "Suzanne", f, key=doc["objects"]["Suzanne"]["hash"])
        if status == "hit":
            got[f] = r.tobytes()
    return got


def bake(blend, out, frames):
    rc, s, err = C.run_cli(["--frames", frames, "--out", out] + RES, blend=blend)
    assert rc == 0, err[-2000:]
    return s


def test_damaged_manifests_are_rebaked_and_reported(blend, tmp_path):
    out = str(tmp_path / "out")
    kinds = sorted(DAMAGE)
    n = len(kinds)
    bake(blend, out, f"1-{n}")
    before = hits(out, range(1, n + 1))
    assert sorted(before) == list(range(1, n + 1))
    for f, kind in enumerate(kinds, 1):
        damage(cache.manifest_path(out, f), kind, name="Suzanne")
    # A killed job's temporary file, which the next run removes.
    host, dead = files.host_tag(), 2 ** 22 + 7
    stale = os.path.join(out, "frames", f".tmp-{host}.{dead}-x.part")
    with open(stale, "wb") as fh:
        fh.write(b"half a manifest")
    rc, s, err = C.run_cli(["--frames", f"1-{n}", "--out", out] + RES, blend=blend)
    assert rc == 0, err[-3000:]
    assert "Traceback" not in err
    statuses = {r["frame"]: r["objects"]["Suzanne"]["status"] for r in s["per_frame"]}
    assert statuses == {f: "baked" for f in range(1, n + 1)}, statuses
    assert sum("damaged" in w for w in s["warnings"]) == n
    assert hits(out, range(1, n + 1)) == before  # rebaked to the same bits
    assert not os.path.exists(stale) and s["temporaries_removed"] == 1


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_cancels_with_exit_7_and_keeps_the_frames_written(blend, tmp_path, sig):
    out = str(tmp_path / "out")
    p = subprocess.Popen(C.cli_command(["--frames", "1-20000", "--out", out] + RES, blend=blend),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=C.blender_env())
    try:
        deadline = time.time() + 120
        while len(cache.cached_frames(out)) < 3 and time.time() < deadline and p.poll() is None:
            time.sleep(0.2)
        assert p.poll() is None, "the job ended before the signal"
        p.send_signal(sig)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == sequence.EXIT_CANCELLED, stderr[-2000:]
    assert "Traceback" not in stderr and signal.Signals(sig).name in stderr
    s = C.summary_of(stdout)
    assert s["ok"] is False and s["code"] == sequence.EXIT_CANCELLED
    frames = cache.cached_frames(out)
    assert 3 <= len(frames) < 20000
    assert sorted(hits(out, frames)) == frames  # every frame it wrote is whole
    assert s["frames"] == frames  # and the summary names them


def _mount(*args):
    """Runs mount(8); skips the test where this user may not mount (not root, no CAP_SYS_ADMIN)."""
    p = subprocess.run(["mount", *args], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount here: {p.stderr.strip()}")


def _assert_refused(rc, s, err, words, out, before):
    assert rc == sequence.EXIT_UNWRITABLE, (rc, err[-2000:])
    assert "Traceback" not in err and words in err and s["code"] == sequence.EXIT_UNWRITABLE
    assert hits(out, before) == before  # no frame lost


def test_a_full_disk_exits_5_and_loses_nothing(blend, tmp_path):
    out = str(tmp_path / "disk")
    os.makedirs(out)
    _mount("-t", "tmpfs", "-o", "size=2m", "tmpfs", out)
    try:
        bake(blend, out, "1-2")
        before = hits(out, [1, 2])
        fd = os.open(os.path.join(out, "filler"), os.O_WRONLY | os.O_CREAT)
        try:
            while True:  # fill the disk
                os.write(fd, b"\0" * 4096)
        except OSError:
            pass
        finally:
            os.close(fd)
        rc, s, err = C.run_cli(["--frames", "1-4", "--no-reuse", "--out", out] + RES, blend=blend)
        _assert_refused(rc, s, err, "No space left on device", out, before)
        assert cache.cached_frames(out) == [1, 2]
    finally:
        subprocess.run(["umount", "-l", out])


def test_a_file_size_limit_exits_5_and_loses_nothing(blend, tmp_path):
    out = str(tmp_path / "out")
    bake(blend, out, "1-2")
    before = hits(out, [1, 2])
    size = os.path.getsize(os.path.join(out, cache.valid_entries(out, 1)["Suzanne"]["file"]))

    def limit():  # the object files do not fit; Blender's own start-up writes nothing this big
        resource.setrlimit(resource.RLIMIT_FSIZE, (size // 2, size // 2))

    rc, s, err = C.run_cli(["--frames", "1-4", "--no-reuse", "--out", out] + RES, blend=blend, preexec_fn=limit)
    _assert_refused(rc, s, err, "File too large", out, before)
    assert cache.cached_frames(out) == [1, 2]


def test_a_read_only_frames_folder_exits_5_and_loses_nothing(blend, tmp_path):
    out = str(tmp_path / "out")
    bake(blend, out, "1-2")
    before = hits(out, [1, 2])
    frames = os.path.join(out, "frames")
    _mount("--bind", frames, frames)  # root ignores permission bits: a read-only bind mount is read-only for all
    try:
        _mount("-o", "remount,ro,bind", frames)
        rc, s, err = C.run_cli(["--frames", "1-4", "--no-reuse", "--out", out] + RES, blend=blend)
        _assert_refused(rc, s, err, "Read-only file system", out, before)
    finally:
        subprocess.run(["umount", "-l", frames])
    assert cache.cached_frames(out) == [1, 2]
