"""The package uses rclpy's public API only (issue 12), and each node is a module-level Node
subclass: checked on the source, so a private name slipping back in fails here."""
import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / 'robot_dynamics'
PRIVATE = re.compile(r'rclpy\.impl|_rclpy|take_message|_callback_type|implementation_singleton')


def sources():
    files = sorted(PACKAGE.rglob('*.py'))
    assert len(files) > 50, files        # the package, not an empty folder
    return files


def test_no_private_rclpy_names_in_the_package():
    found = [f'{path.relative_to(PACKAGE.parent)}:{n}: {line.strip()}'
             for path in sources()
             for n, line in enumerate(path.read_text().splitlines(), 1) if PRIVATE.search(line)]
    assert not found, '\n'.join(found)


def nested_node_classes(tree):
    """(line, class name, function name) of each Node subclass defined inside a function."""
    out = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.ClassDef) and any(
                    (isinstance(b, ast.Name) and b.id.endswith('Node'))
                    or (isinstance(b, ast.Attribute) and b.attr.endswith('Node')) for b in node.bases):
                out.append((node.lineno, node.name, fn.name))
    return out


def test_no_node_class_is_defined_inside_a_function():
    nested = [f'{path.relative_to(PACKAGE.parent)}:{line} {cls} in {fn}()'
              for path in sources() for line, cls, fn in nested_node_classes(ast.parse(path.read_text()))]
    assert not nested, nested


def test_the_checks_find_what_they_look_for():
    assert PRIVATE.search('from rclpy.impl.implementation_singleton import rclpy_implementation')
    assert PRIVATE.search('got = sub.handle.take_message(t, True)')
    assert not PRIVATE.search('from rclpy.executors import SingleThreadedExecutor')
    tree = ast.parse('class Top(Node):\n    pass\n\ndef make():\n    class Inner(rclpy.node.Node):\n'
                     '        pass\n    return Inner\n')
    assert nested_node_classes(tree) == [(5, 'Inner', 'make')]
