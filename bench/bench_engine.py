"""Engine benchmark (issue 16): the bake per stage in each condition an artist meets, the solver and
the voxelizer against their peers, peak memory, and a live-preview frame in Blender.

Conditions: 1 and 2 threads; quiet, and with one CPU-bound process beside the bake (as when another
application holds a core); warm (a BakeWorkspace kept between frames, as the add-on does per object)
and cold (no workspace: every bake maps and faults in its memory, as a one-off call does). Each
figure is a median with its spread (25th-75th percentile) over the repeats; the load average is
recorded before and after every condition. Run the whole command under `nice -n 15` on a shared
machine: the busy process inherits the niceness, so it competes with the bake as an equal.

Run: make bench   (or /usr/bin/python3 bench/bench_engine.py [--quick] [--no-blender])
Writes bench/results.md (with bench/results_notes.md, the hand-written analysis, and
bench/results_more.md, other benchmarks' sections, appended) and bench/results.json.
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
from engine_calls import bake_kw  # noqa: E402
from meshes import read_ply  # noqa: E402

MESH_DIR = os.path.normpath(os.path.join(ROOT, '..', 'shared', 'meshes'))
NATIVE = os.path.join(ROOT, 'build', 'native')
CASES = [('bunny', 64), ('bunny', 128), ('bunny', 256), ('dragon_100k', 64), ('dragon_100k', 128),
         ('dragon_100k', 256)]
GOALS = {('bunny', 64): 5.0, ('dragon_100k', 128): 20.0, ('dragon_100k', 256): 150.0}  # ms, issue 16
STAGES = ('voxelize', 'medium', 'rsm', 'inject', 'solve', 'radiance', 'sample', 'total')


def load_module():
    # As the add-on's bridge does in a plain Python process (libgomp reads it once, when it loads);
    # the wait-policy table compares the policies in processes of their own.
    os.environ.setdefault('OMP_WAIT_POLICY', 'PASSIVE')
    hits = sorted(glob.glob(os.path.join(NATIVE, 'lucent_native*.so')))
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
    thp = 'unknown'
    try:
        thp = open('/sys/kernel/mm/transparent_hugepage/enabled').read().strip()
    except OSError:
        pass
    return {'name': f'{platform.node()}: {cpu}, {os.cpu_count()} cores, {platform.platform()}',
            'thp': thp, 'omp_wait_policy': os.environ.get('OMP_WAIT_POLICY', '(unset)'), 'nice': os.nice(0)}


def load():
    return round(os.getloadavg()[0], 2)


def spread(xs):
    """(median, 25th, 75th percentile) of xs."""
    a = np.asarray(xs, dtype=float)
    return float(np.median(a)), float(np.percentile(a, 25)), float(np.percentile(a, 75))


def fmt(s):
    return f'{s[0]:.1f} ({s[1]:.1f}-{s[2]:.1f})'


def back_light():
    """A sun shining along +y through the mesh (the viewer sits at +y: the mesh is back-lit)."""
    return [{'type': 'SUN', 'direction': (0.0, 1.0, 0.0), 'strength': 5.0, 'color': (1, 1, 1)}]


def medium_for(V):
    extent = float((V.max(0) - V.min(0)).max())
    # Mean free path 1/20 of the object's size, a colour medium (three solves): thick parts dark.
    return {'sigma_t': (20.0 / extent, 40.0 / extent, 80.0 / extent), 'ior': 1.4}


class Busy:
    """One CPU-bound process beside the bake (of this process's niceness), for the 'busy' rows."""

    def __init__(self, on):
        self.on, self.p = on, None

    def __enter__(self):
        if self.on:
            self.p = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            time.sleep(0.3)
        return self

    def __exit__(self, *exc):
        if self.p is not None:
            self.p.kill()
            self.p.wait()


def repeats_for(res, quick):
    return {64: 15, 128: 9, 256: 5}[res] // (2 if quick else 1)


def bench_bakes(ln, meshes, quick):
    """Every case in every condition: {condition key: {case: row}}."""
    out = []
    for busy in (False, True):
        for threads in (2, 1):
            for warm in (True, False):
                cond = {'busy': busy, 'threads': threads, 'warm': warm, 'load_before': load(), 'rows': []}
                with Busy(busy):
                    for name, res in CASES:
                        V, F = meshes[name]
                        ws = ln.BakeWorkspace() if warm else None
                        kw = dict(media=medium_for(V), resolution=res, threads=threads, workspace=ws)
                        bake_kw(ln, V, F, back_light(), **kw)  # warm-up (the workspace's first frame)
                        walls, times = [], []
                        for _ in range(repeats_for(res, quick)):
                            t0 = time.perf_counter()
                            r = bake_kw(ln, V, F, back_light(), **kw)
                            walls.append((time.perf_counter() - t0) * 1e3)
                            times.append(r['times'])
                        row = {'mesh': name, 'resolution': res, 'shape': list(r['grid'].shape),
                               'cells': int(np.prod(r['grid'].shape)), 'call': spread(walls),
                               'stages': {k: spread([t[k + '_ms'] for t in times]) for k in STAGES}}
                        if ws is not None:
                            row['workspace_mib'] = ws.bytes / 2**20
                            del ws
                        cond['rows'].append(row)
                cond['load_after'] = load()
                print(f'  bake busy={busy} threads={threads} warm={warm}: '
                      + ', '.join(f'{r["mesh"]}@{r["resolution"]} {r["stages"]["total"][0]:.1f}' for r in cond['rows'])
                      + f' ms (load {cond["load_before"]} -> {cond["load_after"]})', flush=True)
                out.append(cond)
    return out


DEFAULT_CASES = [('bunny', 64), ('dragon_100k', 64), ('dragon_100k', 128)]


def bench_default_model(ln, meshes, quick):
    """The add-on's default model (diffusion) as the live preview runs it: a BakeWorkspace and a
    DiffusionState kept per object, the sun turning 2 degrees a frame (the solve starts from the last
    frame's fluence), the medium_for colour medium with albedo (0.99, 0.97, 0.95), quiet, 1 and 2
    threads. The goal rows above bake with paper (26 neighbours), as the issue's table was measured."""
    out = []
    for threads in (2, 1):
        for name, res in DEFAULT_CASES:
            V, F = meshes[name]
            ws, state = ln.BakeWorkspace(), ln.DiffusionState()
            media = [ln.Medium(**medium_for(V), albedo=(0.99, 0.97, 0.95))]
            params = ln.BakeParams(resolution=res, threads=threads, model='diffusion')
            times, iterations = [], []
            for i in range(repeats_for(res, quick) + 1):  # frame 0: operator, hierarchy and scratch
                a = np.radians(2.0 * i)
                light = ln.Light(type='SUN', direction=(np.sin(a), np.cos(a), 0.0), strength=5.0, color=(1, 1, 1))
                r = ln.bake(V, F, [light], media, params, workspace=ws, diffusion_state=state)
                if i > 0:
                    times.append(r['times'])
                    iterations.append(state.iterations)
            row = {'mesh': name, 'resolution': res, 'threads': threads, 'iterations': int(np.median(iterations)),
                   'stages': {k: spread([t[k + '_ms'] for t in times]) for k in STAGES}}
            print(f'  default model {name}@{res} threads={threads}: {row["stages"]["total"][0]:.1f} ms '
                  f'({row["iterations"]} iterations)', flush=True)
            out.append(row)
    return out


def scaling(conds):
    """log-log slope of each stage's median against the grid's cell count, per mesh (quiet, warm)."""
    out = []
    for cond in conds:
        if cond['busy'] or not cond['warm']:
            continue
        for name in sorted({r['mesh'] for r in cond['rows']}):
            rows = [r for r in cond['rows'] if r['mesh'] == name]
            n = np.log([r['cells'] for r in rows])
            fit = {k: float(np.polyfit(n, np.log(np.maximum([r['stages'][k][0] for r in rows], 1e-3)), 1)[0])
                   for k in STAGES}
            out.append({'mesh': name, 'threads': cond['threads'], 'exponent': fit})
    return out


PEAK_SCRIPT = r'''
import sys, json
sys.path[:0] = [{here!r}, {native!r}]
import lucent_native as ln
from engine_calls import bake_kw
from meshes import read_ply
from bench_engine import back_light, medium_for
def hwm():
    for line in open('/proc/self/status'):
        if line.startswith('VmHWM'):
            return int(line.split()[1]) / 1024
V, F = read_ply({path!r})
base = hwm()
ws = ln.BakeWorkspace()
for _ in range(3):
    r = bake_kw(ln, V, F, back_light(), media=medium_for(V), resolution=256, workspace=ws)
print('RESULT ' + json.dumps({{'before_mib': base, 'peak_mib': hwm(), 'workspace_mib': ws.bytes / 2**20,
                              'shape': list(r['grid'].shape)}}))
'''


def peak_rss(name):
    """Peak resident memory of a fresh process that bakes name at 256^3 three times with a workspace."""
    code = PEAK_SCRIPT.format(here=HERE, native=NATIVE, path=os.path.join(MESH_DIR, name + '.ply'))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=600)
    lines = [line for line in out.stdout.splitlines() if line.startswith('RESULT ')]
    if not lines:
        return {'mesh': name, 'error': out.stderr[-300:]}
    row = {'mesh': name, **json.loads(lines[-1][7:])}
    print(f'  peak RSS {name}@256: {row["peak_mib"]:.0f} MiB', flush=True)
    return row


