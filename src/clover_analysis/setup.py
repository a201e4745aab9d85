"""ament_python package clover_analysis: also pip-installable into the project venv."""
from setuptools import find_packages, setup

PACKAGE = 'clover_analysis'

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
    description="Jump detector, live analysis node and offline analyzer for CLOVER IMU recordings.",
    license='Apache-2.0',
    entry_points={'console_scripts': ['clover_analysis_node = clover_analysis.node:main'],
                  'clover.commands': ['analyze = clover_analysis.analyze_cli:register',
                                      'analyze-audio = clover_analysis.audio.cli:register']},
)
