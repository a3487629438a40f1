"""Per vertex against per pixel (issue 10): every comparison scene baked with the calibrated
PREVIEW and FINAL presets, shown once as the point attribute (renderer 'lucent', the same renders
as sweep.py's) and once through the add-on's per-pixel node group, read from its AOV 'lucent'
(renderer 'lucent_pixel'), both against the Cycles reference with report.py's metrics. Prints the
markdown table of docs/fidelity.md, "Per vertex and per pixel". /usr/bin/python3 pixel.py"""
import os

import harness
import metrics
import refs
import report
import sweep

PRESETS = ('PREVIEW', 'FINAL')


def jobs():
    out = []
    for s in refs.comparison_scenes():
        for preset in PRESETS:
            kw = dict(sweep.PRESETS[preset], model='calibrated')
            for renderer in ('lucent', 'lucent_pixel'):
                j = harness.job(s, renderer, sweep.LUCENT_SAMPLES, bake=kw)
                j['preset'] = preset
                out.append(j)
    return out


def table(js):
    rows = {}
    for j in js:
        ref_j = harness.job(j['scene'], 'cycles', refs.REF_SAMPLES)
        if not (harness.cached(ref_j) and harness.cached(j)):
            continue
        ref_b = report.binned(harness.load(ref_j)[0])
        mask = metrics.lit_mask(ref_b)
        e = metrics.errors(report.binned(harness.load(j)[0]), ref_b, mask)
        rows.setdefault(j['scene']['name'], {})[(j['preset'], j['renderer'])] = e
    cols = [(p, r) for p in PRESETS for r in ('lucent', 'lucent_pixel')]
    head = ' | '.join(f"{p} {'per pixel' if r == 'lucent_pixel' else 'per vertex'}" for p, r in cols)
    print(f"| scene | {head} |")
    print('|---' * (len(cols) + 1) + '|')
    for name, d in rows.items():
        cells = [f"{d[c]['rel_l1']:.2f} ({d[c]['si_rel_l1']:.2f})" if c in d else '-' for c in cols]
        print(f"| {name} | {' | '.join(cells)} |")


if __name__ == '__main__':
    js = jobs()
    harness.run(js, log=os.path.join(harness.CACHE, 'pixel.log'))
    table(js)
