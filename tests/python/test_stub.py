"""native/lucent_native.pyi names every public attribute of the module (and nothing it lacks), and
every bound class's public attributes; it parses as Python."""
import ast
import os

from conftest import ROOT

STUB = os.path.join(ROOT, 'native', 'lucent_native.pyi')
# names the stub defines for its own use only
STUB_ONLY = {'ArrayLike', 'Vec3', 'Progress', 'Callable', 'ClassVar', 'Optional', 'Sequence', 'Tuple', 'Union',
             'np', 'npt'}


def _stub():
    tree = ast.parse(open(STUB).read(), STUB)
    top, classes = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        if isinstance(node, ast.ClassDef):
            members = set()
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    members.add(item.name)
                elif isinstance(item, ast.AnnAssign):
                    members.add(item.target.id)
            classes[node.name] = members
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
        elif isinstance(node, ast.Assign):
            top.update(t.id for t in node.targets)
    return top - STUB_ONLY, classes


def test_stub_names_every_public_attribute(ln):
    top, classes = _stub()
    public = {n for n in dir(ln) if not n.startswith('_')} | {'__version__'}
    assert public - top == set(), f'missing from the stub: {sorted(public - top)}'
    assert top - public == set(), f'in the stub but not in the module: {sorted(top - public)}'
    for name, members in classes.items():
        cls = getattr(ln, name)
        if name == 'Cancelled':
            continue
        have = {n for n in dir(cls) if not n.startswith('_') and n not in ('name', 'value')}
        assert have - members == set(), f'{name}: missing from the stub: {sorted(have - members)}'
