"""ament_python package launch_scripts: the `caepso` CLI, the `monitor` node and data files."""
from glob import glob
import os

from setuptools import setup

package_name = 'launch_scripts'


def files(pattern):
    """Files matching pattern (an empty folder, or one holding only .gitkeep, gives []).

    Dangling symlinks (colcon --symlink-install leaves them in build/ when a file is removed) are
    not files.
    """
    return sorted(f for f in glob(pattern) if os.path.isfile(f))


setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name] + [f'{package_name}.{sub}' for sub in ('bags', 'batch', 'engines', 'verbs')],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', files('launch/*.launch.py')),
        ('share/' + package_name + '/config', files('config/*.yaml')),
        ('share/' + package_name + '/rviz', files('rviz/*.rviz')),
        ('share/' + package_name + '/knowledge', files('knowledge/*.yaml')),
        ('share/' + package_name + '/sweeps', files('sweeps/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='caepso-ros2 maintainers',
    maintainer_email='maintainers@caepso-ros2.org',
    description='Launcher, CLI and monitor of the CAEPSO swarm.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'caepso = launch_scripts.executables:caepso',
            'monitor = launch_scripts.executables:monitor',
        ],
    },
)
