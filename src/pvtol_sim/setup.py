# Copyright 2026 The PVTOL node suite authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

from setuptools import find_packages, setup

package_name = 'pvtol_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'pvtol_control', 'pvtol_bridge', 'matplotlib', 'pymavlink'],
    zip_safe=True,
    extras_require={'test': ['pytest']},
    maintainer='PVTOL node suite team',
    maintainer_email='pvtol-suite@example.com',
    description='The PVTOL model, the embedded runner and the sim node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim = pvtol_sim.sim_node:main',
            'mavlink_vehicle = pvtol_sim.mavlink_vehicle:main',
            'tracker = pvtol_sim.tracker_node:main',
        ],
    },
)
