"""Fuzz campaign for lucent_native and the file readers (issue 17); see tests/fuzz/README.md.

    fuzz.py --seed 1 -n 10000 [--sanitized] [--out DIR] [--only read_vdb,bake | --skip cache.lookup]
    fuzz.py --seed 1 --replay 1234           # rerun one input in this process, print its outcome
    fuzz.py --merge OUT1 OUT2 ... [--out merged.json]   # one table (and summary) of several runs

Input i of seed S is generated from numpy's Generator([S, i]) alone (generators.py), so (S, i) is a
reproducer. Inputs run in a worker process, one after another; the worker announces each input
before it runs it and its outcome after, so when the worker dies (a crash, a sanitizer abort) or
stops answering for HANG_S seconds (a hang), the parent knows exactly which input did it, records
it under DIR/findings/, and starts a new worker at the next input. Outcome classes:
  ok            the call returned
  typed_error   ValueError, MemoryError, OSError, lucent_native.Cancelled or KeyboardInterrupt
  callback      the hostile callback's own FuzzCallbackError came back to the caller, as it should
  type_error    a TypeError (pybind11's "incompatible function arguments" before the bindings named
                the argument as a ValueError): a defect of the contract
  no_message    a documented type with an empty message (KeyboardInterrupt excepted): a defect
  other_error   any other exception (RuntimeError, SystemError, ...): a defect of the contract
  crash         the worker died with a signal or a nonzero status
  sanitizer     the worker died with an AddressSanitizer / UndefinedBehaviorSanitizer report
  hang          no answer within HANG_S seconds
Exit status 0 when there is no crash, sanitizer report, hang, type_error, no_message or other_error;
1 otherwise.
"""
import argparse
import collections
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
HANG_S = 10.0
DOCUMENTED = ('ValueError', 'MemoryError', 'OSError', 'Cancelled', 'KeyboardInterrupt', 'FileNotFoundError',
              'PermissionError', 'IsADirectoryError', 'NotADirectoryError')
BAD_CLASSES = ('crash', 'sanitizer', 'hang', 'other_error', 'type_error', 'no_message')
SANITIZER_MARKS = ('AddressSanitizer', 'UndefinedBehaviorSanitizer', 'runtime error:', 'LeakSanitizer')


def native_dir():
    d = os.environ.get('LUCENT_NATIVE_DIR')
    if d:
        return d
    return os.path.join(os.environ.get('LUCENT_BUILD', os.path.join(ROOT, 'build')), 'native')


def load_module():
    sys.path.insert(0, native_dir())
    sys.path.insert(0, HERE)
    import lucent_native
    return lucent_native


def pick(names, weights, rng):
    import numpy as np
    w = np.array([weights.get(n, 1.0) for n in names], float)
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def make_call(gen, ctx, seed, index, only):
    import numpy as np
    rng = np.random.default_rng([seed, index])
    names = sorted(only or gen.GENERATORS)
    name = pick(names, gen.WEIGHTS, rng)
    return gen.GENERATORS[name](rng, ctx)


def classify(exc, gen):
    name = type(exc).__name__
    if isinstance(exc, gen.FuzzCallbackError):
        return 'callback', name
    if name in DOCUMENTED or isinstance(exc, (ValueError, MemoryError, OSError, KeyboardInterrupt)):
        return 'typed_error', name
    if isinstance(exc, TypeError):
        return 'type_error', name
    return 'other_error', name


def run_one(call, gen):
    try:
        call.fn(*call.args, **call.kwargs)
        return 'ok', '', ''
    except BaseException as e:  # noqa: B902 - the point is to see every kind
        if isinstance(e, SystemExit):
            raise
        cls, name = classify(e, gen)
        msg = str(e).replace('\n', ' ')[:300]
        if cls == 'typed_error' and not msg.strip() and not isinstance(e, KeyboardInterrupt):
            cls = 'no_message'
        return cls, name, msg


