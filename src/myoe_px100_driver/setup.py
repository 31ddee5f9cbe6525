from glob import glob

from setuptools import find_packages, setup

package_name = 'myoe_px100_driver'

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
    description='Trossen PincherX-100 behind the MYOE robot interface.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'px100_driver = myoe_px100_driver.px100_node:main',
            'px100_emulator = myoe_px100_driver.emulator:main',
            'success_key = myoe_px100_driver.success_key:main',
            'px100_bench_bus = myoe_px100_driver.bench_bus:main',
        ],
    },
)