POLICY_SCRIPT = r'''
import sys, json, time
sys.path[:0] = [{here!r}, {native!r}]
import lucent_native as ln
import numpy as np
from engine_calls import bake_kw
from meshes import read_ply
from bench_engine import back_light, medium_for, Busy
out = {{}}
for busy in (False, True):
    with Busy(busy):
        for name, res in (('bunny', 64), ('dragon_100k', 128)):
            V, F = read_ply({mesh_dir!r} + '/' + name + '.ply')
            ws = ln.BakeWorkspace()
            kw = dict(media=medium_for(V), resolution=res, threads=2, workspace=ws)
            bake_kw(ln, V, F, back_light(), **kw)
            t = [bake_kw(ln, V, F, back_light(), **kw)['times']['total_ms'] for _ in range({repeats})]
            key = f'{{name}}@{{res}} {{"busy" if busy else "quiet"}}'
            out[key] = [float(np.median(t)), float(np.percentile(t, 25)), float(np.percentile(t, 75))]
print('RESULT ' + json.dumps(out))
'''


def wait_policies(quick):
    """bunny@64 and dragon@128, 2 threads, warm, quiet and busy, in a fresh process per
    OMP_WAIT_POLICY (libgomp reads it once, at load)."""
    rows = []
    for policy in ('PASSIVE', 'ACTIVE', None):
        env = dict(os.environ)
        env.pop('OMP_WAIT_POLICY', None)
        if policy:
            env['OMP_WAIT_POLICY'] = policy
        code = POLICY_SCRIPT.format(here=HERE, native=NATIVE, mesh_dir=MESH_DIR, repeats=5 if quick else 11)
        row = {'policy': policy or '(unset: libgomp default)', 'load_before': load()}
        try:
            row['cases'] = result_line([sys.executable, '-c', code], env=env, timeout=600)
        except Exception as e:
            row['error'] = str(e)[:200]
        row['load_after'] = load()
        print(f'  wait policy {row["policy"]}: {row.get("cases", row.get("error"))}', flush=True)
        rows.append(row)
    return rows


