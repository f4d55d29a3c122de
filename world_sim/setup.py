"""ament_python package world_sim: the pure world model and the `world` node."""
from setuptools import setup

package_name = 'world_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name, package_name + '.core'],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='caepso-ros2 maintainers',
    maintainer_email='maintainers@caepso-ros2.org',
    description='World simulator of the CAEPSO swarm.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'world = world_sim.executables:world',
        ],
    },
)
