from glob import glob

from setuptools import find_packages, setup

package_name = 'myoe_lab'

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
    description='Experiments and benchmarks of the MYOE agent, apart from the product.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'main_job = myoe_lab.main_job:main',
            'evaluate = myoe_lab.evaluate:main',
            'sweep = myoe_lab.sweep:main',
            'report = myoe_lab.report:main',
            'regret_probe = myoe_lab.regret_probe:main',
            'regret_table = myoe_lab.regret_table:main',
            'real_arm_table = myoe_lab.real_arm_table:main',
            'policy_agreement = myoe_lab.policy_agreement:main',
            'pack_results = myoe_lab.results_pack:main',
            'cell_time = myoe_lab.cell_time:main',
            'bc_floor = myoe_lab.bc_floor:main',
            'ablation = myoe_lab.ablation:main',
            'bench = myoe_lab.bench:main',
            'bench_agent = myoe_lab.bench_agent:main',
            'bench_graph = myoe_lab.bench_graph:main',
            'bench_learner = myoe_lab.bench_learner:main',
            'bench_replay = myoe_lab.bench_replay:main',
        ],
    },
)
