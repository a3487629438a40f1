"""The three models side by side (issue 11): every comparison scene baked with paper, calibrated and
diffusion at 32, 48, 64, 96 and 128 voxels (the PREVIEW preset otherwise, one thread), shown per
pixel through the add-on's node group (renderer 'lucent_pixel') and scored against the Cycles
1024 spp reference: relative L1, its scale-invariant variant and the hue error (metrics.hue_error),
with Cycles at 64 spp and EEVEE beside them. Writes cache/models.json, docs/images/fidelity_convergence.png,
docs/images/fidelity_models_pareto.png and docs/images/fidelity_models_side_by_side.png, and prints the
markdown tables of docs/fidelity.md, "Three models".
/usr/bin/python3 models.py [render] [time] [report]  (default all)."""
import json
import math
import os
import sys
import time

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

import harness  # noqa: E402
import metrics  # noqa: E402
import refs  # noqa: E402
import report  # noqa: E402
import sweep  # noqa: E402

MODELS = ('paper', 'calibrated', 'diffusion')
# The cache key holds the scene and the bake's settings, not the engine: a change of the engine that
# changes a model's image gets a new tag here. diffusion v2: the walk-cap absorption floor and the
# 1e-3 tolerance of bake_stage_settings (diffusion_stage.h); v3: the staircase factor of
# diffusion_radiance (diffusion.h); v4: the bake's index-matched boundary and no staircase factor
# (diffusion_stage.h); v5: the staircase factor back where D / h > 0.4 (staircase_weight, diffusion.cpp);
# v6: the sources at the cosine-entry depth 2 / (3 sigma_t') (DiffusionMedium::entry_depth).
# The v1 renders (b = 0, no staircase factor, the IOR's boundary) stay as
# 'diffusion_b0', the measurement of what the floor does.
ENGINE_TAG = {'diffusion': 'diffusion-v6'}
LABELS = MODELS + ('diffusion_b0',)
RESOLUTIONS = (32, 48, 64, 96, 128)
COLOURS = {'paper': 'C1', 'calibrated': 'C0', 'diffusion': 'C2', 'diffusion_b0': 'C7'}
IMAGES = report.IMAGES


def bake_of(model, res):
    return dict(sweep.PRESETS['PREVIEW'], resolution=res, model=model, threads=1)


def job(s, label, res):
    model = 'diffusion' if label == 'diffusion_b0' else label
    key_scene = dict(s, _engine=ENGINE_TAG[model]) if model in ENGINE_TAG and label == model else s
    j = harness.job(key_scene, 'lucent_pixel', sweep.LUCENT_SAMPLES, bake=bake_of(model, res))
    j['model'], j['res'] = label, res
    return j


def jobs(scenes=None, labels=MODELS):
    return [job(s, label, res) for s in scenes or refs.comparison_scenes() for label in labels for res in RESOLUTIONS]


def cpu_times(repeat=1):
    """Thread CPU time (ms) of each job's bake, re-run in plain Python with one thread (the engine then
    computes on the calling thread, so time.thread_time is the bake's own cost, which the load of
    this shared machine's other users barely changes; wall time under a load of 6-10 varies 2-5x).
    Best of `repeat` (1: CPU time varies far less than wall time here). Writes cache/models_cpu.json {key: ms}."""
    import timing
    harness.run(timing.dump_jobs(), log=os.path.join(harness.CACHE, 'dump.log'))
    path = os.path.join(harness.CACHE, 'models_cpu.json')
    out = json.load(open(path)) if os.path.exists(path) else {}
    for j in jobs():
        if j['key'] in out:
            continue
        v, t, tm, media, light = timing.inputs({k: x for k, x in j['scene'].items() if k != '_engine'})
        best = float('inf')
        for _ in range(repeat):
            t0 = time.thread_time()
            timing.bake_kw(timing.ln, v, t, [light], media=media, triangle_media=tm if len(media) > 1 else None,
                           **j['bake'])
            best = min(best, (time.thread_time() - t0) * 1000)
        out[j['key']] = best
        print(j['scene']['name'], j['model'], j['res'], f"{best:.1f} ms", flush=True)
        with open(path, 'w') as f:
            json.dump(out, f, indent=1)
    return out


