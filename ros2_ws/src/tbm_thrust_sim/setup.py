from glob import glob

from setuptools import find_packages, setup

package_name = 'tbm_thrust_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['scenarios/alignments/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'numba', 'mcap', 'mcap-ros2-support',
                      'matplotlib', 'pyyaml'],
    zip_safe=True,
    maintainer='TBM thrust suite developers',
    maintainer_email='tbm-thrust@example.org',
    description='TBM thrust-zone plant, scenarios, MCAP recording and embedded runner',
    license='Apache-2.0',
    extras_require={'test': ['pytest'], 'distributed': ['distributed>=2024.1']},
    entry_points={
        'console_scripts': [
            'tbm-sim = tbm_thrust_sim.entry:main',
            'plant = tbm_thrust_sim.nodes.plant_node:main',
            'scenario = tbm_thrust_sim.nodes.scenario_node:main',
            'recorder = tbm_thrust_sim.nodes.recorder_node:main',
            'replay = tbm_thrust_sim.nodes.replay_node:main',
            'container = tbm_thrust_sim.nodes.container:main',
        ],
    },
)
