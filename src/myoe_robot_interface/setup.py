from glob import glob

from setuptools import find_packages, setup

package_name = 'myoe_robot_interface'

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
    maintainer='MYOE-ROS developers',
    maintainer_email='myoe-ros@users.noreply.github.com',
    description='The robot side of MYOE-ROS, without torch: the robot contract, message '
                'conversions, node helpers, the hardware base and the pty-emulator base.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'camera = myoe_robot_interface.hardware.camera_node:main',
        ],
    },
)