def worker(args):
    """Reads nothing; runs inputs [start, end) and writes 'S i name' / 'E i class type msg' lines."""
    import generators as gen
    ln = load_module()
    # The protocol gets a private copy of fd 1, and fd 1 itself goes to stderr (the parent's log): a
    # library that writes to stdout without a newline would otherwise glue its text to an 'E' line,
    # and that input went uncounted (seed 303 of the campaign: 14,999 of 15,000 counted, no finding).
    out = os.fdopen(os.dup(1), 'w')
    sys.stdout.flush()
    os.dup2(2, 1)
    with tempfile.TemporaryDirectory(prefix='lucent_fuzz_') as tmp:
        ctx = gen.Context(ln, tmp)
        only = args.only.split(',') if args.only else None
        for i in range(args.start, args.end):
            try:
                call = make_call(gen, ctx, args.seed, i, only)
            except Exception as e:  # a generator bug must not look like a module defect
                out.write(f'E {i} generator_error {type(e).__name__} 0 {str(e)[:200]}\n')
                out.flush()
                continue
            out.write(f'S {i} {call.name}\n')
            out.flush()
            t = time.perf_counter()
            cls, name, msg = run_one(call, gen)
            ms = (time.perf_counter() - t) * 1e3
            out.write(f'E {i} {cls} {name} {ms:.1f} {msg}\n'.replace('\r', ' '))
            out.flush()


def replay(args):
    import generators as gen
    ln = load_module()
    with tempfile.TemporaryDirectory(prefix='lucent_fuzz_') as tmp:
        ctx = gen.Context(ln, tmp)
        only = args.only.split(',') if args.only else None
        call = make_call(gen, ctx, args.seed, args.replay, only)
        print(call.describe())
        cls, name, msg = run_one(call, gen)
        print(cls, name, msg)


def describe(seed, index, only):
    """The input's description, generated again in a fresh process (the worker may have died)."""
    cmd = [sys.executable, os.path.abspath(__file__), '--seed', str(seed), '--describe', str(index)]
    if only:
        cmd += ['--only', only]
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=60).stdout.strip()
    except Exception as e:  # the description is a help, not the record
        return f'(could not describe: {e})'


def describe_main(args):
    import generators as gen
    try:
        ln = load_module()
    except ImportError:  # an ASan build cannot load without the preload: describe without running
        ln = None
    with tempfile.TemporaryDirectory(prefix='lucent_fuzz_') as tmp:
        ctx = gen.Context(ln, tmp)
        try:
            print(make_call(gen, ctx, args.seed, args.describe, args.only.split(',') if args.only else None)
                  .describe())
        except Exception as e:
            print(f'(generator needs the module: {e})')


