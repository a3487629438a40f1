"""The add-on's import graph, read from the source with ast (no Blender): no cycle between its
modules, no import of a sibling module inside a function (the way cycles used to be dodged), and
the format layer (modules that do not need Blender) imports neither bpy nor a module that does.

A `if __name__ == "__main__":` block counts as module level: it is code that runs at import."""

import ast
import os
import subprocess
import sys

import pytest

from conftest import ROOT

ADDON = os.path.join(ROOT, 'addon')
PACKAGE = 'lucent'
MODULES = sorted(f[:-3] for f in os.listdir(ADDON) if f.endswith('.py'))
# The format layer: plain Python and numpy (and the engine, through bridge). farm.py joins it
# where it exists (a render-farm front end that another branch adds).
NO_BPY = [m for m in ('contract', 'materials', 'units', 'bridge', 'cache', 'export', 'signatures', 'emitters',
                        'environment', 'frames', 'files', 'farm', 'material_field', 'memory') if m in MODULES]
BLENDER_ONLY = ('bpy', 'mathutils', 'bmesh', 'addon_utils', 'gpu', 'bgl', 'blf')


def _tree(name):
    with open(os.path.join(ADDON, name + '.py'), encoding='utf-8') as f:
        return ast.parse(f.read(), filename=f'addon/{name}.py')


def _siblings(node):
    """The add-on modules an Import / ImportFrom node imports."""
    out = []
    if isinstance(node, ast.ImportFrom):
        if node.level == 1 and node.module is None:          # from . import a, b
            out = [a.name for a in node.names]
        elif node.level == 1:                                 # from .a import x
            out = [node.module.split('.')[0]]
        elif node.level == 0 and node.module == PACKAGE:      # from lucent import a
            out = [a.name for a in node.names]
        elif node.level == 0 and (node.module or '').startswith(PACKAGE + '.'):  # from lucent.a import x
            out = [node.module.split('.')[1]]
    elif isinstance(node, ast.Import):
        out = [a.name.split('.')[1] for a in node.names if a.name.startswith(PACKAGE + '.')]
    return [m for m in out if m in MODULES]


def _imports(name):
    """(module-level sibling imports, [(line, sibling) imported inside a function], top modules
    imported anywhere)."""
    top, in_function, anywhere = set(), [], set()

    def visit(node, in_def):
        for child in ast.iter_child_nodes(node):
            inner = in_def or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                sib = _siblings(child)
                if inner:
                    in_function.extend((child.lineno, s) for s in sib)
                else:
                    top.update(sib)
                if isinstance(child, ast.Import):
                    anywhere.update(a.name.split('.')[0] for a in child.names)
                elif child.level == 0 and child.module:
                    anywhere.add(child.module.split('.')[0])
            visit(child, inner)

    visit(_tree(name), False)
    return top, in_function, anywhere


GRAPH = {m: _imports(m)[0] for m in MODULES}


def _cycle(graph):
    """One import cycle as a list of modules (first == last), or None."""
    state = {}

    def dfs(m, path):
        state[m] = 'open'
        for n in sorted(graph[m]):
            if state.get(n) == 'open':
                return path[path.index(n):] + [n]
            if n not in state:
                found = dfs(n, path + [n])
                if found:
                    return found
        state[m] = 'done'
        return None

    for m in sorted(graph):
        if m not in state:
            found = dfs(m, [m])
            if found:
                return found
    return None


def test_the_graph_is_read():
    # A parser that read nothing would pass every test below.
    assert {'bridge', 'gather', 'pipeline'} <= GRAPH['operators'] | GRAPH['handlers'] | GRAPH['sequence']
    assert 'contract' in GRAPH['bridge'] | GRAPH['gather']
    assert _cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert _cycle({'a': {'b'}, 'b': set()}) is None


def test_no_import_cycles():
    cycle = _cycle(GRAPH)
    assert cycle is None, 'import cycle: ' + ' -> '.join(cycle)


@pytest.mark.parametrize('name', MODULES)
def test_no_sibling_import_inside_a_function(name):
    _, in_function, _ = _imports(name)
    assert not in_function, '; '.join(f'addon/{name}.py:{line} imports {s} inside a function'
                                      for line, s in in_function)


@pytest.mark.parametrize('name', NO_BPY)
def test_format_layer_needs_no_blender(name):
    top, _, anywhere = _imports(name)
    assert not anywhere & set(BLENDER_ONLY), f'addon/{name}.py imports {sorted(anywhere & set(BLENDER_ONLY))}'
    assert top <= set(NO_BPY), f'addon/{name}.py imports Blender-side modules {sorted(top - set(NO_BPY))}'


def test_format_layer_imports_outside_blender():
    """Importing the format layer in a fresh interpreter without bpy (tests/python/_addon.py's bare
    package) works, and leaves bpy unimported."""
    code = ("import sys; sys.path.insert(0, %r); import _addon; _addon.package(with_engine=False)\n"
            "import importlib\n"
            "for m in %r: importlib.import_module('lucent.' + m)\n"
            "assert 'bpy' not in sys.modules\n"
            "print('ok')") % (os.path.dirname(os.path.abspath(__file__)), NO_BPY)
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout.strip() == 'ok', p.stderr
