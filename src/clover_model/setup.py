"""ament_python package clover_model: also pip-installable into the project venv."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'clover_model'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},     # colcon test: run test/ with pytest
    zip_safe=True,
    maintainer='CLOVER lab',
    maintainer_email='clover-lab@example.org',
    description="The CLOVER paper's dynamical model (numpy/scipy, no ROS).",
    license='Apache-2.0',
    entry_points={'clover.commands': ['model = clover_model.cli:register']},
)