def score(px, ref_b, mask):
    b = report.binned(px)
    e = metrics.errors(b, ref_b, mask)
    e['hue'] = metrics.hue_error(b, ref_b, mask)
    return e


def collect():
    """{scene: {'backlit', 'eevee', 'cycles64', 'cycles16', 'noise', 'models': {model: {res: errors + ms}}}}"""
    out = {}
    js = jobs(labels=LABELS)
    p = os.path.join(harness.CACHE, 'models_cpu.json')
    cpu = json.load(open(p)) if os.path.exists(p) else {}
    for s in refs.comparison_scenes():
        ref_j = harness.job(s, 'cycles', refs.REF_SAMPLES)
        if not harness.cached(ref_j):
            continue
        ref_b = report.binned(harness.load(ref_j)[0])
        mask = metrics.lit_mask(ref_b)
        d = {'backlit': s['backlit'], 'pixels': int(mask.sum()), 'models': {}}
        for label, j in (('eevee', harness.job(s, 'eevee', refs.EEVEE_SAMPLES)),
                         ('cycles64', harness.job(s, 'cycles', 64)), ('cycles16', harness.job(s, 'cycles', 16))):
            if harness.cached(j):
                px, info = harness.load(j)
                d[label] = dict(score(px, ref_b, mask), s=info['render_s'])
        for j in js:
            if j['scene']['name'] != s['name'] or not harness.cached(j):
                continue
            px, info = harness.load(j)
            e = score(px, ref_b, mask)
            e['wall_ms'] = info['times']['total_ms']
            e['ms'] = cpu.get(j['key'], float('nan'))
            e['solve_ms'] = info['times'].get('solve_ms', 0.0)
            d['models'].setdefault(j['model'], {})[j['res']] = e
        out[s['name']] = d
    with open(os.path.join(harness.CACHE, 'models.json'), 'w') as f:
        json.dump(out, f, indent=1, default=float)
    return out


def f2(x):
    return '–' if x is None or not np.isfinite(x) else f"{x:.2f}"


def cell(e):
    return f"{f2(e['rel_l1'])} ({f2(e['si_rel_l1'])})" if e else '–'


def tables(per):
    print("\n### Three models at PREVIEW (64³), per pixel: relative L1 (scale-invariant) and hue error (degrees)\n")
    print("| scene | lit | EEVEE | paper | calibrated | diffusion | diffusion b = 0 | Cycles 64 spp | "
          "hue: EEVEE | paper | calibrated | diffusion | diffusion b = 0 | Cycles 64 spp |")
    print('|---' * 14 + '|')
    for n, d in per.items():
        m = {k: v.get(64) for k, v in d['models'].items()}
        hue = [d.get('eevee', {}).get('hue')] + [(m.get(k) or {}).get('hue') for k in LABELS]
        hue.append(d.get('cycles64', {}).get('hue'))
        print(f"| {n} | {'back' if d['backlit'] else 'front/side'} | {cell(d.get('eevee'))} | "
              + ' | '.join(cell(m.get(k)) for k in LABELS) + f" | {cell(d.get('cycles64'))} | "
              + ' | '.join(f"{h:.1f}" if h is not None and np.isfinite(h) else '–' for h in hue) + ' |')
    print("\n### Convergence: relative L1 against Cycles at 32 / 48 / 64 / 96 / 128 voxels\n")
    print("| scene | " + ' | '.join(LABELS) + " |")
    print('|---' * (len(LABELS) + 1) + '|')
    for n, d in per.items():
        cells = []
        for k in LABELS:
            r = d['models'].get(k, {})
            cells.append(' / '.join(f2(r[res]['rel_l1']) if res in r else '–' for res in RESOLUTIONS))
        print(f"| {n} | " + ' | '.join(cells) + ' |')
    print("\n### Time per frame (bake, ms of thread CPU, one thread)\n")
    print("| scene | " + ' | '.join(f"{k} {r}" for k in MODELS for r in (32, 64, 128)) + " |")
    print('|---' * 10 + '|')
    for n, d in per.items():
        print(f"| {n} | " + ' | '.join(f"{d['models'].get(k, {}).get(r, {}).get('ms', float('nan')):.0f}"
                                         for k in MODELS for r in (32, 64, 128)) + ' |')


