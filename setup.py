"""ament_python set-up of hydrofdi_ros (also installable with plain pip)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'hydrofdi_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml', 'rosbags', 'mcap', 'matplotlib'],
    zip_safe=True,
    maintainer='hydrofdi_ros maintainers',
    maintainer_email='maintainers@hydrofdi.dev',
    description='Energy-balance control surface disconnection detection (ROS 2 Jazzy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'hydrofdi = hydrofdi_ros.cli:main',
            'plant_simulator = hydrofdi_ros.nodes.plant_simulator:main',
            'fault_model = hydrofdi_ros.nodes.fault_model:main',
            'detector = hydrofdi_ros.nodes.detector:main',
            'recorder = hydrofdi_ros.nodes.recorder:main',
            'bag_player = hydrofdi_ros.nodes.bag_player:main',
        ],
    },
)
