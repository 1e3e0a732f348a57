"""The package builds with colcon the way a ROS user builds it, and the install space works.

Slow by nature (marked ``slow``): a real ``colcon build`` of a copy of the sources (1–2 s of
setuptools on an idle machine, more when loaded) and three interpreter starts from the install
space. The build runs in a temporary folder, on a copy of the tree without .venv/.git/build
output, so it never writes into the checkout.

Checked: every console script declared in setup.py's ``CONSOLE_SCRIPTS`` is installed in
``install/robot_dynamics/lib/robot_dynamics/`` (where ``ros2 run`` looks), the ament index
marker, package.xml and every bundled model are under ``share/``, ``robot-dynamics --help``
runs from the install after ``. install/setup.sh``, and ``robot-dynamics models`` run from the
install finds the models through the install's share folder, with the source tree made
unimportable in that run.
"""
from __future__ import annotations

import ast
import os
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
def colcon_install(tmp_path_factory):
    """Copy the sources, `colcon build` them; returns the install folder (the slow part)."""
    colcon = Path(sys.executable).parent / 'colcon'
    assert colcon.exists(), f'{colcon} is missing: colcon-core/colcon-ros are pinned in requirements.txt'
    root = tmp_path_factory.mktemp('colcon')
    src = root / 'src' / PACKAGE
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(*IGNORED))
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [sys.prefix] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    env.pop('ROBOT_DYNAMICS_SHARE', None)
    outputs = ('build', 'install', 'log')
    before = {d for d in outputs if (REPO / d).exists()}
    proc = run([str(colcon), '--log-base', str(root / 'log'), 'build', '--base-paths', str(root / 'src'),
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
    env['PATH'] = f'{Path(sys.executable).parent}{os.pathsep}{env.get("PATH", "")}'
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
