"""One executable lookup for the test helpers, the launcher and the demo
(robot_dynamics.paths.find_executable): the ament index's lib/<pkg> first (colcon, ROS), then
next to the Python (pip, venv), then PATH; a miss names every place it looked."""
import os
import sys
from pathlib import Path

import pytest

from robot_dynamics import paths, testing


def fake_prefix(root: Path, package='robot_dynamics', executables=('simulated_plant',)) -> Path:
    """An install prefix as colcon lays it out: the ament index marker and lib/<package>/<exe>."""
    marker = root / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    marker.parent.mkdir(parents=True)
    marker.write_text('')
    lib = root / 'lib' / package
    lib.mkdir(parents=True)
    for name in executables:
        (lib / name).write_text('#!/bin/sh\n')
        (lib / name).chmod(0o755)
    return root


def test_find_executable_order(tmp_path, monkeypatch):
    beside_python = Path(sys.executable).parent / 'simulated_plant'
    prefix = fake_prefix(tmp_path / 'install' / 'robot_dynamics')
    # 1. the ament index wins (under colcon test, the install space's nodes run)
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    assert paths.find_executable('simulated_plant') == prefix / 'lib' / 'robot_dynamics' / 'simulated_plant'
    assert testing.executable('simulated_plant') == str(prefix / 'lib' / 'robot_dynamics' / 'simulated_plant')
    # 2. not in the prefix's lib: next to the interpreter (the venv's console scripts)
    if beside_python.is_file():
        assert paths.find_executable('simulated_plant', package='other_pkg') == beside_python
    # 3. then PATH
    bindir = tmp_path / 'bin'
    bindir.mkdir()
    (bindir / 'rd_only_on_path').write_text('#!/bin/sh\n')
    (bindir / 'rd_only_on_path').chmod(0o755)
    monkeypatch.setenv('PATH', f'{bindir}{os.pathsep}{os.environ["PATH"]}')
    assert paths.find_executable('rd_only_on_path') == bindir / 'rd_only_on_path'


def test_a_missing_executable_names_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    with pytest.raises(paths.ExecutableNotFound) as exc:
        testing.executable('rd_no_such_executable')
    text = str(exc.value)
    assert str(Path(sys.executable).parent / 'rd_no_such_executable') in text and 'PATH' in text
    assert 'not in the ament index' in text and 'source install/setup.bash' in text
    prefix = fake_prefix(tmp_path / 'p', executables=())
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    with pytest.raises(FileNotFoundError, match=str(prefix / 'lib' / 'robot_dynamics' / 'rd_no_such_executable')):
        paths.find_executable('rd_no_such_executable')
