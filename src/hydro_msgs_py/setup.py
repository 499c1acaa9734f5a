"""Install hydro_msgs_py as an ament_python package."""

from setuptools import find_packages, setup

package_name = 'hydro_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hydro-nav developers',
    maintainer_email='hydro-nav@users.noreply.github.com',
    description=(
        'The hydro-nav topic contract: topic names, QoS, frames, semantic classes and '
        'numpy/ROS/rosbags conversions.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'contract_demo_publisher = hydro_msgs_py.contract_demo:main_publisher',
            'contract_check = hydro_msgs_py.contract_demo:main_check',
            'bag_recorder = hydro_msgs_py.recorder:main',
            'bag_replayer = hydro_msgs_py.replayer:main',
        ],
    },
)
