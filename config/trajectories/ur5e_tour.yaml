# The demo's tour of the UR5e workspace: trapezoidal (LSPB) and quintic moves between waypoints,
# with one fast swing that challenges the controller. Joint order: the ur5e model's
# (shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3). rad, rad/s, rad/s^2, s.
# `time` = when the segment ends, in s since the trajectory's start (t = 0).
# Play it: setpoint_generator --ros-args -p model:=ur5e -p trajectory_file:=<this file>
# (or robot-dynamics launch robot_dynamics setpoints_ur5e.launch.yaml).
name: ur5e_tour
start: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]     # UR's "home": upper arm up, forearm level
max_velocity: 1.2                                        # rad/s, every move unless it says otherwise
max_acceleration: 4.0                                    # rad/s^2
segments:
  - {type: hold, duration: 0.3}
  - {type: trapezoid, name: reach_out, to: [0.9, -1.0, 1.2, -1.8, -1.5708, 0.6], time: 1.6}
  # the challenge: 1.8 rad of shoulder pan at up to 3 rad/s (the limit is pi) and 15 rad/s^2,
  # every joint synchronised to arrive together
  - {type: trapezoid, name: fast_swing, to: [-0.9, -1.5, 1.3, -1.2, -1.9, -0.4],
     max_velocity: 3.0, max_acceleration: 15.0}
  - {type: hold, duration: 0.4}
  - {type: quintic, name: lift, to: [-0.9, -1.9, 2.1, -1.8, -1.2, 0.0], time: 4.2}
  - {type: quintic, name: down, to: [-0.4, -1.0, 1.8, -2.3, -1.5708, 0.5], time: 5.8}
  - {type: trapezoid, name: across, to: [0.5, -1.3, 1.0, -1.3, -1.0, -0.8], time: 7.6}
  - {type: quintic, name: home, to: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0], time: 9.4}
  - {type: hold, duration: 0.6}
