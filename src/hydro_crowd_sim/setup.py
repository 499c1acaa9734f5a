"""Install hydro_crowd_sim as an ament_python package."""

from setuptools import find_packages, setup

package_name = 'hydro_crowd_sim'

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
        'The hydro-nav crowd simulator: deformable pedestrians, a humanoid agent, road '
        'scenarios and semantic sensors (core without ROS), and its ROS 2 node.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'sim_node = hydro_crowd_sim.sim_node:main',
        ],
    },
)
