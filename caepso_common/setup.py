"""ament_python package caepso_common: shared by the world, the robots and the tools.

It holds the protocol, the message conversions, validation and the QoS profiles.
"""
from setuptools import setup

package_name = 'caepso_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='caepso-ros2 maintainers',
    maintainer_email='maintainers@caepso-ros2.org',
    description='Protocol, message conversions, validation and QoS shared by the CAEPSO world, robots and tools.',
    license='Apache-2.0',
    tests_require=['pytest'],
)
