"""The Scene panel's backend setting reaches the engine: bake_frame and the live-preview step bake
with backend='gpu' inside Blender, before and after an EEVEE render (Blender's own GL context and
the engine's coexist), and the attribute agrees with backend='cpu' within the tolerances of
docs/gpu.md. The DRAFT preset sets model='calibrated', so this also runs the calibrated model on
the GPU. Skipped where no headless GL 4.3 context exists (the engine's message says why)."""

import os
import tempfile

import bpy
import numpy as np
import pytest

from conftest import add_sphere, add_sun, translucent_material


def _gpu_or_skip():
    from lucent import bridge
    try:
        return bridge.native().gpu_info()
    except (RuntimeError, AttributeError) as e:
        pytest.skip(f"gpu backend unavailable: {e}")


@pytest.fixture
def lit(scene):
    ob = add_sphere(radius=0.05, material=translucent_material(), segments=24, rings=12)
    ob.lucent.enabled = True
    add_sun(energy=5.0, rotation=(0.4, 0.2, 0.0))
    scene.lucent.preset = 'DRAFT'
    return ob


def _bake(backend, recorder=None):
    from lucent import writeback
    sc = bpy.context.scene
    sc.lucent.backend = backend.upper()
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}, sc.lucent.last_message
    ob = next(o for o in sc.objects if o.type == 'MESH')
    return writeback.read_radiance(ob).copy()


def _render_eevee(scene):
    cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam'))
    scene.collection.objects.link(cam)
    cam.location = (0, 0, 1)
    scene.camera = cam
    scene.render.engine = 'BLENDER_EEVEE'
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.render.resolution_percentage = 100
    scene.eevee.taa_render_samples = 1
    scene.render.filepath = os.path.join(tempfile.mkdtemp(prefix='lucent_gpu_'), 'r.png')
    assert bpy.ops.render.render(write_still=True) == {'FINISHED'}


def _close(gpu, cpu):
    # Sampled radiance: rel 1e-3 (floor 1e-6 of the max) on at least 99% of the values
    # (silhouette texels may tie differently: docs/gpu.md).
    scale = max(float(cpu.max()), 1e-30)
    rel = np.abs(gpu - cpu) / np.maximum(np.abs(cpu), 1e-6 * scale)
    return float(np.mean(rel > 1e-3)), float(rel.max())


def test_backend_setting_reaches_engine_before_and_after_eevee(lit, monkeypatch):
    info = _gpu_or_skip()
    from lucent import bridge
    seen = []
    real = bridge.bake

    def spy(job, settings, progress=None):
        seen.append(settings.backend.lower())
        return real(job, settings, progress=progress)
    monkeypatch.setattr(bridge, 'bake', spy)

    cpu = _bake('cpu')
    gpu_before = _bake('gpu')
    assert seen == ['cpu', 'gpu']
    assert cpu.max() > 0
    frac, worst = _close(gpu_before, cpu)
    print(f'RESULT gpu backend in blender ({info}): off fraction {frac:.4f} worst rel {worst:.3g}')
    assert frac <= 0.01

    _render_eevee(bpy.context.scene)
    gpu_after = _bake('gpu')
    assert np.array_equal(gpu_after, gpu_before), "the gpu bake changed after EEVEE started"
    _render_eevee(bpy.context.scene)  # and EEVEE still renders after the engine's context ran


def test_live_preview_step_uses_the_gpu_backend(lit, monkeypatch):
    _gpu_or_skip()
    from lucent import bridge, handlers
    seen = []
    real = bridge.bake

    def spy(job, settings, progress=None):
        seen.append(settings.backend.lower())
        return real(job, settings, progress=progress)
    monkeypatch.setattr(bridge, 'bake', spy)
    sc = bpy.context.scene
    sc.lucent.backend = 'GPU'
    sc.lucent.debounce = 0.0
    handlers.reset()
    assert handlers.step(sc, bpy.context.evaluated_depsgraph_get(), force=True) == 'baked', sc.lucent.last_message
    assert seen and set(seen) == {'gpu'}