def bandwidth():
    """The memory floor: GB/s of a 256 MiB float32 copy (read + write counted) and of a fill (write),
    best of 5, on pages already mapped (numpy, one thread)."""
    a = np.ones(1 << 26, np.float32)
    b = np.empty_like(a)
    copy, fill = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        np.copyto(b, a)
        copy.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        b.fill(2.0)
        fill.append(time.perf_counter() - t0)
    row = {'copy_gbs': 2 * a.nbytes / min(copy) / 1e9, 'fill_gbs': a.nbytes / min(fill) / 1e9, 'load': load()}
    print(f'  memory: copy {row["copy_gbs"]:.1f} GB/s, fill {row["fill_gbs"]:.1f} GB/s', flush=True)
    return row


def grid_graph(sigma, mask, h, conn):
    """scipy CSR of the voxel graph with the engine's edge cost |step|*h*(s_a+s_b)/2."""
    import scipy.sparse as sp
    n = sigma.shape
    idx = np.arange(sigma.size, dtype=np.int32).reshape(n)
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


def solver_inputs(ln, V, F, res, graph):
    """(sigma, seeds, mask, h): the bunny's voxel graph, or the full res^3 cube (graph 'cube') with
    the same voxel size, sources on the -y faces of the medium, heterogeneous sigma."""
    g = ln.voxelize(V, F, resolution=res)
    h = float(g.voxel_size)
    if graph == 'bunny':
        mask = np.asarray(g.solid) | np.asarray(g.surface)
        surf = np.asarray(g.surface)
    else:
        mask = np.ones((res, res, res), bool)
        surf = np.zeros_like(mask)
        surf[:, 0, :] = True
    rng = np.random.default_rng(1)
    sigma = rng.uniform(0.5, 2.0, mask.shape).astype(np.float32) / h  # about one optical depth per voxel
    first = np.argmax(surf, axis=1)
    seeds = np.full(mask.shape, np.inf, np.float32)
    xs, zs = np.nonzero(surf.any(axis=1))
    seeds[xs, first[xs, zs], zs] = 0.0
    return sigma, seeds, mask, h