def campaign(args):
    out_dir = args.out or os.path.join(ROOT, 'build', 'fuzz')
    findings = os.path.join(out_dir, 'findings')
    os.makedirs(findings, exist_ok=True)
    counts = collections.defaultdict(collections.Counter)
    errors = collections.defaultdict(collections.Counter)  # function -> 'Type: message head' samples
    seconds = collections.Counter()  # function -> seconds spent in its calls
    slowest = collections.Counter()
    over = collections.Counter()  # function -> calls that answered, but after more than 10 s (HANG_S)
    bad = []
    t0 = time.time()
    i = args.start
    end = args.start + args.n
    status_every = max(1, args.n // 20)
    interrupted = False

    def stop(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)  # a timeout still gets the summary of what ran
    workers = []
    try:
        run_workers(args, i, end, counts, errors, seconds, (slowest, over), bad, findings, status_every, t0, workers)
    except KeyboardInterrupt:
        interrupted = True
        for p in workers:
            if p.poll() is None:
                p.kill()
                p.wait()
    elapsed = time.time() - t0
    done = sum(sum(c.values()) for c in counts.values())
    if not interrupted and done != args.n:  # an input with no outcome line: the harness must say so
        bad.append({'class': 'uncounted', 'function': 'harness', 'index': -1, 'file': '',
                    'detail': f'{args.n - done} of {args.n} inputs have no recorded outcome'})
    summary = {'seed': args.seed, 'start': args.start, 'n': done, 'asked': args.n, 'interrupted': interrupted,
               'sanitized': args.sanitized, 'seconds': round(elapsed, 1), 'module': native_dir(),
               'counts': {k: dict(v) for k, v in sorted(counts.items())},
               'errors': {k: dict(v.most_common(12)) for k, v in sorted(errors.items())},
               'call_seconds': {k: round(v, 2) for k, v in sorted(seconds.items())},
               'slowest_call_seconds': {k: round(v, 3) for k, v in sorted(slowest.items())},
               'calls_over_10s': {k: v for k, v in sorted(over.items()) if v},
               'findings': bad}
    with open(os.path.join(out_dir, 'summary.json'), 'w') as f:
        json.dump(summary, f, indent=1, sort_keys=True)
    print(table(summary))
    print(f'calls that answered after more than {HANG_S:.0f} s: {dict(summary["calls_over_10s"]) or "none"}')
    print(f'{done} inputs in {elapsed:.0f} s{" (interrupted)" if interrupted else ""}; {len(bad)} findings '
          f'(details in {out_dir})')
    return 1 if bad or interrupted else 0


def run_workers(args, i, end, counts, errors, seconds, slow, bad, findings, status_every, t0, workers):
    """Runs workers from input i until end, restarting after each crash or hang; returns where it stopped.
    slow: (function -> slowest call in s, function -> calls over HANG_S that still answered)."""
    slowest, over = slow
    while i < end:
        log = tempfile.TemporaryFile(mode='w+b')
        cmd = [sys.executable, os.path.abspath(__file__), '--worker', '--seed', str(args.seed),
               '--start', str(i), '--end', str(end)]
        if args.only:
            cmd += ['--only', args.only]
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, bufsize=0)
        workers.append(p)
        current, name, buf, hung = None, None, b'', False
        last = time.time()
        while True:
            r, _, _ = select.select([p.stdout], [], [], 0.5)
            if r:
                chunk = os.read(p.stdout.fileno(), 65536)
                if not chunk:
                    break
                buf += chunk
                last = time.time()
                while b'\n' in buf:
                    line, buf = buf.split(b'\n', 1)
                    parts = line.decode(errors='replace').split(' ', 5)
                    if parts[0] == 'S':
                        current, name = int(parts[1]), parts[2]
                    elif parts[0] == 'E':
                        idx, cls = int(parts[1]), parts[2]
                        fn = name if current == idx else 'generator'
                        counts[fn][cls] += 1
                        seconds[fn] += float(parts[4]) / 1e3
                        slowest[fn] = max(slowest[fn], float(parts[4]) / 1e3)
                        over[fn] += float(parts[4]) > HANG_S * 1e3
                        if cls in ('typed_error', 'type_error', 'other_error', 'callback', 'no_message'):
                            head = parts[5][:90] if len(parts) > 5 else ''
                            errors[fn][f'{parts[3]}: {head}'] += 1
                        if cls in BAD_CLASSES or cls == 'generator_error':
                            bad.append(record(findings, args, idx, fn, cls, ' '.join(parts[3:4] + parts[5:]), b''))
                        current = None
                        i = idx + 1
                        if i % status_every == 0 and not args.quiet:
                            print(f'  {i - args.start}/{args.n} inputs, {time.time() - t0:.0f} s', flush=True)
            elif current is not None and time.time() - last > args.hang_seconds:
                p.kill()
                p.wait()
                counts[name]['hang'] += 1
                bad.append(record(findings, args, current, name, 'hang', f'no answer in {args.hang_seconds:.0f} s',
                                  b''))
                i = current + 1
                current = None
                hung = True
                break
            if p.poll() is not None and not r:
                break
        p.wait()
        log.seek(0)
        err = log.read()
        log.close()
        if current is not None:  # died inside an input
            text = err.decode(errors='replace')
            cls = 'sanitizer' if any(m in text for m in SANITIZER_MARKS) else 'crash'
            counts[name][cls] += 1
            bad.append(record(findings, args, current, name, cls, f'exit status {p.returncode}', err))
            i = current + 1
        elif p.returncode not in (0, None) and i < end and not hung:
            # Died between inputs (interpreter teardown, say): count it against no function but report it.
            counts['worker'][('sanitizer' if any(m in err.decode(errors='replace') for m in SANITIZER_MARKS)
                              else 'crash')] += 1
            bad.append(record(findings, args, i, 'worker', 'crash', f'exit status {p.returncode}', err))
            i += 1
    return i


def record(findings, args, index, name, cls, detail, stderr):
    path = os.path.join(findings, f'{cls}_{name}_{args.seed}_{index}.txt')
    with open(path, 'w') as f:
        f.write(f'class: {cls}\nfunction: {name}\nseed: {args.seed}\nindex: {index}\ndetail: {detail}\n')
        f.write(f'replay: {sys.executable} tests/fuzz/fuzz.py --seed {args.seed} --replay {index}'
                + (f' --only {args.only}' if args.only else '') + '\n')
        f.write('input: ' + describe(args.seed, index, args.only) + '\n')
        if stderr:
            f.write('\n--- worker stderr (tail) ---\n')
            f.write(stderr[-20000:].decode(errors='replace'))
    return {'class': cls, 'function': name, 'index': index, 'detail': detail[:200], 'file': path}


