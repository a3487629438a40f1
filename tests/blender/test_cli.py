"""The headless command (addon/cli.py, docs/cli.md): failure codes, chunking, the JSON summary.
Each case runs cli.py in a fresh headless Blender, as a render farm would."""
import os

import pytest

import _seq_common as C

C.enable()

import bpy  # noqa: E402
from lucent import cache, sequence  # noqa: E402


@pytest.fixture(scope="module")
def blends(tmp_path_factory):
    """Three saved scenes: the demo, the demo without lights or world (a lamp-less scene is lit by its
    world, gather.scene_lights), the demo with Lucent disabled."""
    d = tmp_path_factory.mktemp("blends")
    C.demo_scene()
    paths = {"demo": str(d / "demo.blend")}
    bpy.ops.wm.save_as_mainfile(filepath=paths["demo"], copy=True)
    for o in [o for o in bpy.context.scene.objects if o.type == "LIGHT"]:
        bpy.data.objects.remove(o)
    bpy.context.scene.world = None
    paths["dark"] = str(d / "dark.blend")
    bpy.ops.wm.save_as_mainfile(filepath=paths["dark"], copy=True)
    C.demo_scene()
    bpy.data.objects["Suzanne"].lucent.enabled = False
    paths["off"] = str(d / "off.blend")
    bpy.ops.wm.save_as_mainfile(filepath=paths["off"], copy=True)
    return paths


RES = ["--resolution", str(C.RES)]


def test_chunk_bakes_its_part_and_prints_a_json_summary(blends, tmp_path):
    out = str(tmp_path / "out")
    rc, s, err = C.run_cli(["--frames", "1-8", "--chunk", "2/4", "--out", out] + RES, blend=blends["demo"])
    assert rc == 0, err[-2000:]
    assert s["ok"] is True and s["code"] == 0
    assert s["frames"] == [3, 4] and s["objects"] == ["Suzanne"]
    assert cache.cached_frames(out) == [3, 4]
    for rec in s["per_frame"]:
        assert rec["objects"]["Suzanne"]["status"] == "baked"
        for k in ("gather_ms", "voxelize_ms", "rsm_ms", "solve_ms", "total_ms", "cache_write_ms"):
            assert rec["stages_ms"][k] >= 0
        assert rec["total_ms"] > 0
    assert os.path.isfile(os.path.join(out, "summary_0003-0004.json"))
    # The next chunk, same folder: disjoint frames, its own summary, nothing overwritten.
    rc, s2, err = C.run_cli(["--frames", "1-8", "--chunk", "3/4", "--out", out] + RES, blend=blends["demo"])
    assert rc == 0, err[-2000:]
    assert s2["frames"] == [5, 6] and cache.cached_frames(out) == [3, 4, 5, 6]


@pytest.mark.parametrize("case, args, code, words", [
    ("bad range", ["--frames", "9-2"], sequence.EXIT_USAGE, "frame range"),
    ("bad chunk", ["--frames", "1-4", "--chunk", "5/4"], sequence.EXIT_USAGE, "chunk"),
    ("bad resolution", ["--frames", "1", "--resolution", "2"], sequence.EXIT_USAGE, "resolution"),
    ("unknown flag", ["--frames", "1", "--fast"], sequence.EXIT_USAGE, "arguments"),
    ("missing object", ["--frames", "1", "--objects", "Suzanne,Ghost"], sequence.EXIT_NO_OBJECTS, "Ghost"),
])
def test_failures_exit_with_their_code_and_a_message(blends, tmp_path, case, args, code, words):
    out = str(tmp_path / "out")
    rc, s, err = C.run_cli(RES + args + ["--out", out], blend=blends["demo"])  # args win over RES
    assert rc == code, (case, rc, err[-1500:])
    assert "lucent: error:" in err and words in err
    assert s is not None and s["ok"] is False and s["code"] == code
    assert cache.cached_frames(out) == []


def test_scene_failures(blends, tmp_path):
    out = str(tmp_path / "out")
    rc, s, err = C.run_cli(["--frames", "1", "--out", out] + RES, blend=blends["dark"])
    assert rc == sequence.EXIT_NO_LIGHTS and "light" in err
    rc, s, err = C.run_cli(["--frames", "1", "--out", out] + RES, blend=blends["off"])
    assert rc == sequence.EXIT_NO_OBJECTS and "enabled" in err
    rc, s, err = C.run_cli(["--frames", "1", "--out", out] + RES)  # no .blend and no --demo
    assert rc == sequence.EXIT_USAGE and ".blend" in err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, s, err = C.run_cli(["--frames", "1", "--out", str(blocker / "out")] + RES, blend=blends["demo"])
    assert rc == sequence.EXIT_UNWRITABLE and "not writable" in err
    assert cache.cached_frames(out) == []


def test_a_killed_job_leaves_no_frame_that_looks_complete(blends, tmp_path):
    # The job is stopped by its timeout partway; every frame with a manifest must be complete.
    out = str(tmp_path / "out")
    try:
        # Far more frames than 12 s can bake, whatever the machine: the timeout always cuts it short.
        C.run_cli(["--frames", "1-20000", "--out", out, "--resolution", "48"], blend=blends["demo"], timeout=12)
    except Exception:
        pass
    frames = cache.cached_frames(out)
    for f in frames:
        doc = cache.read_manifest(out, f)
        r, status = cache.lookup(out, "Suzanne", f, key=doc["objects"]["Suzanne"]["hash"])
        assert status == "hit"
    assert frames and len(frames) < 20000  # some frames finished, the job did not


def test_demo_bakes_renders_and_tiles_a_contact_sheet(tmp_path):
    # What `make demo` runs, at 2 frames and 48 px: playback must drive the EEVEE render.
    out = str(tmp_path / "demo")
    rc, s, err = C.run_cli(["--demo", "--frames", "1,12", "--out", out, "--render", "--render-size", "48"] + RES)
    assert rc == 0, err[-2000:]
    assert s["render"]["playback"] == {"Suzanne": "hit"}
    assert len(s["render"]["frames_ms"]) == 2
    imgs = []
    for f in (1, 12):
        img = bpy.data.images.load(os.path.join(out, "render", f"frame_{f:04d}.png"), check_existing=False)
        import numpy as np
        px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        imgs.append(px.reshape(48, 48, 4)[..., :3])
    assert imgs[0].max() > 0.3  # Suzanne's glow, not a black frame
    assert abs(imgs[0] - imgs[1]).max() > 0.05  # she bends between the frames
    assert os.path.getsize(os.path.join(out, "contact_sheet.png")) > 1000
