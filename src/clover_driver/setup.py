"""ament_python package clover_driver: also pip-installable into the project venv."""
from setuptools import find_packages, setup

PACKAGE = 'clover_driver'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},     # colcon test: run test/ with pytest
    zip_safe=True,
    maintainer='CLOVER lab',
    maintainer_email='clover-lab@example.org',
    description="Bluetooth-serial link to the CLOVER robot and its ROS driver node.",
    license='Apache-2.0',
    entry_points={'console_scripts': ['clover_driver_node = clover_driver.node:main']},
)
