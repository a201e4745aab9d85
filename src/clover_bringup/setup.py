"""ament_python package clover_bringup: also pip-installable into the project venv."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'clover_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))),
        # base_link -> imu_link (the driver publishes it on /tf_static; docs/interfaces.md, Frames)
        ('share/' + PACKAGE + '/urdf', sorted(glob('urdf/*.urdf'))),
        # `ros2 launch clover_bringup clover.launch.py` on a full ROS install (docs/bringup.md)
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
        # colcon (colcon.pkg names it): a sourced workspace has `clover` on PATH
        ('share/' + PACKAGE + '/hook', ['hook/clover_path.dsv']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},     # colcon test: run test/ with pytest
    zip_safe=True,
    maintainer='CLOVER lab',
    maintainer_email='clover-lab@example.org',
    description="Configuration, bringup and the clover operator CLI.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': ['clover = clover_bringup.cli:main', 'clover_composed = clover_bringup.composed:main'],
        'clover.commands': [
            'record = clover_bringup.commands.record:register',
            'bag = clover_bringup.commands.bag:register',
            'replay = clover_bringup.commands.replay:register',
            'operator = clover_bringup.commands.operator:register',
            'jump = clover_bringup.commands.jump:register',
            'up = clover_bringup.commands.up:register',
            'demo = clover_bringup.commands.demo:register',
            'session = clover_bringup.commands.session:register',
            'param = clover_bringup.commands.param:register',
            'graph = clover_bringup.commands.graph:register',
            'topic = clover_bringup.commands.topic:register',
            'hc05-setup = clover_bringup.commands.hc05_setup:register']},
)