def bench_solver(ln, V, F, res, graph, repeats):
    """The solver (26-connectivity, exact) against scipy's dijkstra on identical inputs."""
    import scipy.sparse.csgraph as cg
    sigma, seeds, mask, h = solver_inputs(ln, V, F, res, graph)
    row = {'graph': graph, 'resolution': res, 'voxels': int(mask.sum()), 'sources': int(np.isfinite(seeds).sum())}
    for threads, key in ((2, 'lucent_ms'), (1, 'lucent_1thread_ms')):
        t = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            mine = np.asarray(ln.shortest_paths(sigma, seeds, h, connectivity=26, mask=mask, threads=threads))
            t.append((time.perf_counter() - t0) * 1e3)
        row[key] = spread(t)
    G = grid_graph(sigma.astype(np.float64), mask, h, 26)
    src = np.flatnonzero(np.isfinite(seeds).ravel())
    t0 = time.perf_counter()
    ref = cg.dijkstra(G, directed=True, indices=src, min_only=True).reshape(mask.shape)
    row['scipy_ms'] = (time.perf_counter() - t0) * 1e3
    del G
    fin = np.isfinite(ref)
    row['max_rel_diff'] = float((np.abs(ref[fin] - mine[fin]) / np.maximum(np.abs(ref[fin]), 1)).max())
    row['same_reach'] = bool(np.array_equal(fin, np.isfinite(mine)))
    row['vs_scipy'] = row['scipy_ms'] / row['lucent_ms'][0]
    row['vs_scipy_1thread'] = row['scipy_ms'] / row['lucent_1thread_ms'][0]
    print(f'  solver {graph} {res}^3: lucent {row["lucent_ms"][0]:.1f} ms, scipy {row["scipy_ms"]:.0f} ms '
          f'({row["vs_scipy"]:.1f}x)', flush=True)
    return row


def blender_cmd(script, *args):
    return ['blender', '-b', '--factory-startup', '-noaudio', '--python-exit-code', '1', '--python',
            os.path.join(HERE, script), '--', *args]


def blender_env():
    env = dict(os.environ, EGL_PLATFORM='surfaceless')
    for k in ('DISPLAY', 'WAYLAND_DISPLAY'):
        env.pop(k, None)
    return env


def result_line(cmd, env=None, timeout=900):
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    lines = [line for line in p.stdout.splitlines() if line.startswith('RESULT ')]
    if not lines:
        raise RuntimeError((p.stderr or p.stdout)[-300:])
    return json.loads(lines[-1][7:])


