"""Engine benchmark: per-stage bake times, and the solver and voxelizer against their peers.

Every comparison runs in the same process on identical inputs, so the ratios hold whatever the
machine is doing; absolute times are for the machine named in the results.

Run: make bench   (or /usr/bin/python3 bench/bench_engine.py [--quick])
Writes bench/results.md and bench/results.json.
"""
import argparse
import glob
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from engine_calls import bake_with_settings  # noqa: E402
from meshes import read_ply  # noqa: E402

MESH_DIR = os.path.normpath(os.path.join(ROOT, '..', 'shared', 'meshes'))


def load_module():
    hits = sorted(glob.glob(os.path.join(ROOT, 'build', 'native', 'lucent_native*.so')))
    if not hits:
        sys.exit('build/native/lucent_native*.so is missing: run make build')
    sys.path.insert(0, os.path.dirname(hits[0]))
    import lucent_native
    return lucent_native


def machine():
    cpu = 'unknown CPU'
    try:
        for line in open('/proc/cpuinfo'):
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return f'{platform.node()}: {cpu}, {os.cpu_count()} cores, {platform.platform()}'


def median(xs):
    return float(np.median(np.asarray(xs)))


def back_light(V):
    """A sun shining along +y through the mesh (the viewer sits at +y: the mesh is back-lit)."""
    return [{'type': 'SUN', 'direction': (0.0, 1.0, 0.0), 'strength': 5.0, 'color': (1, 1, 1)}]


def medium_for(V):
    extent = float((V.max(0) - V.min(0)).max())
    # Mean free path 1/20 of the object's size: thick parts dark, thin parts glow.
    return {'sigma_t': (20.0 / extent, 40.0 / extent, 80.0 / extent), 'ior': 1.4}


def bench_bake(ln, name, V, F, resolutions, repeats):
    rows = []
    for res in resolutions:
        times, walls = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = bake_with_settings(ln, V, F, back_light(V), media=medium_for(V), resolution=res)
            walls.append((time.perf_counter() - t0) * 1e3)
            times.append(r['times'])
        stages = {k: median([t[k] for t in times]) for k in times[0]}
        solid = int(np.asarray(r['grid'].solid).sum())
        rows.append({'mesh': name, 'resolution': res, 'shape': list(r['grid'].shape), 'solid_voxels': solid,
                     'stages_ms': stages, 'call_ms': median(walls)})
        print(f'  bake {name} {res}^3: total {stages["total_ms"]:.1f} ms (call {median(walls):.1f} ms)', flush=True)
    return rows


