"""Metrics, tables, plots and side-by-side images of the fidelity comparison, from the cache
(refs.py, sweep.py and timing.py must have run). Writes docs/images/fidelity_*.png and
bench/fidelity/cache/report.json and prints the markdown tables of docs/fidelity.md."""
import json
import math
import os
import sys

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

import harness  # noqa: E402
import metrics  # noqa: E402
import refs  # noqa: E402
import sweep  # noqa: E402

IMAGES = os.path.join(harness.ROOT, 'docs', 'images')
BIN = 2  # errors on BIN x BIN pixel blocks: the references are converged at that scale, not per pixel
DEFAULT = 'preview/calibrated'


def binned(px, b=BIN):
    h, w = (px.shape[0] // b) * b, (px.shape[1] // b) * b
    return px[:h, :w].reshape(h // b, b, w // b, b, 4).mean(axis=(1, 3))


def load_timing():
    p = os.path.join(harness.CACHE, 'timing.json')
    return json.load(open(p)) if os.path.exists(p) else {}


def cycles_curve(scene, ref_b, mask):
    """[(spp, seconds, rel_l1)] of the convergence series against the reference."""
    out = []
    for n in refs.CONV_SAMPLES:
        j = harness.job(scene, 'cycles', n)
        if not harness.cached(j):
            continue
        px, info = harness.load(j)
        out.append((n, info['render_s'], metrics.errors(binned(px), ref_b, mask)['rel_l1']))
    return out


def fit_noise(curve, n_ref):
    """Fit e(N)^2 = v (1/N + 1/n_ref) (independent noise of the render and the reference) and a
    linear time model t(N) = t0 + k N. Returns v, t0, k."""
    N = np.array([c[0] for c in curve], float)
    t = np.array([c[1] for c in curve], float)
    e2 = np.array([c[2] for c in curve], float) ** 2
    x = 1.0 / N + 1.0 / n_ref
    v = float(np.dot(x, e2) / np.dot(x, x))
    k, t0 = np.polyfit(N, t, 1)
    return v, float(max(t0, 0.0)), float(max(k, 1e-9))


def cycles_time_to(err, v, t0, k, n_ref):
    """Seconds Cycles needs for a (noise-corrected) rel. L1 of err: N = v / err^2 samples."""
    e2 = err ** 2 - v / n_ref  # Lucent's error against the noisy reference includes the reference's own noise
    if e2 <= 0:
        return float('inf'), float('inf')
    N = v / e2
    return t0 + k * max(N, 1.0), N


def main():
    timing = load_timing()
    sjobs = sweep.jobs()
    per_scene = {}
    for s in refs.comparison_scenes():
        ref_j = harness.job(s, 'cycles', refs.REF_SAMPLES)
        if not harness.cached(ref_j):
            print('no reference yet for', s['name'])
            continue
        ref, ref_info = harness.load(ref_j)
        ref_b = binned(ref)
        mask = metrics.lit_mask(ref_b)
        d = {'name': s['name'], 'backlit': s['backlit'], 'ref_s': ref_info['render_s'], 'pixels': int(mask.sum()),
             'film_px': s['film'][0] * s['film'][1]}
        ej = harness.job(s, 'eevee', refs.EEVEE_SAMPLES)
        if harness.cached(ej):
            ee, ee_info = harness.load(ej)
            d['eevee'] = metrics.errors(binned(ee), ref_b, mask)
            d['eevee_s'] = ee_info['render_s']
        curve = cycles_curve(s, ref_b, mask)
        d['cycles_curve'] = curve
        if len(curve) >= 2:
            v, t0, k = fit_noise(curve, refs.REF_SAMPLES)
            d['noise'] = {'v': v, 't0': t0, 'k': k, 'ref_rel_l1': math.sqrt(v / refs.REF_SAMPLES)}
        d['lucent'] = {}
        for j in sjobs:
            if j['scene']['name'] != s['name'] or not harness.cached(j):
                continue
            px, info = harness.load(j)
            e = metrics.errors(binned(px), ref_b, mask)
            tm = timing.get(j['key'], {}).get('total_ms', info['times']['total_ms'])
            e.update({'ms': tm, 'group': j['group'], 'bake': j['bake']})
            if 'noise' in d:
                e['cycles_s'], e['cycles_spp'] = cycles_time_to(e['rel_l1'], d['noise']['v'], d['noise']['t0'],
                                                                d['noise']['k'], refs.REF_SAMPLES)
            d['lucent'][j['label']] = e
        per_scene[s['name']] = d
    with open(os.path.join(harness.CACHE, 'report.json'), 'w') as f:
        json.dump(per_scene, f, indent=1, default=float)
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        tables(per_scene)
        savings_table(per_scene)
    print(buf.getvalue())
    with open(os.path.join(harness.CACHE, 'report_tables.md'), 'w') as f:
        f.write(buf.getvalue())
    os.makedirs(IMAGES, exist_ok=True)
    side_by_side(per_scene)
    pareto(per_scene)


def fmt(x, p=2):
    if x is None or (isinstance(x, float) and (math.isnan(x))):
        return '–'
    if isinstance(x, float) and math.isinf(x):
        return '∞'
    return f"{x:.{p}f}"


def tables(per_scene):
    print("\n### Error on lit pixels (relative L1; scale-invariant in brackets)\n")
    print("| scene | EEVEE | paper PREVIEW | calibrated DRAFT | calibrated PREVIEW | calibrated FINAL | "
          "calibrated auto | Cycles 16 spp | Cycles 128 spp | ref. noise |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n, d in per_scene.items():
        L = d['lucent']

        def c(label, L=L):
            e = L.get(label)
            return f"{fmt(e['rel_l1'])} ({fmt(e['si_rel_l1'])})" if e else '–'
        cc = {x[0]: x[2] for x in d['cycles_curve']}
        ee = d.get('eevee')
        eevee = f"{fmt(ee['rel_l1'])} ({fmt(ee['si_rel_l1'])})" if ee else '–'
        print(f"| {n} | {eevee} | {c('preview/paper')} | "
              f"{c('draft/calibrated')} | {c('preview/calibrated')} | {c('final/calibrated')} | "
              f"{c('auto/calibrated')} | "
              f"{fmt(cc.get(16))} | {fmt(cc.get(128))} | {fmt(d.get('noise', {}).get('ref_rel_l1'))} |")
    print("\n### Time per frame and Cycles' time to reach Lucent's error (default preset: calibrated PREVIEW)\n")
    print("| scene | Cycles ref. (1024 spp) s | EEVEE s | Lucent ms | Lucent rel. L1 | relMSE | Cycles spp to match | "
          "Cycles s to match | ratio | ratio at 1920×1080 (extrapolated) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n, d in per_scene.items():
        e = d['lucent'].get(DEFAULT)
        if not e:
            continue
        ratio = e.get('cycles_s', float('nan')) / (e['ms'] / 1000.0)
        print(f"| {n} | {fmt(d['ref_s'], 1)} | {fmt(d.get('eevee_s'), 1)} | {fmt(e['ms'], 0)} | {fmt(e['rel_l1'])} | "
              f"{fmt(e['rel_mse'], 3)} | {fmt(e.get('cycles_spp'), 1)} | {fmt(e.get('cycles_s'), 2)} | "
              f"{fmt(ratio, 0)}× | "
              f"{fmt(ratio * 1920 * 1080 / d['film_px'], 0)}× |")
    print("\n### Sweep (calibrated unless marked; one setting at a time around PREVIEW)\n")
    for n, d in per_scene.items():
        L = {k: v for k, v in d['lucent'].items() if v['group'] != 'preset' or k.startswith('preview')}
        if len(L) < 5:
            continue
        print(f"\n**{n}**\n\n| setting | ms | rel. L1 | scale-inv. rel. L1 | relMSE |\n|---|---|---|---|---|")
        for k, v in sorted(L.items(), key=lambda kv: kv[1]['ms']):
            print(f"| {k} | {fmt(v['ms'], 0)} | {fmt(v['rel_l1'])} | {fmt(v['si_rel_l1'])} | {fmt(v['rel_mse'], 3)} |")


def savings_table(per_scene):
    p = os.path.join(harness.CACHE, 'savings.json')
    if not os.path.exists(p):
        return
    sv = json.load(open(p))
    print("\n### Model only what the scene needs (calibrated PREVIEW, one thread)\n")
    g = sv['grey']
    print("| saving | without | with | saved | effect on the image |\n|---|---|---|---|---|")
    print(f"| one solve for equal channels (bunny, grey medium) | {g['three_solves_ms']:.0f} ms "
          f"(solve {g['three_solves_solve_ms']:.0f}) | {g['one_solve_ms']:.0f} ms "
          f"(solve {g['one_solve_solve_ms']:.0f}) | "
          f"{1 - g['one_solve_ms'] / g['three_solves_ms']:.0%} | max abs. difference {g['max_abs_diff']:.2g} |")
    for k, c in sv['cutoff'].items():
        scene, bits = k.split('/')
        print(f"| display cutoff {bits}-bit ({scene}, tau_max = {c['cutoff']:.1f}) | {c['full_ms']:.0f} ms "
              f"(solve {c['full_solve_ms']:.0f}) | {c['cut_ms']:.0f} ms (solve {c['cut_solve_ms']:.0f}) | "
              f"{1 - c['cut_ms'] / c['full_ms']:.0%} | "
              f"max change {c['max_abs_diff_over_max']:.2g} of the brightest vertex |")
    for n, a in sv['auto'].items():
        d = per_scene.get(n, {}).get('lucent', {})
        ea = d.get('auto/calibrated', {}).get('rel_l1')
        ef = d.get('res128', d.get('final/calibrated', {})).get('rel_l1')
        print(f"| auto resolution {a['auto_res']} vs 128 ({n}) | {a['res128_ms']:.0f} ms | {a['auto_ms']:.0f} ms | "
              f"{1 - a['auto_ms'] / a['res128_ms']:.0%} | rel. L1 {fmt(ea)} (auto) vs {fmt(ef)} (FINAL, 128) |")
    k = sv['skip']
    print(f"| skip an unchanged object ({k['scene']}: input hash instead of a bake) | {k['bake_ms']:.0f} ms | "
          f"{k['hash_ms']:.2f} ms | {1 - k['hash_ms'] / k['bake_ms']:.1%} | none (same inputs, same result) |")


def side_by_side(per_scene, names=('slab_t4mm_a0.9', 'sphere_side', 'bunny', 'dragon', 'shell_ear', 'two_material')):
    names = [n for n in names if n in per_scene]
    scs = {s['name']: s for s in refs.comparison_scenes()}
    tiles = []
    for n in names:
        s = scs[n]
        ref, _ = harness.load(harness.job(s, 'cycles', refs.REF_SAMPLES))
        ee, _ = harness.load(harness.job(s, 'eevee', refs.EEVEE_SAMPLES))
        lj = [j for j in sweep.jobs() if j['scene']['name'] == n and j['label'] == DEFAULT][0]
        lu, _ = harness.load(lj)
        a = ref[..., 3:] > 0.5
        expo = 1.0 / max(np.percentile(ref[..., :3][a[..., 0]], 99), 1e-6) if a.any() else 1.0
        diff = np.abs(lu - ref)
        diff[..., 3] = 1
        row = [metrics.to_srgb8(x, expo) for x in (ref, ee, lu, diff)]
        h, w = row[0].shape[:2]
        tile = np.zeros((72, 96 * 4, 3), np.uint8)
        for i, im in enumerate(row):
            ys, xs = min(h, 72), min(w, 96)
            if h < 72:  # slabs are 48x36: scale 2x (nearest)
                im = np.repeat(np.repeat(im, 2, 0), 2, 1)
                ys, xs = im.shape[:2]
            tile[:ys, 96 * i:96 * i + xs] = im[:72, :96]
        tiles.append(tile)
    img = np.concatenate(tiles, 0)
    fig = plt.figure(figsize=(img.shape[1] / 100 * 2, img.shape[0] / 100 * 2), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(img, interpolation='nearest')
    ax.axis('off')
    for i, t in enumerate(('Cycles 1024 spp', 'EEVEE', 'Lucent (calibrated, PREVIEW)', '|Lucent - Cycles|')):
        ax.text(96 * i + 2, 8, t, color='w', fontsize=6)
    for r, n in enumerate(names):
        ax.text(2, 72 * r + 68, n, color='y', fontsize=6)
    fig.savefig(os.path.join(IMAGES, 'fidelity_side_by_side.png'), dpi=100)
    plt.close(fig)


def pareto(per_scene):
    fig, axs = plt.subplots(1, len(sweep.SWEEP_SCENES), figsize=(12, 3.6))
    for ax, n in zip(axs, sweep.SWEEP_SCENES):
        d = per_scene.get(n)
        if not d:
            continue
        pts = [(v['ms'], v['rel_l1'], k) for k, v in d['lucent'].items()]
        for ms, e, k in pts:
            col = 'C1' if 'paper' in k else ('C2' if 'gpu' in k else 'C0')
            ax.scatter(ms, e, s=12, c=col)
            ax.annotate(k.replace('/calibrated', ''), (ms, e), fontsize=5)
        # Pareto front
        front, best = [], float('inf')
        for ms, e, _ in sorted(pts):
            if e < best:
                front.append((ms, e))
                best = e
        if front:
            ax.plot(*zip(*front), 'k--', lw=0.8)
        cv = d['cycles_curve']
        if cv:
            ax.plot([c[1] * 1000 for c in cv], [c[2] for c in cv], 'r.-', label='Cycles 4-128 spp')
        if 'eevee' in d:
            ax.axhline(d['eevee']['rel_l1'], color='m', lw=0.8, label='EEVEE')
        ax.set_xscale('log')
        ax.set_xlabel('time per frame (ms)')
        ax.set_ylabel('relative L1')
        ax.set_title(n, fontsize=9)
        ax.set_ylim(0, max(1.2, min(3.0, max(p[1] for p in pts) * 1.1)))
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(os.path.join(IMAGES, 'fidelity_pareto.png'), dpi=90)
    plt.close(fig)




def slab_fit_plot():
    """ln L against thickness: Cycles fit slabs (points, 1-sigma bars), the calibrated law (lines) and
    the paper model (dotted)."""
    import fit_slabs
    theta, _ = fit_slabs.fit()
    fig, axs = plt.subplots(1, 3, figsize=(10, 3.2), sharey=True)
    T = np.linspace(0.0015, 0.017, 60)
    for ax, A in zip(axs, fit_slabs.scenes.FIT_ALBEDOS):
        m = fit_slabs.medium_of(A)
        for ch, col in enumerate('rgb'):
            pts = [r for r in fit_slabs.data() if r[0] == A and r[2] == ch and r[5] > 0]
            ax.errorbar([p[1] * 1000 for p in pts], [p[5] for p in pts], yerr=[p[5] * min(p[6], 0.9) for p in pts],
                        fmt='o', color=col, ms=3)
            st, al = m['sigma_t'][ch], m['albedo'][ch]
            ax.plot(T * 1000, fit_slabs.predict(theta, st, al, 0.0, T), '-', color=col, lw=1)
            paper = fit_slabs.ft_diffuse(1.4) * fit_slabs.fresnel_normal(1.4) * fit_slabs.E * np.exp(-st * T)
            ax.plot(T * 1000, paper, ':', color=col, lw=1)
        ax.set_yscale('log')
        ax.set_ylim(1e-4, 5)
        ax.set_xlabel('slab thickness (mm)')
        ax.set_title(f"Subsurface Color {A}", fontsize=9)
    axs[0].set_ylabel('exit radiance (sun 10 W/m²)')
    fig.suptitle('Cycles 3.4 (points), calibrated model (lines), paper model (dotted)', fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(IMAGES, 'fidelity_slab_fit.png'), dpi=80)
    plt.close(fig)


if __name__ == '__main__':
    if 'slabfit' not in sys.argv:
        main()
    slab_fit_plot()
