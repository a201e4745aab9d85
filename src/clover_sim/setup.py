"""ament_python package clover_sim: also pip-installable into the project venv."""
from setuptools import find_packages, setup

PACKAGE = 'clover_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    package_data={'clover_sim.avr': ['shim.c']},
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},     # colcon test: run test/ with pytest
    zip_safe=True,
    maintainer='CLOVER lab',
    maintainer_email='clover-lab@example.org',
    description="The virtual CLOVER robot: firmware, IMU and transport, driven by clover_model; speaks the real wire protocol.",
    license='Apache-2.0',
    entry_points={'console_scripts': ['clover_sim_node = clover_sim.node:main'],
                  'clover.commands': ['sim = clover_sim.sim_cli:register']},
)
