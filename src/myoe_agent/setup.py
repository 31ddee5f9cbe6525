from glob import glob

from setuptools import find_packages, setup

package_name = 'myoe_agent'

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
    description='The MYOE agent and the learning nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'actor = myoe_agent.nodes.actor:main',
            'learner = myoe_agent.nodes.learner:main',
            'replay_server = myoe_agent.nodes.replay_server:main',
            'record_demo = myoe_agent.nodes.record_demo:main',
            'bringup = myoe_agent.tools.bringup:main',
            'bag_to_episodes = myoe_agent.tools.bag_to_episodes:main',
            'record_demos = myoe_agent.tools.record_demos:main',
        ],
    },
)
