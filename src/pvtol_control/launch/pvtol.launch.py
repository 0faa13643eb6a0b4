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

"""
Launch the PVTOL suite: the controller and a backend (the sim, or the MAVLink bridge).

    ros2 launch pvtol_control pvtol.launch.py [backend:=sim|mavlink] [namespace:=pvtol]
        [params_file:=...] [use_sim_time:=false] [realtime_factor:=1.0]
        [mavlink_params_file:=...] [vehicle_url:=] [vehicle_args:=...] [controller:=true]
        [pose_source:=autopilot|tracker] [tracker_topic:=/vrpn_mocap/<body>/pose]
        [tracker_sim:=false] [truth_url:=tcp:127.0.0.1:5762]

With use_sim_time:=true the sim publishes /clock (at realtime_factor times real time)
and the controller follows it.  backend:=mavlink starts the bridge and, unless
vehicle_url names a real vehicle, the MAVLink vehicle simulator; nothing flies until
the operator calls the bridge's ~/arm and ~/enable services.  controller:=false leaves the
controller out (run your own, or start it by hand:
ros2 run pvtol_control controller --ros-args -r __ns:=/pvtol -r __node:=pvtol_controller
--params-file ...).  pose_source:=tracker flies the bridge on a motion-capture pose on
tracker_topic (docs/indoors.md); tracker_sim:=true starts the tracker simulator
(``pvtol_sim`` ``tracker``) publishing there from a simulator's truth on truth_url.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

BACKENDS = ('sim', 'mavlink')


def _nodes(context):
    backend = LaunchConfiguration('backend').perform(context)
    if backend not in BACKENDS:
        raise RuntimeError(f'backend:={backend} is not one of {", ".join(BACKENDS)}')
    namespace = LaunchConfiguration('namespace').perform(context)
    params_file = LaunchConfiguration('params_file').perform(context)
    if not os.path.isfile(params_file):
        raise RuntimeError(f'params_file:={params_file} does not exist')
    use_sim_time = LaunchConfiguration('use_sim_time').perform(context).lower() == 'true'
    rtf = float(LaunchConfiguration('realtime_factor').perform(context))
    nodes = []
    if LaunchConfiguration('controller').perform(context).lower() != 'false':
        nodes.append(Node(package='pvtol_control', executable='controller',
                          name='pvtol_controller', namespace=namespace, output='screen',
                          emulate_tty=True,
                          parameters=[params_file, {'use_sim_time': use_sim_time}]))
    if backend == 'sim':
        nodes.append(Node(package='pvtol_sim', executable='sim', name='pvtol_sim',
                          namespace=namespace, output='screen', emulate_tty=True,
                          parameters=[params_file, {'publish_clock': use_sim_time,
                                                    'realtime_factor': rtf}]))
    else:
        nodes.extend(_mavlink_nodes(context, namespace, params_file))
    return nodes


def _mavlink_nodes(context, namespace, params_file):
    mavlink_params = LaunchConfiguration('mavlink_params_file').perform(context)
    if not os.path.isfile(mavlink_params):
        raise RuntimeError(f'mavlink_params_file:={mavlink_params} does not exist')
    url = LaunchConfiguration('vehicle_url').perform(context)
    bridge_params = [mavlink_params] + ([{'url': url}] if url else [])
    pose_source = LaunchConfiguration('pose_source').perform(context)
    topic = LaunchConfiguration('tracker_topic').perform(context)
    if pose_source:
        bridge_params.append({'pose_source': pose_source})
    if topic:
        bridge_params.append({'tracker_topic': topic})
    actions = [Node(package='pvtol_bridge', executable='bridge', name='pvtol_bridge',
                    namespace=namespace, output='screen', emulate_tty=True,
                    parameters=bridge_params)]
    if LaunchConfiguration('tracker_sim').perform(context).lower() == 'true':
        tracker = {'truth_url': LaunchConfiguration('truth_url').perform(context)}
        if topic:
            tracker['topic'] = topic
        actions.append(Node(package='pvtol_sim', executable='tracker', name='pvtol_tracker',
                            namespace=namespace, output='screen', emulate_tty=True,
                            parameters=[tracker]))
    if not url:
        # The vehicle simulator is a plain MAVLink endpoint, not a ROS node: it reads
        # the plant from params_file and the RC mapping and link from mavlink_params.
        extra = LaunchConfiguration('vehicle_args').perform(context).split()
        actions.append(ExecuteProcess(
            cmd=[ExecutableInPackage('mavlink_vehicle', 'pvtol_sim'),
                 '--params-file', params_file, '--params-file', mavlink_params, *extra],
            name='mavlink_vehicle', output='screen', emulate_tty=True))
    return actions


def generate_launch_description():
    share = get_package_share_directory('pvtol_control')
    return LaunchDescription([
        DeclareLaunchArgument('backend', default_value='sim',
                              description='sim: the simulated vehicle; mavlink: the bridge',
                              choices=list(BACKENDS)),
        DeclareLaunchArgument('namespace', default_value='pvtol',
                              description='namespace of the topics and nodes'),
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'paper.yaml'),
                              description='ROS 2 params file for every node'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='true: the sim publishes /clock, the controller '
                                          'follows it'),
        DeclareLaunchArgument('realtime_factor', default_value='1.0',
                              description='sim seconds per wall second (needs use_sim_time)'),
        DeclareLaunchArgument('mavlink_params_file',
                              default_value=os.path.join(share, 'config',
                                                         'mavlink_ardupilot.yaml'),
                              description='backend:=mavlink: bridge (and vehicle simulator) '
                                          'parameters; mavlink_px4.yaml for PX4'),
        DeclareLaunchArgument('controller', default_value='true',
                              description='false: no controller node (bring your own, or '
                                          'start and stop it by hand)'),
        DeclareLaunchArgument('vehicle_url', default_value='',
                              description='backend:=mavlink: pymavlink URL of a real vehicle; '
                                          'empty starts the MAVLink vehicle simulator'),
        DeclareLaunchArgument('vehicle_args', default_value='',
                              description='backend:=mavlink without vehicle_url: more '
                                          'arguments of the vehicle simulator (see python -m '
                                          'pvtol_sim.mavlink_vehicle --help)'),
        DeclareLaunchArgument('pose_source', default_value='',
                              description='backend:=mavlink: autopilot or tracker (empty: the '
                                          "mavlink_params_file's pose_source)"),
        DeclareLaunchArgument('tracker_topic', default_value='',
                              description='pose_source:=tracker: the PoseStamped of the '
                                          'motion-capture driver (e.g. /vrpn_mocap/<body>/pose; '
                                          "empty: the params file's, tracker/pose)"),
        DeclareLaunchArgument('tracker_sim', default_value='false',
                              description='true: start the tracker simulator, publishing on '
                                          "tracker_topic from the simulator's truth on "
                                          'truth_url (a rehearsal; never with a real tracker)'),
        DeclareLaunchArgument('truth_url', default_value='tcp:127.0.0.1:5762',
                              description="tracker_sim:=true: the simulator's truth link "
                                          "(ArduCopter SITL's second port; PX4 SIH: "
                                          'udpin:127.0.0.1:14540)'),
        OpaqueFunction(function=_nodes),
    ])
