"""Shared fixtures. Importing this keeps every ROS process of the test session on loopback DDS
with one private ROS_DOMAIN_ID (chosen here, inherited by every node process started)."""
import os
from pathlib import Path

import pytest

from robot_dynamics.testing import NodeProcess, RosProbe, isolate_ros

ENV = isolate_ros()
REPO = Path(__file__).resolve().parents[1]
# The textbook reference cases: the project's own copy (test/data/textbook) if present, else
# ../shared/textbook beside the checkout; ROBOT_DYNAMICS_TEXTBOOK overrides both.
_TEXTBOOK_CANDIDATES = [Path(p) for p in [os.environ.get('ROBOT_DYNAMICS_TEXTBOOK')] if p] + [
    REPO / 'test' / 'data' / 'textbook', REPO.parent / 'shared' / 'textbook']
TEXTBOOK = next((p for p in _TEXTBOOK_CANDIDATES if (p / 'cases.json').exists()), _TEXTBOOK_CANDIDATES[-1])


def pytest_report_header(config):
    return (f"ROS isolation: ROS_DOMAIN_ID={ENV['ROS_DOMAIN_ID']}, "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={ENV['ROS_AUTOMATIC_DISCOVERY_RANGE']}, "
            f"profile={ENV['FASTDDS_DEFAULT_PROFILES_FILE']}")


@pytest.fixture
def probe():
    """An in-process rclpy node on a private context (bounded spinning only)."""
    p = RosProbe()
    try:
        yield p
    finally:
        p.close()


@pytest.fixture
def launch(tmp_path):
    """Start node processes (console scripts); every one is stopped at teardown."""
    started = []

    def start(name, params=None, remaps=None, args=(), node_name=None):
        proc = NodeProcess(name, params=params, remaps=remaps, args=args, log_dir=tmp_path,
                           node_name=node_name)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()


@pytest.fixture(scope='session')
def textbook_dir():
    if not (TEXTBOOK / 'cases.json').exists():
        pytest.skip(f'textbook reference cases not found at {TEXTBOOK} (set ROBOT_DYNAMICS_TEXTBOOK)')
    return TEXTBOOK
