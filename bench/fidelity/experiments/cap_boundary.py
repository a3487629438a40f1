"""Three measured alternatives to the diffusion model's walk-cap floor and boundary (issue 11), on
every comparison scene at 64 (PREVIEW, per pixel), against the cached Cycles 1024 spp references:

  * floors: one solve at absorption floor b, for b = 0 ... 1/64 (the default is 1/224.4); with these
    renders as a basis, the best linear combination sum_j c_j L(b_j) of 1-3 floors (an L1 fit on
    all scenes, or on the slabs only), since the bake is linear in its sources;
  * erlang: the walk cap as m chained stages at floor b = m/K (stage j+1's source is b sigma_t
    phi_j; the sum of the stages is the fluence of walks weighted by P(Poisson(b k) < m), a step at
    k = K of width K/sqrt(m); m = 1 is the default floor); K = 256 is Cycles' BSSRDF_MAX_BOUNCES;
  * eta1: an index-matched boundary (Robin A = 1, entry Ft = 1), as Cycles 3.4's random walk
    enters with a cosine lobe and ends at the first surface hit (subsurface_random_walk.h).

The engine changes are experiment-only environment switches in cap_boundary_engine.patch (apply it
to a scratch checkout of commit 6f41854, build it, point LUCENT_BUILD at that build). 'default' is
models.py's current diffusion tag: the table in docs/fidelity.md was measured with diffusion-v3, the
model before the index-matched boundary that this experiment led to. Run from bench/fidelity:
  LUCENT_BUILD=/path/to/patched/build /usr/bin/python3 experiments/cap_boundary.py [render] [report]
Results: docs/fidelity.md, "The walk cap and the boundary, three alternatives measured"."""
import itertools
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
import metrics  # noqa: E402
import models  # noqa: E402
import refs  # noqa: E402
import report  # noqa: E402

FLOORS = (0.0, 1 / 1024, 1 / 512, 1 / 256, 1 / 128, 1 / 64)
# (label, stages m, K, eta override or None)
ERLANG = [('erlang m=%d' % m, m, 256.0, None) for m in (2, 4, 8)]
ETA1 = [('eta1 b=1/224.4', 1, 224.44, '1.0'), ('eta1 b=1/128', 1, 128.0, '1.0'), ('eta1 erlang m=4', 4, 256.0, '1.0')]


def job(s, m, K, eta):
    tag = f'diffusion-v3-erlang{m}-{K:g}' + (f'-eta{eta}' if eta else '')
    return harness.job(dict(s, _engine=tag), 'lucent_pixel', models.sweep.LUCENT_SAMPLES,
                       bake=models.bake_of('diffusion', 64))


def floor_job(s, b):
    return harness.job(dict(s, _engine=f'diffusion-v3-floor{b:.8f}'), 'lucent_pixel', models.sweep.LUCENT_SAMPLES,
                       bake=models.bake_of('diffusion', 64))


def render():
    sc = refs.comparison_scenes()
    env = harness.BLENDER_ENV
    for b in FLOORS:
        env.pop('LUCENT_EXP_STAGES', None), env.pop('LUCENT_EXP_ETA', None)
        env['LUCENT_EXP_FLOOR'] = repr(b)
        harness.run([floor_job(s, b) for s in sc])
    for _, m, K, eta in ERLANG + ETA1:
        env['LUCENT_EXP_FLOOR'], env['LUCENT_EXP_STAGES'] = repr(m / K), str(m)
        if eta:
            env['LUCENT_EXP_ETA'] = eta
        else:
            env.pop('LUCENT_EXP_ETA', None)
        harness.run([job(s, m, K, eta) for s in sc])


def load():
    out = {}
    for s in refs.comparison_scenes():
        ref = report.binned(harness.load(harness.job(s, 'cycles', refs.REF_SAMPLES))[0])
        imgs = {'default': report.binned(harness.load(models.job(s, 'diffusion', 64))[0])}
        imgs.update({f'b={b:.5f}': report.binned(harness.load(floor_job(s, b))[0]) for b in FLOORS})
        imgs.update({lab: report.binned(harness.load(job(s, m, K, eta))[0]) for lab, m, K, eta in ERLANG + ETA1})
        out[s['name']] = (ref, metrics.lit_mask(ref), imgs)
    return out


def rel_l1(x, ref, mask):
    return metrics.errors(x, ref, mask)['rel_l1']


def l1_fit(data, names, labels):
    """c minimizing the summed per-scene relative L1 of sum_j c_j image_j (IRLS)."""
    A, y = [], []
    for n in names:
        ref, mask, imgs = data[n]
        R = ref[..., :3][mask].ravel()
        A.append(np.stack([imgs[lab][..., :3][mask].ravel() / R.sum() for lab in labels], 1))
        y.append(R / R.sum())
    A, y = np.concatenate(A), np.concatenate(y)
    c = np.linalg.lstsq(A, y, rcond=None)[0]
    for _ in range(30):
        w = 1 / np.maximum(np.abs(A @ c - y), 1e-6 * y.mean())
        c = np.linalg.lstsq(A * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
    return c


def combined(data, n, labels, c):
    ref, mask, imgs = data[n]
    x = np.maximum(sum(ci * imgs[lab] for ci, lab in zip(c, labels)), 0)
    return rel_l1(x, ref, mask)


def summary():
    data = load()
    names = list(data)
    short = [n.replace('_a0.9', '').replace('slab_', '') for n in names]
    print('| setting | ' + ' | '.join(short) + ' | mean | mean at the best global scale (scale) |')
    print('|---' * (len(names) + 3) + '|')
    rows = ['default'] + [f'b={b:.5f}' for b in FLOORS] + [lab for lab, *_ in ERLANG + ETA1]
    for lab in rows:
        e = [rel_l1(data[n][2][lab], data[n][0], data[n][1]) for n in names]
        best = min((np.mean([rel_l1(c * data[n][2][lab], data[n][0], data[n][1]) for n in names]), c)
                   for c in np.exp(np.linspace(np.log(0.3), np.log(2.0), 60)))
        cells = ' | '.join(f'{v:.2f}' for v in e)
        print(f"| {lab} | {cells} | {np.mean(e):.3f} | {best[0]:.3f} ({best[1]:.2f}) |")
    floors = [f'b={b:.5f}' for b in FLOORS]
    slabs = [n for n in names if n.startswith('slab')]
    for m in (2, 3):
        for train_name, train in (('all scenes', names), ('slabs', slabs)):
            best = None
            for labels in itertools.combinations(floors, m):
                c = l1_fit(data, train, labels)
                e = [combined(data, n, labels, c) for n in names]
                if best is None or np.mean(e) < best[0]:
                    best = (np.mean(e), labels, c, e)
            mean, labels, c, e = best
            terms = ' + '.join(f'{ci:.3f} L({lab[2:]})' for ci, lab in zip(c, labels))
            print(f"| best {m} floors, fit on {train_name}: {terms} | " + ' | '.join(f'{v:.2f}' for v in e) +
                  f" | {mean:.3f} | |")


if __name__ == '__main__':
    stages = sys.argv[1:] or ['render', 'report']
    if 'render' in stages:
        render()
    if 'report' in stages:
        summary()
