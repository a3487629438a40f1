"""Issue 13: one visibility rule (gather.skip_reason, docs/lights.md) decides which lights and
objects count, for Bake Frame, the live preview, Bake Sequence and the command line alike; what it
leaves out is noted, and a zero-energy light is reported as such."""

import bpy
import pytest

from conftest import add_sphere, add_sun, translucent_material


def _lights(scene, for_render):
    from lucent import gather
    notes = []
    obs = gather.light_objects(scene, bpy.context.evaluated_depsgraph_get(), for_render, notes)
    return sorted(o.name for o in obs), notes


def test_the_same_lights_for_the_viewport_and_the_render(scene):
    add_sun('shown')
    add_sun('eye').hide_set(True)
    add_sun('camera').hide_render = True
    coll = bpy.data.collections.new('off in renders')
    scene.collection.children.link(coll)
    s = add_sun('in collection')
    scene.collection.objects.unlink(s)
    coll.objects.link(s)
    coll.hide_render = True
    viewport, render = _lights(scene, False), _lights(scene, True)
    assert viewport == render
    names, notes = viewport
    assert names == ['shown']
    assert "light 'eye' is hidden in the viewport: skipped" in notes
    assert "light 'camera' is disabled in renders: skipped" in notes
    assert "light 'in collection' is disabled in renders: skipped" in notes


def test_hidden_lucent_objects_are_skipped_with_a_note(scene):
    from lucent import pipeline, writeback
    m = translucent_material()
    shown, hidden = add_sphere(material=m), add_sphere(location=(1, 0, 0), material=m)
    shown.lucent.enabled = hidden.lucent.enabled = True
    hidden.hide_set(True)
    add_sun()
    jobs, fr = pipeline.gather_frame(scene, bpy.context.evaluated_depsgraph_get())
    assert [j.object for j in jobs] == [shown.name]
    assert f"'{hidden.name}' is hidden in the viewport: skipped" in fr.messages
    # Bake Frame, and the sequence bake, follow the same rule.
    assert bpy.ops.lucent.bake_frame() == {'FINISHED'}
    assert writeback.read_radiance(shown) is not None and writeback.read_radiance(hidden) is None


def test_sequence_bake_sees_the_same_objects(scene, tmp_path):
    from lucent import sequence
    m = translucent_material()
    shown, hidden = add_sphere(material=m), add_sphere(location=(1, 0, 0), material=m)
    shown.lucent.enabled = hidden.lucent.enabled = True
    hidden.hide_render = True
    add_sun()
    job = sequence.SequenceJob(bpy.context, [1], cache_root=str(tmp_path)).prepare()
    assert [o.name for o in job.objects] == [shown.name]


def test_a_zero_energy_light_is_reported_as_such(scene):
    from lucent import gather, pipeline
    ob = add_sphere(material=translucent_material())
    ob.lucent.enabled = True
    add_sun('dark', energy=0.0)
    scene.world = None  # no lamp lights the object, so a world would (gather.scene_lights)
    with pytest.raises(gather.NoLightsError, match="light 'dark' has zero energy") as e:
        pipeline.gather_frame(scene, bpy.context.evaluated_depsgraph_get())
    assert 'no visible lights' not in str(e.value)
