from glob import glob

from setuptools import find_packages, setup

package_name = 'frame_converter'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='frame_converter maintainers',
    maintainer_email='maintainers@frame-converter.example.com',
    description='ECEF Odometry and Imu republished in ECI and local NED/ENU frames.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'frame_converter = frame_converter.node:main',
            'convert_bag = frame_converter.bag:main',
        ],
    },
)