def bench_voxelizer(ln, name, res, with_blender):
    path = os.path.join(MESH_DIR, name + '.ply')
    row = {'mesh': name, 'resolution': res}
    vdb = os.path.join(NATIVE, 'lucent_bench_vdb')
    try:  # lucent and OpenVDB meshToLevelSet + sdfInteriorMask in one C++ process, same voxel size
        p = subprocess.run([vdb, path, str(res), '5'], capture_output=True, text=True, timeout=600)
        row.update(json.loads(p.stdout))
        row['vs_vdb'] = row['vdb_ms'] / row['lucent_ms']
    except Exception as e:  # report, do not hide: the row says what failed
        row['vdb_error'] = str(e)[:200]
    V, F = read_ply(path)
    t = []
    for _ in range(7):
        t0 = time.perf_counter()
        g = ln.voxelize(V, F, resolution=res)
        t.append((time.perf_counter() - t0) * 1e3)
    row['lucent_py_ms'] = min(t)
    row['voxel_size'] = float(g.voxel_size)
    if with_blender:
        try:
            secs = result_line(blender_cmd('blender_mesh_to_volume.py', path, repr(row['voxel_size']), '3'),
                               blender_env())['seconds']
            row['mesh_to_volume_ms'] = min(secs) * 1e3
            row['vs_mesh_to_volume'] = row['mesh_to_volume_ms'] / row['lucent_py_ms']
        except Exception as e:
            row['mesh_to_volume_error'] = str(e)[:200]
    print(f'  voxelize {name} {res}^3: lucent {row["lucent_py_ms"]:.2f} ms, '
          f'OpenVDB {row.get("vdb_ms", float("nan")):.1f} ms, '
          f'Mesh to Volume {row.get("mesh_to_volume_ms", float("nan")):.0f} ms', flush=True)
    return row


def bench_preview():
    """A live-preview frame in Blender (bench/bench_preview.py), quiet: Blender as an artist starts it
    (libgomp's default wait policy: Blender loads libgomp before the add-on can set it) and started
    with OMP_WAIT_POLICY=PASSIVE."""
    out = {}
    for label, policy, surface in (('default', None, 'VERTEX'), ('passive', 'PASSIVE', 'VERTEX'),
                                   ('passive, per pixel', 'PASSIVE', 'PIXEL')):
        env = blender_env()
        env.pop('OMP_WAIT_POLICY', None)
        if policy:
            env['OMP_WAIT_POLICY'] = policy
        try:
            row = result_line(blender_cmd('bench_preview.py', '--addon', os.path.join(ROOT, 'build', 'addon'),
                                          '--surface', surface), env)
        except Exception as e:
            out[label] = {'error': str(e)[:300]}
            continue
        out[label] = row
        print(f'  live preview dragon_100k@64 ({label}): frame {row["frame_ms"][0]:.1f} ms, '
              f'engine {row["engine_ms"][0]:.1f} ms', flush=True)
    return out


def cond_name(c):
    return (f'{c["threads"]} thread{"s" if c["threads"] > 1 else ""}, {"busy" if c["busy"] else "quiet"}, '
            f'{"warm" if c["warm"] else "cold"}')


