from setuptools import find_packages, setup

package_name = 'tbm_thrust_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'numba'],
    zip_safe=True,
    maintainer='TBM thrust suite developers',
    maintainer_email='tbm-thrust@example.org',
    description='Thrust-zone controllers (PID, ASMC) and metrics for the TBM thrust suite',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={'console_scripts': [
        'zone_controller = tbm_thrust_control.nodes.zone_controller_node:main',
        'attitude_controller = tbm_thrust_control.nodes.attitude_controller_node:main',
        'steering = tbm_thrust_control.nodes.steering_node:main',
        'machine_controllers = tbm_thrust_control.nodes.machine_controllers:main',
    ]},
)