def table(summary):
    classes = ['ok', 'typed_error', 'callback', 'type_error', 'no_message', 'other_error', 'crash', 'sanitizer',
               'hang']
    rows = ['| function | inputs | ' + ' | '.join(classes) + ' |', '|---' * (len(classes) + 2) + '|']
    total = collections.Counter()
    for fn, c in summary['counts'].items():
        n = sum(c.values())
        total.update(c)
        rows.append(f'| {fn} | {n} | ' + ' | '.join(str(c.get(k, 0)) for k in classes) + ' |')
    rows.append(f'| **all** | {sum(total.values())} | ' + ' | '.join(str(total.get(k, 0)) for k in classes) + ' |')
    return '\n'.join(rows)


def merge(dirs, out=None):
    """The counts of several runs' summary.json (a campaign in chunks of different seeds), as one table;
    with out, also one merged summary there (a JSON file: counts, runs, findings, error samples)."""
    counts = collections.defaultdict(collections.Counter)
    errors = collections.defaultdict(collections.Counter)
    slowest, over = collections.Counter(), collections.Counter()
    runs, seconds, findings = [], 0.0, []
    for d in dirs:
        with open(os.path.join(d, 'summary.json')) as f:
            s = json.load(f)
        for fn, c in s['counts'].items():
            counts[fn].update(c)
        for fn, e in s.get('errors', {}).items():
            errors[fn].update(e)
        for fn, t in s.get('slowest_call_seconds', {}).items():
            slowest[fn] = max(slowest[fn], t)
        over.update(s.get('calls_over_10s', {}))
        seconds += s['seconds']
        findings += [dict(b, seed=s['seed']) for b in s['findings']]
        runs.append({k: s[k] for k in ('seed', 'start', 'n', 'asked', 'interrupted', 'sanitized', 'seconds')})
    merged = {'counts': {k: dict(v) for k, v in sorted(counts.items())}, 'runs': runs, 'seconds': round(seconds, 1),
              'n': sum(r['n'] for r in runs), 'findings': findings,
              'slowest_call_seconds': dict(sorted(slowest.items())),
              'calls_over_10s': {k: v for k, v in sorted(over.items()) if v},
              'errors': {k: dict(v.most_common(5)) for k, v in sorted(errors.items())}}
    print(table(merged))
    for r in runs:
        print(f'seed {r["seed"]}: {r["n"]} inputs from {r["start"]} in {r["seconds"]:.0f} s'
              + (' (interrupted)' if r['interrupted'] else '') + (' sanitized' if r['sanitized'] else ''))
    print(f'{merged["n"]} inputs; slowest call: {max(slowest.values(), default=0):.2f} s; {len(findings)} findings; '
          f'{seconds:.0f} s of runs in all')
    for b in findings:
        print(f'  {b["class"]} {b["function"]} seed {b["seed"]} #{b["index"]}: {b["detail"]}')
    if out:
        with open(out, 'w') as f:
            json.dump(merged, f, indent=1, sort_keys=True)
    return 1 if findings else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('-n', type=int, default=1000)
    ap.add_argument('--start', type=int, default=0)
    ap.add_argument('--end', type=int, default=0)
    ap.add_argument('--out')
    ap.add_argument('--only', help='comma-separated generator names (generators.GENERATORS)')
    ap.add_argument('--skip', help='comma-separated generator names to leave out (the rest run, as --only)')
    ap.add_argument('--sanitized', action='store_true', help='the module is the ASan/UBSan build (recorded only)')
    ap.add_argument('--quiet', action='store_true')
    ap.add_argument('--hang-seconds', type=float, default=0.0,
                    help=f'no answer this long is a hang (default {HANG_S:.0f} s; 30 s with --sanitized, where '
                    'instrumented code runs about 3 times slower; calls that answer after 10 s are counted in the '
                    'summary\'s calls_over_10s either way)')
    ap.add_argument('--merge', nargs='+', metavar='OUT', help='print one table of these runs\' summaries')
    ap.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--replay', type=int)
    ap.add_argument('--describe', type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.skip:
        sys.path.insert(0, HERE)
        import generators as gen
        args.only = ','.join(sorted(set(args.only.split(',') if args.only else gen.GENERATORS) -
                                    set(args.skip.split(','))))
    if not args.hang_seconds:
        args.hang_seconds = 30.0 if args.sanitized else HANG_S
    if args.merge:
        return merge(args.merge, args.out)
    if args.worker:
        worker(args)
        return 0
    if args.replay is not None:
        replay(args)
        return 0
    if args.describe is not None:
        describe_main(args)
        return 0
    return campaign(args)


if __name__ == '__main__':
    try:
        sys.exit(main())
    except Exception:
        traceback.print_exc()
        sys.exit(2)
