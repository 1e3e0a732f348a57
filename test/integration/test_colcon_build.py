"""The package builds with colcon the way a ROS user builds it, and the install space works.

Slow by nature (marked ``slow``): a real ``colcon build`` of a copy of the sources (1–2 s of
setuptools on an idle machine, more when loaded) and three interpreter starts from the install
space. The build runs in a temporary folder, on a copy of the tree without .venv/.git/build
output, so it never writes into the checkout.

The build uses a Python that has every dependency but none of the package's scripts next to it
(as a system Python under ROS has): a copy of the venv's layout whose ``bin/`` holds only
``python3``. So the install space's scripts are the only ones there are.

Checked: every console script declared in setup.py's ``CONSOLE_SCRIPTS`` is installed in
``install/robot_dynamics/lib/robot_dynamics/`` (where ``ros2 run`` looks), the ament index
marker, package.xml, every bundled model and every launch file are under ``share/``,
``robot-dynamics --help`` runs from the install after ``. install/setup.sh``, and
``robot-dynamics models`` run from the install finds the models through the install's share
folder, with the source tree made unimportable in that run. colcon is what a ROS user has
(colcon-common-extensions): ``install/setup.bash`` is there and ``source install/setup.bash``
puts the package in the ament index, ``colcon list`` lists it; ``robot-dynamics launch`` from the
install finds the nodes in ``lib/robot_dynamics``; ``colcon test`` of a topic-level test passes
with ``colcon test-result --all`` clean.
"""
from __future__ import annotations

import ast
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = 'robot_dynamics'
IGNORED = ('.venv', '.git', 'build', 'install', 'log', '__pycache__', '*.egg-info', '.hypothesis',
           '.pytest_cache', 'demo_output', 'results', '*.pyc')
MARKER_MODEL = 'installed_only_marker_arm'
# Run before anything else in the child interpreters of the "models" check: drop setuptools'
# editable-install finder (the venv has `pip install -e .` of the checkout) and any sys.path
# entry inside the checkout (its .venv aside), so robot_dynamics can only come from the install.
GUARD = '''
import os, sys
REPO = {repo!r}
VENV = {venv!r}
sys.meta_path[:] = [f for f in sys.meta_path if '__editable__' not in getattr(f, '__module__', '')]
sys.path_hooks[:] = [h for h in sys.path_hooks if '__editable__' not in getattr(h, '__module__', '')]
sys.path[:] = [p for p in sys.path if p and not (
    (os.path.abspath(p) + os.sep).startswith(REPO + os.sep)
    and not (os.path.abspath(p) + os.sep).startswith(VENV + os.sep))]
sys.path_importer_cache.clear()
'''

pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def bare_python(tmp_path_factory) -> Path:
    """A Python with the venv's packages and libraries but nothing else in its ``bin/`` (where the
    venv has the package's console scripts): ``<root>/bin/python3``, ``lib`` and ``share`` linked
    to the venv's, the venv's ``pyvenv.cfg``."""
    venv = Path(sys.prefix)
    if not (venv / 'pyvenv.cfg').is_file():
        pytest.skip(f'{sys.prefix} is not a venv')
    root = tmp_path_factory.mktemp('bare_python')
    (root / 'bin').mkdir()
    shutil.copy(venv / 'pyvenv.cfg', root / 'pyvenv.cfg')
    for d in ('lib', 'share'):
        if (venv / d).exists():
            (root / d).symlink_to(venv / d)
    python = root / 'bin' / 'python3'
    python.symlink_to(os.path.realpath(sys.executable))
    proc = subprocess.run([str(python), '-c', 'import sys, rclpy, colcon_core; print(sys.executable)'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == str(python), proc.stderr
    assert sorted(os.listdir(root / 'bin')) == ['python3']
    return python


def bare_path() -> str:
    """$PATH without the venv's bin/ (which holds the package's scripts)."""
    venv_bin = str(Path(sys.executable).parent)
    return os.pathsep.join(p for p in os.environ.get('PATH', '').split(os.pathsep) if p and p != venv_bin)


def console_scripts() -> list[str]:
    """Executable names from setup.py's CONSOLE_SCRIPTS list (parsed, not imported)."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == 'CONSOLE_SCRIPTS' for t in node.targets):
            entries = ast.literal_eval(node.value)
            return [e.split('=')[0].strip() for e in entries]
    raise AssertionError('setup.py has no CONSOLE_SCRIPTS list')


def run(cmd, env, cwd, timeout=300, shell=False):
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          shell=shell, executable='/bin/sh' if shell else None)
    return proc


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory, bare_python):
    """Copy the sources, `colcon build` them with the bare Python; returns the install folder."""
    assert (Path(sys.executable).parent / 'colcon').exists(), 'colcon-common-extensions is pinned in requirements.txt'
    colcon = [str(bare_python), '-c', 'import sys; from colcon_core.command import main; sys.exit(main())']
    root = tmp_path_factory.mktemp('colcon')
    src = root / 'src' / PACKAGE
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(*IGNORED))
    env = dict(os.environ, PATH=bare_path())
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [sys.prefix] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    env.pop('ROBOT_DYNAMICS_SHARE', None)
    env.pop('PYTHONPATH', None)
    outputs = ('build', 'install', 'log')
    before = {d for d in outputs if (REPO / d).exists()}
    proc = run([*colcon, '--log-base', str(root / 'log'), 'build', '--base-paths', str(root / 'src'),
                '--build-base', str(root / 'build'), '--install-base', str(root / 'install'),
                '--event-handlers', 'console_direct-'], env, root, timeout=600)
    assert proc.returncode == 0, (f'colcon build failed ({proc.returncode}):\n'
                                  f'{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}')
    assert {d for d in outputs if (REPO / d).exists()} == before, 'the build wrote into the checkout'
    return root / 'install'


def site_packages(install: Path) -> Path:
    found = sorted((install / PACKAGE / 'lib').glob('python3*/site-packages'))
    assert found, f'no site-packages under {install / PACKAGE / "lib"}'
    return found[0]


def user_env(install: Path, extra_pythonpath=()) -> dict:
    """The environment of a user who ran `. install/setup.sh`: done by sourcing it in /bin/sh."""
    env = {k: v for k, v in os.environ.items() if k not in ('ROBOT_DYNAMICS_SHARE', 'PYTHONPATH')}
    env['PATH'] = bare_path()
    proc = run(f'. "{install}/setup.sh" && env -0', env, install.parent, shell=True)
    assert proc.returncode == 0, proc.stderr
    sourced = dict(item.split('=', 1) for item in proc.stdout.split('\0') if '=' in item)
    assert str(site_packages(install)) in sourced.get('PYTHONPATH', ''), sourced.get('PYTHONPATH')
    assert str(install / PACKAGE) in sourced.get('AMENT_PREFIX_PATH', '')
    if extra_pythonpath:
        sourced['PYTHONPATH'] = os.pathsep.join([*map(str, extra_pythonpath), sourced['PYTHONPATH']])
    return sourced


def test_console_scripts_installed(colcon_install):
    names = console_scripts()
    assert 'robot-dynamics' in names and len(names) >= 2
    lib = colcon_install / PACKAGE / 'lib' / PACKAGE
    missing = [n for n in names if not (lib / n).is_file()]
    assert not missing, f'not installed in {lib}: {missing} (have {sorted(os.listdir(lib))})'
    for n in names:
        assert os.access(lib / n, os.X_OK), f'{lib / n} is not executable'
        assert (lib / n).read_text().startswith('#!'), f'{lib / n} has no interpreter line'


def test_share_files_installed(colcon_install):
    share = colcon_install / PACKAGE / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()
    assert (share / PACKAGE / 'package.xml').read_text() == (REPO / 'package.xml').read_text()
    installed = sorted(p.name for p in (share / PACKAGE / 'config' / 'robots').glob('*.yaml'))
    source = sorted(p.name for p in (REPO / 'config' / 'robots').glob('*.yaml'))
    assert installed == source and 'planar_2r.yaml' in installed, (installed, source)
    assert (share / PACKAGE / 'config' / 'dds').is_dir()


def test_installed_executable_prints_help(colcon_install):
    env = user_env(colcon_install)
    exe = colcon_install / PACKAGE / 'lib' / PACKAGE / 'robot-dynamics'
    proc = run([str(exe), '--help'], env, colcon_install.parent, timeout=120)
    assert proc.returncode == 0, f'{proc.stdout}\n{proc.stderr}'
    assert proc.stdout.startswith('usage: robot-dynamics'), proc.stdout
    for sub in ('terms', 'inspect', 'models'):
        assert sub in proc.stdout


def test_installed_models_come_from_install_share(colcon_install, tmp_path):
    """`robot-dynamics models` from the install lists the install's share/config/robots, with the
    source tree unimportable: a model file present only in the install space shows up."""
    robots = colcon_install / PACKAGE / 'share' / PACKAGE / 'config' / 'robots'
    shutil.copy(robots / 'planar_2r.yaml', robots / f'{MARKER_MODEL}.yaml')
    guard = tmp_path / 'guard'
    guard.mkdir()
    (guard / 'sitecustomize.py').write_text(GUARD.format(repo=str(REPO), venv=str(Path(sys.prefix).resolve())))
    env = user_env(colcon_install, extra_pythonpath=[guard])
    cwd = tmp_path
    # the guard works: without the install on the path, robot_dynamics cannot be imported
    bare = dict(env, PYTHONPATH=str(guard))
    proc = run([sys.executable, '-c', 'import robot_dynamics'], bare, cwd, timeout=120)
    assert proc.returncode != 0 and 'No module named' in proc.stderr, (proc.stdout, proc.stderr)
    # with it, robot_dynamics and its share folder are the install's
    proc = run([sys.executable, '-c', 'import robot_dynamics, robot_dynamics.paths as p; '
                'print(robot_dynamics.__file__); print(p.share_dir())'], env, cwd, timeout=120)
    assert proc.returncode == 0, proc.stderr
    module_file, share = proc.stdout.split()
    assert Path(module_file).is_relative_to(site_packages(colcon_install)), module_file
    assert Path(share) == colcon_install / PACKAGE / 'share' / PACKAGE, share
    exe = colcon_install / PACKAGE / 'lib' / PACKAGE / 'robot-dynamics'
    proc = run([str(exe), 'models'], env, cwd, timeout=120)
    assert proc.returncode == 0, f'{proc.stdout}\n{proc.stderr}'
    listed = {line.split()[0] for line in proc.stdout.splitlines() if line.strip()}
    expected = {p.stem for p in robots.glob('*.yaml')}
    assert MARKER_MODEL in listed, proc.stdout
    assert expected <= listed, (expected, proc.stdout)


def bash(install: Path, script: str, timeout=120, **extra_env):
    """``script`` in bash after ``source install/setup.bash``, as a ROS user types it, with a PATH
    that has none of the venv's scripts."""
    env = {k: v for k, v in os.environ.items() if k not in ('ROBOT_DYNAMICS_SHARE', 'PYTHONPATH', 'AMENT_PREFIX_PATH')}
    env.update(PATH=bare_path(), **extra_env)
    return subprocess.run(['bash', '-c', f'source install/setup.bash && {script}'], env=env, cwd=install.parent,
                          capture_output=True, text=True, timeout=timeout)


def test_setup_bash_puts_the_package_in_the_ament_index_and_colcon_lists_it(colcon_install, bare_python):
    assert (colcon_install / 'setup.bash').is_file(), sorted(os.listdir(colcon_install))
    lookup = "from ament_index_python.packages import get_package_prefix as g; print(g('robot_dynamics'))"
    proc = bash(colcon_install, f'echo "$AMENT_PREFIX_PATH"; {bare_python} -c "{lookup}"')
    assert proc.returncode == 0, proc.stderr
    prefix_path, prefix = proc.stdout.split()
    assert str(colcon_install / PACKAGE) in prefix_path.split(os.pathsep)
    assert Path(prefix) == colcon_install / PACKAGE
    assert (Path(prefix) / 'lib' / PACKAGE / 'simulated_plant').is_file()
    proc = run([str(bare_python), '-c', 'import sys; from colcon_core.command import main; sys.exit(main())',
                '--log-base', os.devnull, 'list', '--base-paths', str(colcon_install.parent / 'src')],
               dict(os.environ, PATH=bare_path()), colcon_install.parent)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[:3] == [PACKAGE, str(colcon_install.parent / 'src' / PACKAGE), '(ros.ament_python)']


def test_shipped_launch_files_are_installed(colcon_install):
    installed = sorted(p.name for p in (colcon_install / PACKAGE / 'share' / PACKAGE / 'launch').iterdir())
    assert installed == sorted(p.name for p in (REPO / 'launch').glob('*.launch.yaml')), installed
    assert 'ur5e_loop.launch.yaml' in installed


def test_launch_from_the_install_finds_the_nodes_in_lib(colcon_install):
    """`robot-dynamics launch` after colcon build (it used to look only next to the interpreter):
    the ros2 launch way of naming the file, and the executables of the install space."""
    lib = colcon_install / PACKAGE / 'lib' / PACKAGE
    proc = bash(colcon_install, f'{lib}/robot-dynamics launch robot_dynamics ur5e_loop.launch.yaml --print')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    started = dict(line.split(': ', 1) for line in proc.stdout.splitlines() if ': ' in line and line[0] != ' '
                   and not line.startswith('#'))
    assert {n: c.split()[0] for n, c in started.items()} == {
        n: str(lib / n) for n in ('simulated_plant', 'setpoint_generator', 'torque_controller', 'mcap_recorder')}
    tour = colcon_install / PACKAGE / 'share' / PACKAGE / 'config' / 'trajectories' / 'ur5e_tour.yaml'
    assert f'trajectory_file: {tour}' in proc.stdout


def test_colcon_test_finds_the_nodes_of_the_install(colcon_install, bare_python):
    """`colcon test` in the workspace: topic-level tests start the install's node executables
    (they used to look only next to the interpreter: 74 failures); `colcon test-result --all`
    decides, as `colcon test` itself exits 0 whatever the tests did."""
    ws = colcon_install.parent
    colcon = [str(bare_python), '-c', 'import sys; from colcon_core.command import main; sys.exit(main())']
    env = {k: v for k, v in os.environ.items() if k not in ('ROBOT_DYNAMICS_SHARE', 'PYTHONPATH', 'AMENT_PREFIX_PATH')}
    env['PATH'] = bare_path()
    selection = ('test/integration/test_setpoint_generator.py test/integration/test_simulated_plant.py '
                 '-k "help or params0"')
    proc = run([*colcon, '--log-base', str(ws / 'log'), 'test', '--base-paths', str(ws / 'src'),
                '--build-base', str(ws / 'build'), '--install-base', str(colcon_install),
                '--event-handlers', 'console_direct-', '--pytest-args', *shlex.split(selection)],
               env, ws, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    result = run([*colcon, '--log-base', os.devnull, 'test-result', '--all', '--verbose',
                  '--test-result-base', str(ws / 'build')], env, ws)
    assert result.returncode == 0, result.stdout[-4000:]
    counts = re.search(r'Summary: (\d+) tests?, (\d+) errors?, (\d+) failures?, (\d+) skipped', result.stdout)
    assert counts and int(counts.group(1)) >= 3 and counts.group(2, 3) == ('0', '0'), result.stdout


def test_installed_package_ships_py_typed(colcon_install, tmp_path):
    """PEP 561: the install space's robot_dynamics has its ``py.typed`` marker (setup.py
    package_data), found through importlib.resources with the source tree unimportable."""
    guard = tmp_path / 'guard'
    guard.mkdir()
    (guard / 'sitecustomize.py').write_text(GUARD.format(repo=str(REPO), venv=str(Path(sys.prefix).resolve())))
    env = user_env(colcon_install, extra_pythonpath=[guard])
    code = ("import importlib.resources as r, robot_dynamics; print(robot_dynamics.__file__); "
            "print(r.files('robot_dynamics').joinpath('py.typed').is_file())")
    proc = run([sys.executable, '-c', code], env, tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    module_file, typed = proc.stdout.split()
    assert Path(module_file).is_relative_to(site_packages(colcon_install)), module_file
    assert typed == 'True'
