"""Install hydro_nav_policy as an ament_python package."""

from setuptools import find_packages, setup

package_name = 'hydro_nav_policy'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # the shipped semantic encoders (feature_extractor.MODELS_DIR), installed with the code
    package_data={package_name: ['models/*.pt', 'models/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hydro-nav developers',
    maintainer_email='hydro-nav@users.noreply.github.com',
    description=(
        'Hydrodynamics Regularization for Stable-Baselines3, the crowd-navigation '
        'Gymnasium env, the feature extractor, and the policy and trainer ROS 2 nodes.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'policy_node = hydro_nav_policy.policy_node:main',
            'trainer_node = hydro_nav_policy.trainer_node:main',
        ],
    },
)
