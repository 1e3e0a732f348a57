"""The layer rule of README "Architecture", checked on the import graph of robot_dynamics.

The graph is built with ``ast`` over every file of the package, counting every import (at module
level and inside functions: an import inside a function is still a dependency). Each module
belongs to one layer (:data:`LAYERS`, the longest matching prefix wins); :data:`MAY_IMPORT` says
which layers a layer may import. The graph must have no cycle. :data:`EXCEPTIONS` lists the edges
that break the rule on purpose, each with its reason (and the test fails once one is gone).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / 'robot_dynamics'

# layer -> module prefixes (the longest matching prefix decides)
LAYERS = {
    # the foundation: errors, files, YAML, input bounds, the DDS environment, argparse helpers,
    # loop statistics
    'base': ('robot_dynamics.exceptions', 'robot_dynamics.version', 'robot_dynamics.yaml_io',
             'robot_dynamics.paths', 'robot_dynamics.bounds', 'robot_dynamics.ros_env',
             'robot_dynamics.dds_profile', 'robot_dynamics.cli.errors', 'robot_dynamics.loop_stats'),
    # the pure core
    'model': ('robot_dynamics', 'robot_dynamics.model'),     # the package facade is the model's API
    'symbolic': ('robot_dynamics.symbolic',),
    'trajectory': ('robot_dynamics.trajectory',),
    'control': ('robot_dynamics.control',),
    'sim': ('robot_dynamics.sim',),
    'bag': ('robot_dynamics.bag',),
    'analysis': ('robot_dynamics.analysis',),
    'identification': ('robot_dynamics.identification',),
    # the ROS side
    'ros': ('robot_dynamics.ros',),
    'nodes': ('robot_dynamics.nodes',),
    'testing': ('robot_dynamics.testing',),
    # the command lines and the apps (they start, watch and report on nodes)
    'cli': ('robot_dynamics.cli',),
    'apps': ('robot_dynamics.apps',),
}
PURE = {'base', 'model', 'symbolic', 'trajectory', 'control', 'sim', 'bag', 'analysis', 'identification'}
# layer -> the layers it may import (its own layer always)
MAY_IMPORT = {
    'base': set(),
    'model': {'base'},
    'symbolic': {'base', 'model'},
    'trajectory': {'base', 'model'},
    'control': {'base', 'model', 'trajectory'},
    'sim': {'base', 'model', 'control'},
    'bag': {'base'},
    'analysis': {'base', 'model', 'bag'},
    'identification': {'base', 'model', 'trajectory', 'control', 'sim', 'bag', 'analysis'},
    'ros': PURE,
    'nodes': PURE | {'ros'},
    'testing': {'base', 'ros'},
    'cli': PURE,
    'apps': PURE | {'ros', 'nodes', 'testing', 'cli', 'apps'},
}
# (importer, imported) edges that break the rule, each with its reason; keep it short
EXCEPTIONS = {
}


def modules() -> dict:
    """{dotted module name: path} of every file of the package."""
    out = {}
    for path in PACKAGE.rglob('*.py'):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        out['.'.join(parts)] = path
    return out


def import_graph() -> dict:
    """{module: {module it imports}} (robot_dynamics modules only; ``from pkg import sub`` of a
    submodule counts as an import of the submodule)."""
    mods = modules()

    def resolve(name):
        while name and name not in mods:
            name = name.rpartition('.')[0]
        return name

    graph = {}
    for name, path in mods.items():
        deps = set()
        package = name if path.name == '__init__.py' else name.rpartition('.')[0]
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
            if isinstance(node, ast.Import):
                deps |= {resolve(a.name) for a in node.names if a.name.split('.')[0] == 'robot_dynamics'}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ''
                if node.level:       # relative: from the package, up level - 1
                    up = package.split('.')
                    base = '.'.join(up[:len(up) - node.level + 1] + ([base] if base else []))
                if base.split('.')[0] != 'robot_dynamics':
                    continue
                for a in node.names:
                    sub = f'{base}.{a.name}'
                    deps.add(sub if sub in mods else resolve(base))
        deps.discard(name)
        graph[name] = deps
    return graph


def layer_of(name: str) -> str:
    best, layer = -1, None
    for lay, prefixes in LAYERS.items():
        for p in prefixes:
            if (name == p or name.startswith(p + '.')) and len(p) > best:
                best, layer = len(p), lay
    return layer


def test_every_module_has_a_layer_and_every_layer_a_rule():
    assert set(LAYERS) == set(MAY_IMPORT)
    missing = [m for m in modules() if layer_of(m) is None]
    assert not missing
    for lay in ('model', 'control', 'sim', 'bag', 'ros', 'nodes', 'cli', 'apps'):
        assert any(layer_of(m) == lay for m in modules()), f'no module in layer {lay}'


def test_layer_rule():
    graph = import_graph()
    bad = []
    for mod, deps in sorted(graph.items()):
        src = layer_of(mod)
        for dep in sorted(deps):
            dst = layer_of(dep)
            if dst != src and dst not in MAY_IMPORT[src] and (mod, dep) not in EXCEPTIONS:
                bad.append(f'{mod} ({src}) imports {dep} ({dst})')
    assert not bad, 'imports against the layer rule (README "Architecture"):\n' + '\n'.join(bad)


def test_exceptions_are_real_and_explained():
    graph = import_graph()
    for (mod, dep), reason in EXCEPTIONS.items():
        assert dep in graph[mod], f'{mod} no longer imports {dep}: remove the exception'
        assert reason


def cycles(graph: dict) -> list:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    """No cycle, the declared exceptions left out."""
    graph = {m: {d for d in deps if (m, d) not in EXCEPTIONS} for m, deps in import_graph().items()}
    found = cycles(graph)
    assert not found, 'import cycles:\n' + '\n'.join(' <-> '.join(c) for c in found)


@pytest.mark.parametrize('graph, expected', [
    ({'a': {'b'}, 'b': {'a'}, 'c': {'a'}}, [['a', 'b']]),
    ({'a': {'b'}, 'b': {'c'}, 'c': set()}, []),
])
def test_cycle_finder_finds_cycles(graph, expected):
    assert cycles(graph) == expected


def test_doc_architecture_table_is_this_rule():
    """doc/architecture.md's table (layer | modules | may import) says what MAY_IMPORT says."""
    text = (PACKAGE.parent / 'doc' / 'architecture.md').read_text(encoding='utf-8')
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) == 3 and cells[0] in LAYERS:
            allowed = set()
            for part in (p.strip() for p in cells[2].split(',')):
                allowed |= ({'apps'} | set(LAYERS) if part == 'everything' else PURE if part == 'the pure core'
                            else set() if part == '—' else {part})
            rows[cells[0]] = allowed - {cells[0]}
    assert set(rows) == set(LAYERS), f'layers in the doc: {sorted(rows)}'
    for layer, allowed in MAY_IMPORT.items():
        assert rows[layer] == allowed - {layer}, (layer, sorted(rows[layer]), sorted(allowed))