def convergence_plot(per):
    names = list(per)
    cols = 5
    rows = (len(names) + cols - 1) // cols
    fig, axs = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.4 * rows), squeeze=False)
    for ax, n in zip(axs.ravel(), names):
        d = per[n]
        for k in LABELS:
            r = d['models'].get(k, {})
            xs = [res for res in RESOLUTIONS if res in r]
            ax.plot(xs, [r[x]['rel_l1'] for x in xs], 'o-' if k in MODELS else 'x:', ms=3, color=COLOURS[k],
                    label=k.replace('_b0', ' b = 0'))
        if 'eevee' in d:
            ax.axhline(d['eevee']['rel_l1'], color='m', lw=0.8, ls=':', label='EEVEE')
        if 'cycles64' in d:
            ax.axhline(d['cycles64']['rel_l1'], color='r', lw=0.8, ls='--', label='Cycles 64 spp')
        ax.set_xscale('log')
        ax.set_xticks(RESOLUTIONS)
        ax.set_xticklabels([str(r) for r in RESOLUTIONS], fontsize=6)
        ax.minorticks_off()
        ax.set_ylim(0, min(1.6, max(1.0, ax.get_ylim()[1])))
        ax.set_title(n, fontsize=8)
        ax.tick_params(labelsize=6)
    for ax in axs.ravel()[len(names):]:
        ax.axis('off')
    axs[0][0].legend(fontsize=5)
    fig.supxlabel('voxels on the longest axis', fontsize=8)
    fig.supylabel('relative L1 vs Cycles 1024 spp', fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(IMAGES, 'fidelity_convergence.png'), dpi=80)
    plt.close(fig)


def pareto_points(per):
    """[(setting, mean ms, mean rel. L1 over the scenes)] for every (model, resolution)."""
    pts = []
    for k in MODELS:
        for res in RESOLUTIONS:
            es = [d['models'][k][res] for d in per.values() if res in d['models'].get(k, {})]
            if len(es) == len(per):
                pts.append((f"{k}/{res}", float(np.mean([e['ms'] for e in es])),
                            float(np.mean([e['rel_l1'] for e in es]))))
    return pts


def front(pts):
    out, best = [], float('inf')
    for p in sorted(pts, key=lambda p: p[1]):
        if p[2] < best:
            out.append(p)
            best = p[2]
    return out


def pareto_plot(per):
    groups = {'all scenes': per, 'thick (bunny, dragon, slab 10/16 mm, skin_ears)':
              {n: d for n, d in per.items() if n in ('bunny', 'dragon', 'slab_t10mm_a0.9', 'slab_t16mm_a0.9',
                                                      'skin_ears')}}
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, (title, sub) in zip(axs, groups.items()):
        pts = pareto_points(sub)
        for name, ms, e in pts:
            ax.scatter(ms, e, s=14, c=COLOURS[name.split('/')[0]])
            ax.annotate(name.split('/')[1], (ms, e), fontsize=5)
        fr = front(pts)
        if fr:
            ax.plot([p[1] for p in fr], [p[2] for p in fr], 'k--', lw=0.8)
        for k in MODELS:
            ax.scatter([], [], c=COLOURS[k], label=k)
        ax.set_xscale('log')
        ax.set_xlabel('mean time per frame (ms, one thread)')
        ax.set_ylabel('mean relative L1')
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(os.path.join(IMAGES, 'fidelity_models_pareto.png'), dpi=90)
    plt.close(fig)
    print("\n### Pareto front over the three models (mean over all scenes)\n")
    print("| setting | mean ms | mean rel. L1 |\n|---|---|---|")
    for name, ms, e in front(pareto_points(per)):
        print(f"| {name} | {ms:.0f} | {e:.2f} |")
    thick = groups['thick (bunny, dragon, slab 10/16 mm, skin_ears)']
    print("\nThick scenes, every setting (mean ms, mean rel. L1): " +
          ', '.join(f"{name} {ms:.0f} / {e:.2f}" for name, ms, e in sorted(pareto_points(thick))))


