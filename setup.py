"""ament_python packaging for robot_dynamics.

`colcon build` installs the console scripts into lib/robot_dynamics (see setup.cfg), so
`ros2 run robot_dynamics <executable>` finds them; `pip install .` puts the same scripts
on the venv's PATH.
"""
import os
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.dist import Distribution

package_name = 'robot_dynamics'


def config_data_files():
    """One data_files entry per folder under config/ (setuptools' glob is not recursive)."""
    entries = []
    for folder, _dirs, files in sorted(os.walk('config')):
        paths = sorted(os.path.join(folder, f) for f in files)
        if paths:
            entries.append((os.path.join('share', package_name, folder), paths))
    return entries


# Every node and tool, as `ros2 run robot_dynamics <name>` and on the venv's PATH.
CONSOLE_SCRIPTS = [
    'robot-dynamics = robot_dynamics.cli.main:main',
    'torque_controller = robot_dynamics.nodes.torque_controller:main',
    'simulated_plant = robot_dynamics.nodes.simulated_plant:main',
    'setpoint_generator = robot_dynamics.nodes.setpoint_generator:main',
    'mcap_recorder = robot_dynamics.nodes.mcap_recorder:main',
    'bag_player = robot_dynamics.nodes.bag_player:main',
]

class ScriptsOnPathForWheels(Distribution):
    """setup.cfg sends the scripts to lib/robot_dynamics for colcon (`setup.py develop/install`),
    where `ros2 run` looks. A wheel (`pip install .`, `pip install -e .`) must put them in bin/,
    on the venv's PATH, so for wheel builds those two options are dropped."""

    def parse_config_files(self, *args, **kwargs):
        super().parse_config_files(*args, **kwargs)
        if any(cmd in sys.argv for cmd in ('bdist_wheel', 'editable_wheel')):
            self.command_options.get('develop', {}).pop('script_dir', None)
            self.command_options.get('install', {}).pop('install_scripts', None)


setup(
    distclass=ScriptsOnPathForWheels,
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={package_name: ['py.typed']},      # PEP 561: the package ships its type hints
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.yaml'))),
    ] + config_data_files(),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='robot_dynamics maintainers',
    maintainer_email='maintainers@robot-dynamics.invalid',
    description='Manipulator dynamics for ROS 2: model, torque control, simulated plant, MCAP analysis.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