def grid_graph(sigma, mask, h, conn):
    """scipy CSR of the voxel graph with the engine's edge cost |step|*h*(s_a+s_b)/2."""
    import scipy.sparse as sp
    n = sigma.shape
    idx = np.arange(sigma.size).reshape(n)
    R, C, W = [], [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                k = abs(dx) + abs(dy) + abs(dz)
                if k == 0 or (conn == 6 and k > 1) or (conn == 18 and k > 2):
                    continue
                a = tuple(slice(max(0, -d), n[i] - max(0, d)) for i, d in enumerate((dx, dy, dz)))
                b = tuple(slice(max(0, d), n[i] - max(0, -d)) for i, d in enumerate((dx, dy, dz)))
                ok = mask[a] & mask[b]
                R.append(idx[a][ok])
                C.append(idx[b][ok])
                W.append((np.sqrt(k) * h * (sigma[a] + sigma[b]) / 2)[ok])
    return sp.csr_matrix((np.concatenate(W), (np.concatenate(R), np.concatenate(C))), shape=(sigma.size, sigma.size))


def bench_solver(ln, V, F, res, repeats, with_scipy):
    """Solver against scipy's dijkstra and skimage's MCP_Geometric on the bunny's voxel graph."""
    import scipy.sparse.csgraph as cg
    from skimage.graph import MCP_Geometric
    g = ln.voxelize(V, F, resolution=res)
    mask = np.asarray(g.solid) | np.asarray(g.surface)
    h = float(g.voxel_size)
    rng = np.random.default_rng(1)
    sigma = rng.uniform(0.5, 2.0, mask.shape).astype(np.float32) / h  # heterogeneous, ~1 optical depth per voxel
    # Sources: the surface voxels facing -y (the lit side of a back light), all at 0.
    surf = np.asarray(g.surface)
    first = np.argmax(surf, axis=1)
    seeds = np.full(mask.shape, np.inf, np.float32)
    xs, zs = np.nonzero(surf.any(axis=1))
    seeds[xs, first[xs, zs], zs] = 0.0
    row = {'resolution': res, 'voxels': int(mask.sum()), 'sources': int(np.isfinite(seeds).sum())}
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mine = np.asarray(ln.shortest_paths(sigma, seeds, h, connectivity=26, mask=mask))
        t.append(time.perf_counter() - t0)
    row['lucent_ms'] = min(t) * 1e3
    t = []
    for threads in (1,):
        t0 = time.perf_counter()
        ln.shortest_paths(sigma, seeds, h, connectivity=26, mask=mask, threads=threads)
        t.append(time.perf_counter() - t0)
    row['lucent_1thread_ms'] = min(t) * 1e3

    # MCP_Geometric: costs are per voxel, a move costs the mean of the two voxels times its length,
    # the same model; closed voxels are impassable (inf). It starts every source at 0.
    costs = np.where(mask, sigma.astype(np.float64) * h, np.inf)
    starts = np.argwhere(np.isfinite(seeds))
    t0 = time.perf_counter()
    mcp = MCP_Geometric(costs, fully_connected=True)
    cum, _ = mcp.find_costs(starts)
    row['mcp_ms'] = (time.perf_counter() - t0) * 1e3
    fin = np.isfinite(mine) & np.isfinite(cum)
    row['mcp_max_rel_diff'] = float((np.abs(cum[fin] - mine[fin]) / np.maximum(np.abs(cum[fin]), 1)).max())

    if with_scipy:
        G = grid_graph(sigma.astype(np.float64), mask, h, 26)
        src = np.flatnonzero(np.isfinite(seeds).ravel())
        t0 = time.perf_counter()
        ref = cg.dijkstra(G, directed=True, indices=src, min_only=True)
        row['scipy_ms'] = (time.perf_counter() - t0) * 1e3
        ref = ref.reshape(mask.shape)
        fin = np.isfinite(ref)
        row['scipy_max_rel_diff'] = float((np.abs(ref[fin] - mine[fin]) / np.maximum(np.abs(ref[fin]), 1)).max())
        row['vs_scipy'] = row['scipy_ms'] / row['lucent_ms']
    row['vs_mcp'] = row['mcp_ms'] / row['lucent_ms']
    print(f'  solver {res}^3: lucent {row["lucent_ms"]:.1f} ms, MCP {row["mcp_ms"]:.0f} ms'
          + (f', scipy {row["scipy_ms"]:.0f} ms' if with_scipy else ''), flush=True)
    return row


def bench_voxelizer(ln, name, path, res, repeats):
    V, F = read_ply(path)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        g = ln.voxelize(V, F, resolution=res)
        t.append(time.perf_counter() - t0)
    h = float(g.voxel_size)
    row = {'mesh': name, 'resolution': res, 'voxel_size': h, 'lucent_ms': min(t) * 1e3}
    env = dict(os.environ)
    for k in ('DISPLAY', 'WAYLAND_DISPLAY'):
        env.pop(k, None)
    cmd = ['blender', '-b', '--factory-startup', '-noaudio', '--python-exit-code', '1', '--python',
           os.path.join(HERE, 'blender_mesh_to_volume.py'), '--', path, repr(h), '3']
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env).stdout
        line = [l for l in out.splitlines() if l.startswith('RESULT ')][-1]
        secs = json.loads(line[7:])['seconds']
        row['mesh_to_volume_ms'] = min(secs) * 1e3
        row['vs_mesh_to_volume'] = row['mesh_to_volume_ms'] / row['lucent_ms']
    except Exception as e:  # report, do not hide: the row says what failed
        row['mesh_to_volume_error'] = str(e)[:200]
    print(f'  voxelize {name} {res}^3: lucent {row["lucent_ms"]:.2f} ms, '
          f'Mesh to Volume {row.get("mesh_to_volume_ms", float("nan")):.0f} ms', flush=True)
    return row