def side_by_side(names=('bunny', 'dragon', 'sphere_side', 'skin_ears', 'candle', 'bunny_side', 'shell_ear')):
    scs = {s['name']: s for s in refs.comparison_scenes()}
    names = [n for n in names if n in scs and harness.cached(harness.job(scs[n], 'cycles', refs.REF_SAMPLES))]
    heads = ('Cycles 1024 spp', 'EEVEE', 'paper 64', 'calibrated 64', 'diffusion 64')
    fig, axs = plt.subplots(len(names), len(heads), figsize=(1.6 * len(heads), 1.25 * len(names)), squeeze=False)
    for r, n in enumerate(names):
        s = scs[n]
        ref, _ = harness.load(harness.job(s, 'cycles', refs.REF_SAMPLES))
        imgs = [ref]
        ej = harness.job(s, 'eevee', refs.EEVEE_SAMPLES)
        imgs.append(harness.load(ej)[0] if harness.cached(ej) else np.zeros_like(ref))
        for k in MODELS:
            j = job(s, k, 64)
            imgs.append(harness.load(j)[0] if harness.cached(j) else np.zeros_like(ref))
        a = ref[..., 3] > 0.5
        expo = 1.0 / max(np.percentile(ref[..., :3][a], 99), 1e-9) if a.any() else 1.0
        for c, im in enumerate(imgs):
            ax = axs[r][c]
            ax.imshow(metrics.to_srgb8(im, expo), interpolation='nearest')
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(heads[c], fontsize=6)
            if c == 0:
                ax.set_ylabel(n, fontsize=6)
    fig.tight_layout(pad=0.2)
    fig.savefig(os.path.join(IMAGES, 'fidelity_models_side_by_side.png'), dpi=110)
    plt.close(fig)

def optical_sizes():
    """{scene: X}: the optical size X = sigma_tr * mean chord 4V/A of each harness scene, with sigma_tr
    of its most transmissive channel (contract.optical_size, the auto quality's input)."""
    sys.path.insert(0, os.path.join(harness.ROOT, 'addon'))
    import contract
    return {s['name']: contract.optical_size(sweep.media_of(s), sweep.chord_of(s)) for s in refs.comparison_scenes()}


def auto_table(per, presets=(('DRAFT', 32), ('PREVIEW', 64), ('FINAL', 128)), model='diffusion', slack=0.05):
    """contract.AUTO_QUALITY from the measurements: for each harness scene's X, the cheapest preset
    whose largest rel. L1 over the scenes with X within a factor 2 is within `slack` of FINAL's
    there (0.05: below the references' own noise, 0.01-0.11). Printed as a Python literal."""
    xs = optical_sizes()
    rows = []
    for x in sorted(set(xs.values())):
        near = [n for n, xn in xs.items() if x / 2 <= xn <= 2 * x and n in per]
        bound = {p: max(per[n]['models'][model][r]['rel_l1'] for n in near) for p, r in presets}
        pick = next(p for p, _ in presets if bound[p] <= bound['FINAL'] + slack)
        rows.append((x, pick, bound))
    print("\n### Auto quality: the cheapest preset within 0.05 of FINAL's error bound at the object's optical size\n")
    print("| X = sigma_tr * chord | scenes within 2x | DRAFT bound | PREVIEW bound | FINAL bound | pick |")
    print("|---|---|---|---|---|---|")
    for x, pick, b in rows:
        near = ', '.join(sorted(n for n, xn in xs.items() if x / 2 <= xn <= 2 * x))
        print(f"| {x:.2f} | {near} | {b['DRAFT']:.2f} | {b['PREVIEW']:.2f} | {b['FINAL']:.2f} | {pick} |")
    # Bins: each pick holds up to the midpoint (in log X) to the next measured X.
    lit = []
    for (x, pick, _), nxt in zip(rows, rows[1:] + [None]):
        edge = math.sqrt(x * nxt[0]) if nxt else math.inf
        if lit and lit[-1][1] == pick:
            lit[-1] = (edge, pick)
        else:
            lit.append((edge, pick))
    print("\nAUTO_QUALITY =", tuple((round(e, 2) if math.isfinite(e) else math.inf, p) for e, p in lit))
    return lit


if __name__ == '__main__':
    stages = sys.argv[1:] or ['render', 'time', 'report']
    if 'render' in stages:
        harness.run(jobs(), log=os.path.join(harness.CACHE, 'models.log'))
    if 'time' in stages:
        cpu_times()
    if 'report' in stages:
        os.makedirs(IMAGES, exist_ok=True)
        per = collect()
        tables(per)
        pareto_plot(per)
        convergence_plot(per)
        side_by_side()
        auto_table(per)
