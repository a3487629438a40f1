"""`make lint`: ruff over the Python files and clang-format over the C++ files, with the project's
own configurations (ruff.toml, .clang-format). Exits non-zero on any finding.

ruff: the `ruff` executable where one is installed; else the same release compiled to WebAssembly
(npm package @astral-sh/ruff-wasm-nodejs under build/tools, which `make lint` installs), fed the
settings of ruff.toml. The WebAssembly build checks file contents without paths, so this script
applies ruff.toml's exclude and per-file-ignores itself."""

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WASM_DIR = os.path.join(ROOT, 'build', 'tools', 'node_modules')


def tracked(*patterns):
    out = subprocess.run(['git', 'ls-files', '--', *patterns], cwd=ROOT, capture_output=True, text=True, check=True)
    return [f for f in out.stdout.split('\n') if f]


def glob_to_regex(pattern):
    """A ruff glob as a regular expression both Python and JavaScript read: '**' crosses folders, '*' not."""
    out = []
    i = 0
    while i < len(pattern):
        if pattern.startswith('**', i):
            out.append('.*')
            i += 2
        elif pattern[i] == '*':
            out.append('[^/]*')
            i += 1
        elif pattern[i] == '?':
            out.append('[^/]')
            i += 1
        else:
            out.append(re.escape(pattern[i]))
            i += 1
    return '^' + ''.join(out) + '$'


def ruff(files):
    if shutil.which('ruff'):
        return subprocess.run(['ruff', 'check', '--no-cache', *files], cwd=ROOT).returncode
    with open(os.path.join(ROOT, 'ruff.toml'), 'rb') as f:
        config = tomllib.load(f)
    excluded = config.pop('exclude', [])
    files = [f for f in files if not any(f == e or f.startswith(e + '/') for e in excluded)]
    lint = config.get('lint', {})
    per_file = lint.pop('per-file-ignores', {})
    config['lucent-per-file-ignores'] = [[glob_to_regex(p), codes] for p, codes in per_file.items()]
    return subprocess.run(['node', os.path.join(ROOT, 'tools', 'ruff_wasm.mjs'), WASM_DIR, json.dumps(config), *files],
                          cwd=ROOT).returncode


def clang_format(files):
    bad = []
    for f in files:
        p = subprocess.run(['clang-format', '--dry-run', '--Werror', f], cwd=ROOT, capture_output=True, text=True)
        if p.returncode != 0:
            bad.append(f)
            print(p.stderr.strip().split('\n')[0])
    return 1 if bad else 0


def main():
    py = tracked('*.py')
    cpp = tracked('native/*.cpp', 'native/*.h', 'tests/native/*.cpp', 'tests/native/*.h', 'tests/fuzz/*.cpp',
                  'shaders/*.h')
    rc_py = ruff(py)
    rc_cpp = clang_format(cpp)
    print(f'lint: ruff on {len(py)} Python files: {"clean" if rc_py == 0 else "findings above"}; '
          f'clang-format on {len(cpp)} C++ files: {"clean" if rc_cpp == 0 else "findings above"}')
    return 1 if rc_py or rc_cpp else 0


if __name__ == '__main__':
    sys.exit(main())