def write_markdown(res, path):
    m = res['machine']
    L = ['# Engine benchmark results', '', f'Machine: {m["name"]}; THP {m["thp"]}; OMP_WAIT_POLICY '
         f'{m["omp_wait_policy"]}; nice {m["nice"]}', f'Date: {res["date"]}', f'Command: `{res["command"]}`',
         f'Load average (1 min) at start {res["load_start"]}, at end {res["load_end"]}.', '',
         'Figures are medians with the 25th-75th percentile in brackets, in ms, of the engine\'s own total '
         '(times.total_ms). warm: a BakeWorkspace kept between frames (the add-on\'s path); cold: none (each '
         'bake maps and faults in its memory). busy: one CPU-bound process of the same niceness beside it. '
         'These bakes use model paper (26 neighbours), as the issue\'s table was measured; the add-on\'s default '
         'model, diffusion, has its own table below.', '',
         '## The goals in every condition', '',
         '| condition | load before / after | ' + ' | '.join(f'{n}@{r} (goal {g:.0f})' for (n, r), g in GOALS.items())
         + ' |', '|---|---|' + '---|' * len(GOALS)]
    for c in res['bake']:
        rows = {(r['mesh'], r['resolution']): r for r in c['rows']}
        L.append(f'| {cond_name(c)} | {c["load_before"]} / {c["load_after"]} | '
                 + ' | '.join(fmt(rows[k]['stages']['total']) for k in GOALS) + ' |')
    for c in res['bake']:
        if c['busy']:
            continue
        L += ['', f'## Per stage, {cond_name(c)} (median ms)', '',
              '| mesh | res | grid | ' + ' | '.join(STAGES) + ' | call (spread) |', '|---|---|---|' + '---|' * 9]
        for r in c['rows']:
            L.append(f'| {r["mesh"]} | {r["resolution"]} | {"x".join(map(str, r["shape"]))} | '
                     + ' | '.join(f'{r["stages"][k][0]:.2f}' for k in STAGES) + f' | {fmt(r["call"])} |')
    if res.get('default_model'):
        L += ['', '## The default model: diffusion, as the live preview bakes it (median ms)', '',
              bench_default_model.__doc__.split('\n\n')[0].replace('\n    ', ' ').strip(), '',
              '| mesh | res | threads | CG iterations | ' + ' | '.join(STAGES) + ' |', '|---|---|---|---|' + '---|' * 8]
        for r in res['default_model']:
            L.append(f'| {r["mesh"]} | {r["resolution"]} | {r["threads"]} | {r["iterations"]} | '
                     + ' | '.join(f'{r["stages"][k][0]:.2f}' for k in STAGES) + ' |')
    L += ['', '## OpenMP wait policy (2 threads, warm, median ms (25th-75th), a fresh process each)', '']
    cases = next((list(r['cases']) for r in res['policy'] if 'cases' in r), [])
    L += ['| OMP_WAIT_POLICY | load before / after | ' + ' | '.join(cases) + ' |', '|---|---|' + '---|' * len(cases)]
    for r in res['policy']:
        L.append(f'| {r["policy"]} | {r["load_before"]} / {r["load_after"]} | '
                 + ' | '.join(fmt(r['cases'][k]) if 'cases' in r else r.get('error', '') for k in cases) + ' |')
    bw = res['bandwidth']
    L += ['', '## The floor: memory bandwidth and work per voxel', '',
          f'One thread streams {bw["copy_gbs"]:.1f} GB/s in a copy (read + write) and {bw["fill_gbs"]:.1f} GB/s in '
          f'a fill (load {bw["load"]}). Per stage, the time per grid cell (ns) at 256^3, 1 thread, quiet, warm, and '
          'the time that streaming 4 bytes per cell and channel once would take at the copy rate:', '',
          '| mesh | cells | channels solved | ' + ' | '.join(STAGES[:-1]) + ' | one pass, 4 B/cell/channel |',
          '|---|---|---|' + '---|' * (len(STAGES) - 1) + '---|']
    one = next((c for c in res['bake'] if not c['busy'] and c['warm'] and c['threads'] == 1), None)
    for r in (one['rows'] if one else []):
        if r['resolution'] != 256:
            continue
        n = r['cells']
        L.append(f'| {r["mesh"]} | {n} | 3 | ' + ' | '.join(f'{r["stages"][k][0] * 1e6 / n:.2f}' for k in STAGES[:-1])
                 + f' | {4 * 3 * n / (bw["copy_gbs"] * 1e9) * 1e3:.2f} ms |')
    L += ['', '## Scaling exponent per stage (time ~ cells^k, fitted over 64^3, 128^3, 256^3; quiet, warm)', '',
          '| mesh | threads | ' + ' | '.join(STAGES) + ' |', '|---|---|' + '---|' * len(STAGES)]
    for s in res['scaling']:
        L.append(f'| {s["mesh"]} | {s["threads"]} | ' + ' | '.join(f'{s["exponent"][k]:.2f}' for k in STAGES) + ' |')
    L += ['', '## Peak resident memory at 256^3 (fresh process, three bakes with a workspace, 2 threads)', '',
          '| mesh | grid | before the bakes MiB | peak MiB | workspace MiB |', '|---|---|---|---|---|']
    for p in res['peak']:
        if 'error' in p:
            L.append(f'| {p["mesh"]} | failed: {p["error"]} | | | |')
        else:
            L.append(f'| {p["mesh"]} | {"x".join(map(str, p["shape"]))} | {p["before_mib"]:.0f} | '
                     f'{p["peak_mib"]:.0f} | {p["workspace_mib"]:.0f} |')
    L += ['', '## Solver against scipy dijkstra (26-connectivity, identical inputs, quiet)', '',
          '| graph | res | voxels | sources | lucent 2 threads ms | lucent 1 thread ms | scipy ms | vs scipy (2 / 1 '
          'threads) | max rel diff | same reach |', '|---|---|---|---|---|---|---|---|---|---|']
    for r in res['solver']:
        L.append(f'| {r["graph"]} | {r["resolution"]} | {r["voxels"]} | {r["sources"]} | {fmt(r["lucent_ms"])} | '
                 f'{fmt(r["lucent_1thread_ms"])} | {r["scipy_ms"]:.0f} | {r["vs_scipy"]:.1f}x / '
                 f'{r["vs_scipy_1thread"]:.1f}x | {r["max_rel_diff"]:.1e} | {r["same_reach"]} |')
    L += ['', 'scipy\'s time excludes building its graph; the goal is >= 20x (issue 16).', '',
          '## Voxelizer against Blender Mesh to Volume and OpenVDB meshToVolume (same voxel size)', '',
          '| mesh | res | voxel size | lucent ms (Python call) | lucent ms (C++) | OpenVDB ms | Mesh to Volume ms | '
          'vs Mesh to Volume | vs OpenVDB |', '|---|---|---|---|---|---|---|---|---|']
    for r in res['voxelizer']:
        L.append(f'| {r["mesh"]} | {r["resolution"]} | {r["voxel_size"]:.4g} | {r["lucent_py_ms"]:.2f} | '
                 f'{r.get("lucent_ms", float("nan")):.2f} | {r.get("vdb_ms", float("nan")):.1f} | '
                 f'{r.get("mesh_to_volume_ms", float("nan")):.0f} | {r.get("vs_mesh_to_volume", float("nan")):.0f}x | '
                 f'{r.get("vs_vdb", float("nan")):.1f}x |')
    L += ['', 'OpenVDB: meshToLevelSet (3-voxel band) then sdfInteriorMask (the filled interior), best of 5 '
          '(bench/bench_vdb.cpp); Mesh to Volume: Blender\'s modifier with Fill Volume, best of 3.', '']
    pv = res.get('preview') or {}
    L += ['## Live preview in Blender (dragon_100k @64, per vertex, frame changes of a deforming mesh, no busy '
          'process of the bench\'s own)', '']
    ok = [k for k in ('default', 'passive', 'passive, per pixel') if 'frame_ms' in pv.get(k, {})]
    if not ok:
        L.append(f'Not measured: {pv or "skipped (--no-blender)"}')
    else:
        heads = {'default': 'per vertex, Blender started as usual',
                 'passive': 'per vertex, Blender started with OMP_WAIT_POLICY=PASSIVE',
                 'passive, per pixel': 'per pixel, OMP_WAIT_POLICY=PASSIVE'}
        L += ['| step | ' + ' | '.join(heads[k] for k in ok) + ' |', '|---|' + '---|' * len(ok)]
        for key in ('frame_ms', 'gather_ms', 'engine_call_ms', 'engine_ms', 'writeback_ms', 'blender_ms',
                    'blender_eval_ms'):
            if key not in pv[ok[0]]:
                continue
            L.append(f'| {key[:-3]} | ' + ' | '.join(fmt(pv[k][key]) for k in ok) + ' |')
        L.append('| frame / engine | ' + ' | '.join(f'{pv[k]["frame_ms"][0] / pv[k]["engine_ms"][0]:.2f}x'
                                                     for k in ok) + ' |')
        L += ['', 'frame: scene.frame_set and anything left to evaluate after it; gather, engine_call (the add-on '
              'waiting for the engine), writeback: the panel\'s steps; engine: the engine\'s own total; blender: the '
              'rest of the frame (Blender\'s evaluation of the frame and of what the write-back changed); '
              'blender_eval: the same frames with the preview off. '
              + '; '.join(f'{k}: {pv[k]["frames"]} frames, load {pv[k]["load_before"]} / {pv[k]["load_after"]}'
                          for k in ok) + '.', '']
    L += ['', '## Targets', '', '| what | target | measured | met |', '|---|---|---|---|']
    for t in res['targets']:
        L.append(f'| {t["what"]} | {t["target"]} | {t["measured"]} | {"yes" if t["met"] else "NO"} |')
    # The hand-written reading of this run, then the sections other benchmarks and people keep.
    for name in ('results_notes.md', 'results_more.md'):
        extra = os.path.join(HERE, name)
        if os.path.exists(extra):
            L += ['', open(extra).read().rstrip()]
    open(path, 'w').write('\n'.join(L) + '\n')


