"""Render (or load from the cache) the Cycles fit slabs: five thicknesses x FIT_ALBEDOS, 16x16 px
of the central 2 cm at SAMPLES spp. Prints the mean exit radiance per slab and channel."""
import os

import numpy as np

import harness
import scenes

SAMPLES = int(os.environ.get('FID_FIT_SAMPLES', 256))


def fit_jobs():
    return [harness.job(s, 'cycles', SAMPLES) for s in scenes.fit_scenes()]


def slab_table():
    """[(albedo, thickness, mean RGB (3,), standard error RGB (3,), render seconds)]."""
    rows = []
    for s, j in zip(scenes.fit_scenes(), fit_jobs()):
        px, info = harness.load(j)
        rgb = px[..., :3].reshape(-1, 3).astype(np.float64)
        rows.append((s['materials'][0]['color'][0], s['geometry']['size'][2], rgb.mean(0),
                     rgb.std(0) / np.sqrt(len(rgb)), info['render_s']))
    return rows


if __name__ == '__main__':
    harness.run(fit_jobs(), log=os.path.join(harness.CACHE, 'fit.log'))
    for a, t, m, e, dt in slab_table():
        print(f"A={a:.2f} T={t * 1000:5.1f} mm  L={m}  se/L={e / np.maximum(m, 1e-30)}  {dt:.1f} s")
