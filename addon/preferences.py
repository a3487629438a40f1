"""Add-on preferences: engine threads, cache folder, memory budget."""

import bpy
from bpy.props import IntProperty, StringProperty

from . import contract, memory

ADDON_ID = __package__ or 'lucent'

# Threads and memory budget default to the bake contract's (contract.DEFAULTS).
DEFAULTS = {'threads': contract.DEFAULTS.threads, 'cache_dir': '',
            'memory_budget_mb': contract.DEFAULTS.memory_budget >> 20}
BUDGET_MIN_MB = 64


def clamp_budget_mb(mb):
    """A budget in MiB no larger than this machine's available memory (memory.available_bytes),
    and not below the preference's minimum: a budget the machine cannot give only moves the
    failure from a clear refusal to the system's OOM killer (issue 17)."""
    avail = memory.available_bytes()
    return int(mb) if avail is None else max(BUDGET_MIN_MB, min(int(mb), avail >> 20))


def _clamp_budget(self, context):
    clamped = clamp_budget_mb(self.memory_budget_mb)
    if clamped != self.memory_budget_mb:  # writing it calls this again, which then changes nothing
        self.memory_budget_mb = clamped


class LucentPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    threads: IntProperty(
        name="Threads", description="Engine threads (0: all cores); results never depend on it",
        default=DEFAULTS['threads'], min=0, max=1024)
    cache_dir: StringProperty(
        name="Cache Folder", description="Where Bake Sequence caches its frames (empty: //lucent_cache/ next to the "
                                         ".blend, or a temporary folder while the file is unsaved)",
        default="", subtype='DIR_PATH')
    memory_budget_mb: IntProperty(
        name="Memory Budget", description="Largest voxel grid or medium source a bake may allocate, in MiB; a "
                                          "larger one fails with an error instead of exhausting memory. At most "
                                          "the machine's available memory",
        default=DEFAULTS['memory_budget_mb'], min=BUDGET_MIN_MB, max=1 << 20, update=_clamp_budget)

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "threads")
        layout.prop(self, "cache_dir")
        layout.prop(self, "memory_budget_mb")


def get(context=None):
    """The preferences as a plain dict; defaults where the add-on was registered without
    addon_utils (e.g. `--addons`), which leaves no entry in preferences.addons."""
    context = context or bpy.context
    values = dict(DEFAULTS)
    addon = context.preferences.addons.get(ADDON_ID) if context and context.preferences else None
    if addon is not None and addon.preferences is not None:
        p = addon.preferences
        values.update(threads=p.threads, cache_dir=p.cache_dir, memory_budget_mb=p.memory_budget_mb)
    # A preference saved on a larger machine, or memory that has filled up since it was set.
    values['memory_budget_mb'] = clamp_budget_mb(values['memory_budget_mb'])
    return values


classes = (LucentPreferences,)