def targets(res):
    quiet = {(c['threads'], c['warm']): {(r['mesh'], r['resolution']): r for r in c['rows']}
             for c in res['bake'] if not c['busy']}
    best = {k: min(quiet[(t, True)][k]['stages']['total'][0] for t in (1, 2)) for k in GOALS}
    out = [{'what': f'{n} @{r} bake, quiet, warm (best of 1 and 2 threads)', 'target': f'<= {g:.0f} ms',
            'measured': f'{best[(n, r)]:.1f} ms', 'met': best[(n, r)] <= g} for (n, r), g in GOALS.items()]
    for s in res['solver']:  # best of 1 and 2 threads, as the bakes above (scipy runs on one)
        best = max(s['vs_scipy'], s['vs_scipy_1thread'])
        out.append({'what': f'solver vs scipy, {s["graph"]} {s["resolution"]}^3 (best of 1 and 2 threads)',
                    'target': '>= 20x', 'measured': f'{best:.1f}x', 'met': best >= 20})
    for v in res['voxelizer']:
        if 'vs_mesh_to_volume' in v:
            out.append({'what': f'voxelizer vs Mesh to Volume, {v["mesh"]} {v["resolution"]}^3', 'target': '>= 200x',
                        'measured': f'{v["vs_mesh_to_volume"]:.0f}x', 'met': v['vs_mesh_to_volume'] >= 200})
    for k, p in (res.get('preview') or {}).items():
        if 'frame_ms' in p:
            ratio = p['frame_ms'][0] / p['engine_ms'][0]
            out.append({'what': f'live-preview frame in Blender / engine bake ({k})', 'target': '<= 1.5x',
                        'measured': f'{ratio:.2f}x', 'met': ratio <= 1.5})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--quick', action='store_true', help='half the repeats, the solver at 64^3 only')
    ap.add_argument('--no-blender', action='store_true', help='skip Mesh to Volume and the live preview')
    ap.add_argument('--out', default=HERE)
    args = ap.parse_args()
    ln = load_module()
    meshes = {n: read_ply(os.path.join(MESH_DIR, n + '.ply')) for n in ('bunny', 'dragon_100k')}
    res = {'machine': machine(), 'date': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()), 'load_start': load(),
           'command': 'python3 bench/bench_engine.py ' + ' '.join(sys.argv[1:])}
    print('bake', flush=True)
    res['bake'] = bench_bakes(ln, meshes, args.quick)
    print('default model', flush=True)
    res['default_model'] = bench_default_model(ln, meshes, args.quick)
    res['scaling'] = scaling(res['bake'])
    res['bandwidth'] = bandwidth()
    print('wait policy', flush=True)
    res['policy'] = wait_policies(args.quick)
    print('peak memory', flush=True)
    res['peak'] = [peak_rss(n) for n in meshes]
    print('solver', flush=True)
    V, F = meshes['bunny']
    res['solver'] = [bench_solver(ln, V, F, r, g, 5) for g in ('bunny', 'cube') for r in
                     ((64,) if args.quick else (64, 128))]
    print('voxelizer', flush=True)
    res['voxelizer'] = [bench_voxelizer(ln, n, r, not args.no_blender) for n in meshes for r in (64, 128)]
    if not args.no_blender:
        print('live preview', flush=True)
        res['preview'] = bench_preview()
    res['load_end'] = load()
    res['targets'] = targets(res)
    json.dump(res, open(os.path.join(args.out, 'results.json'), 'w'), indent=1)
    write_markdown(res, os.path.join(args.out, 'results.md'))
    for t in res['targets']:
        print(f'{t["what"]}: {t["measured"]} (target {t["target"]}) {"met" if t["met"] else "MISSED"}')


if __name__ == '__main__':
    main()