def write_markdown(results, path):
    L = ['# Engine benchmark results', '', f'Machine: {results["machine"]}', f'Date: {results["date"]}',
         f'Command: `{results["command"]}`', '', '## Full bake, per stage (median ms)', '',
         '| mesh | res | grid | solid | voxelize | medium | rsm | inject | solve | radiance | sample | total |',
         '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results['bake']:
        s = r['stages_ms']
        L.append(f'| {r["mesh"]} | {r["resolution"]} | {"x".join(map(str, r["shape"]))} | {r["solid_voxels"]} | '
                 + ' | '.join(f'{s[k]:.2f}' for k in ('voxelize_ms', 'medium_ms', 'rsm_ms', 'inject_ms', 'solve_ms',
                                                      'radiance_ms', 'sample_ms', 'total_ms')) + ' |')
    L += ['', '## Solver against peers (bunny voxel graph, 26-connectivity, identical inputs)', '',
          '| res | voxels | sources | lucent ms | lucent 1 thread ms | MCP_Geometric ms | scipy dijkstra ms | vs MCP | '
          'vs scipy | max rel diff (scipy / MCP) |',
          '|---|---|---|---|---|---|---|---|---|---|']
    for r in results['solver']:
        L.append(f'| {r["resolution"]} | {r["voxels"]} | {r["sources"]} | {r["lucent_ms"]:.1f} | '
                 f'{r["lucent_1thread_ms"]:.1f} | {r["mcp_ms"]:.0f} | {r.get("scipy_ms", float("nan")):.0f} | '
                 f'{r["vs_mcp"]:.1f}x | {r.get("vs_scipy", float("nan")):.1f}x | '
                 f'{r.get("scipy_max_rel_diff", float("nan")):.1e} / {r["mcp_max_rel_diff"]:.1e} |')
    L += ['', 'scipy time excludes building its graph. MCP_Geometric uses the same edge cost, (c_a+c_b)/2 times the '
          'step length.', '',
          '## Voxelizer against Blender Mesh to Volume (same voxel size, filled interior)', '',
          '| mesh | res | voxel size | lucent ms | Mesh to Volume ms | ratio |', '|---|---|---|---|---|---|']
    for r in results['voxelizer']:
        L.append(f'| {r["mesh"]} | {r["resolution"]} | {r["voxel_size"]:.4g} | {r["lucent_ms"]:.2f} | '
                 f'{r.get("mesh_to_volume_ms", float("nan")):.0f} | {r.get("vs_mesh_to_volume", float("nan")):.0f}x |')
    L += ['', '## Targets', '', '| what | target | measured | met |', '|---|---|---|---|']
    for t in results['targets']:
        L.append(f'| {t["what"]} | {t["target"]} | {t["measured"]} | {"yes" if t["met"] else "NO"} |')
    open(path, 'w').write('\n'.join(L) + '\n')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--quick', action='store_true', help='64^3 and 128^3 only, fewer repeats')
    ap.add_argument('--out', default=HERE)
    args = ap.parse_args()
    ln = load_module()
    resolutions = (64, 128) if args.quick else (64, 128, 256)
    meshes = {n: read_ply(os.path.join(MESH_DIR, n + '.ply')) for n in ('bunny', 'dragon_100k')}
    results = {'machine': machine(), 'date': time.strftime('%Y-%m-%d %H:%M'),
               'command': 'python3 bench/bench_engine.py' + (' --quick' if args.quick else ''),
               'bake': [], 'solver': [], 'voxelizer': []}
    print('bake', flush=True)
    for name, (V, F) in meshes.items():
        # Warm-up (thread pool, page faults) is not part of the measurement.
        bake_with_settings(ln, V, F, back_light(V), media=medium_for(V), resolution=32)
        results['bake'] += bench_bake(ln, name, V, F, resolutions, 3 if args.quick else 7)
    print('solver', flush=True)
    V, F = meshes['bunny']
    results['solver'].append(bench_solver(ln, V, F, 64, 5, with_scipy=True))
    results['solver'].append(bench_solver(ln, V, F, 128, 3, with_scipy=not args.quick))
    print('voxelizer', flush=True)
    for name in ('bunny', 'dragon_100k'):
        results['voxelizer'].append(bench_voxelizer(ln, name, os.path.join(MESH_DIR, name + '.ply'), 128, 5))

    def bake_total(mesh, res):
        return next(r['stages_ms']['total_ms'] for r in results['bake'] if r['mesh'] == mesh and r['resolution'] == res)
    s64 = results['solver'][0]
    vox = [r.get('vs_mesh_to_volume', 0) for r in results['voxelizer']]
    results['targets'] = [
        {'what': 'solver vs scipy dijkstra (64^3)', 'target': '>= 10x', 'measured': f'{s64["vs_scipy"]:.1f}x',
         'met': s64['vs_scipy'] >= 10},
        {'what': 'solver vs MCP_Geometric', 'target': '> 1x',
         'measured': ', '.join(f'{r["vs_mcp"]:.1f}x' for r in results['solver']),
         'met': all(r['vs_mcp'] > 1 for r in results['solver'])},
        {'what': 'voxelizer vs Mesh to Volume (128^3)', 'target': '>= 100x',
         'measured': ', '.join(f'{v:.0f}x' for v in vox), 'met': all(v >= 100 for v in vox)},
        {'what': 'bunny full bake at 64^3', 'target': '<= 10 ms', 'measured': f'{bake_total("bunny", 64):.1f} ms',
         'met': bake_total('bunny', 64) <= 10},
        {'what': 'dragon_100k full bake at 128^3', 'target': '<= 100 ms',
         'measured': f'{bake_total("dragon_100k", 128):.1f} ms', 'met': bake_total('dragon_100k', 128) <= 100},
    ]
    json.dump(results, open(os.path.join(args.out, 'results.json'), 'w'), indent=1)
    write_markdown(results, os.path.join(args.out, 'results.md'))
    for t in results['targets']:
        print(f'{t["what"]}: {t["measured"]} (target {t["target"]}) {"met" if t["met"] else "MISSED"}')


if __name__ == '__main__':
    main()
