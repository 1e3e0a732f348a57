"""The one bounded YAML loader (robot_dynamics.yaml_io): it reads what the package's own files
hold exactly as yaml.safe_load does, and refuses alias bombs, deep nesting, cycles, oversized and
non-UTF-8 files with one line naming the source and the limit, before building anything. The
package's readers (DH model, trajectory, launch file, bag metadata) use it."""
import glob
import os
import time

import pytest
import yaml

from robot_dynamics import yaml_io
from robot_dynamics.exceptions import InvalidDHTable
from robot_dynamics.yaml_io import YAMLInputError, YAMLLimits, load_yaml_file, load_yaml_text

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def laughs(levels=9, width=9, indent=''):
    """Billion laughs: ``levels`` anchors, each ``width`` aliases of the previous (width**levels)."""
    lines = [f'{indent}x0: &a0 [' + ','.join(['"lol"'] * width) + ']']
    lines += [f'{indent}x{i}: &a{i} [' + ','.join([f'*a{i - 1}'] * width) + ']' for i in range(1, levels)]
    return '\n'.join(lines) + '\n'


def one_line(exc_info, *parts):
    msg = str(exc_info.value)
    assert '\n' not in msg and len(msg) < 300, msg
    for p in parts:
        assert p in msg, msg
    return msg


def test_shipped_yaml_files_load_as_safe_load_does():
    files = glob.glob(os.path.join(REPO, 'config', '**', '*.yaml'), recursive=True)
    assert len(files) >= 8
    for f in files:
        with open(f) as fh:
            assert load_yaml_file(f) == yaml.safe_load(fh), f


def test_aliases_and_merge_keys_within_bounds_work():
    doc = load_yaml_text('base: &b {kp: 1.0, kd: 2.0}\nj1: *b\nj2: {<<: *b, kd: 3.0}\n', 'gains')
    assert doc['j1'] == {'kp': 1.0, 'kd': 2.0} and doc['j2'] == {'kp': 1.0, 'kd': 3.0}


def test_billion_laughs_refused_fast_naming_the_limit():
    t0 = time.perf_counter()
    with pytest.raises(YAMLInputError) as info:
        load_yaml_text(laughs(), 'bomb.yaml')
    assert time.perf_counter() - t0 < 2.0
    one_line(info, 'bomb.yaml:', 'max_nodes')
    assert info.value.limit == 'max_nodes'


def test_alias_count_bounded_even_when_expansion_is_small():
    text = 'a: &a 1\nb: [' + ','.join(['*a'] * 2000) + ']\n'
    with pytest.raises(YAMLInputError) as info:
        load_yaml_text(text, 'many.yaml')
    one_line(info, 'many.yaml:', 'max_aliases')
    assert len(load_yaml_text(text, 'many.yaml', YAMLLimits(max_aliases=5000))['b']) == 2000


def test_depth_and_recursion_refused():
    with pytest.raises(YAMLInputError) as info:
        load_yaml_text('[' * 500 + ']' * 500, 'deep.yaml')
    one_line(info, 'deep.yaml:', 'max_depth')
    with pytest.raises(YAMLInputError) as info:
        load_yaml_text('a: &a [1, *a]\n', 'cycle.yaml')
    one_line(info, 'cycle.yaml:', 'recursive')


def test_size_bounded_and_file_read_no_further(tmp_path):
    with pytest.raises(YAMLInputError) as info:
        load_yaml_text('x: ' + 'a' * 100, 'big', YAMLLimits(max_bytes=50))
    one_line(info, 'big:', 'max_bytes')
    with pytest.raises(YAMLInputError) as info:      # an endless file is read only up to the bound
        load_yaml_file('/dev/zero', YAMLLimits(max_bytes=1 << 16))
    one_line(info, '/dev/zero', 'max_bytes')
    bad = tmp_path / 'latin1.yaml'
    bad.write_bytes(b'name: caf\xe9\n')
    with pytest.raises(YAMLInputError) as info:
        load_yaml_file(bad)
    one_line(info, str(bad), 'UTF-8')


def test_not_yaml_is_one_line_with_position():
    with pytest.raises(YAMLInputError) as info:
        load_yaml_text('name: x\nlinks: [\n  - a: 1\n', 'broken.yaml')
    msg = one_line(info, 'broken.yaml:', 'not valid YAML', 'line')
    with pytest.raises(YAMLInputError) as info:       # int() refuses > 4300 digits: not a crash here
        load_yaml_text('x: ' + '9' * 5000, 'digits.yaml')
    one_line(info, 'digits.yaml:', 'not valid YAML')
    assert msg.startswith('broken.yaml: ')


def test_readers_use_the_bounded_loader(tmp_path):
    from robot_dynamics.apps.launcher import LaunchError, load_launch_file
    from robot_dynamics.model.dh import load_dh_file
    from robot_dynamics.trajectory.plan import TrajectoryError, load_trajectory
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text('notes:\n' + laughs(indent='  ') + 'name: *a8\n')
    for loader, err in ((load_dh_file, InvalidDHTable), (load_trajectory, TrajectoryError),
                        (load_launch_file, LaunchError)):
        t0 = time.perf_counter()
        with pytest.raises(err) as info:
            loader(bomb)
        assert time.perf_counter() - t0 < 2.0, loader
        one_line(info, str(bomb), 'max_nodes')


def test_no_other_yaml_load_in_the_package():
    """Every YAML read goes through yaml_io (dumps are fine)."""
    offenders = []
    for f in glob.glob(os.path.join(REPO, 'robot_dynamics', '**', '*.py'), recursive=True):
        if f.endswith('yaml_io.py'):
            continue
        with open(f) as fh:
            text = fh.read()
        for call in ('yaml.safe_load(', 'yaml.load(', 'yaml.full_load(', 'yaml.unsafe_load(',
                     'yaml.load_all(', 'yaml.safe_load_all(', 'yaml.compose('):
            if call in text:
                offenders.append(f'{os.path.relpath(f, REPO)}: {call}')
    assert offenders == []
    assert yaml_io.DEFAULT_LIMITS.max_nodes >= 100_000
