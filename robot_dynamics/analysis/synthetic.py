"""Write a run held in numpy arrays as a bag with the topics the robot_dynamics nodes publish.

For offline simulations, tests and benchmarks: the bag looks like one the recorder made from a
live loop (same topics, types, stamps, receive times, QoS and the ``robot_dynamics`` model
record), and :func:`robot_dynamics.analysis.analyze_bag` reads it the same way.

* ``joint_states``: stamp, name, position q, velocity q̇, effort τ (applied);
* ``controller_state`` (if ``q_d`` is given): same stamp as the state it answers, q_d, q̇_d, τ_cmd;
* ``controller_terms`` (if ``terms``): names ``<term>/<joint>``, effort = the term's value;
* ``effort_commands`` (if ``tau_cmd``): Float64MultiArray of τ_cmd, received with controller_state;
* ``setpoint`` (optional): its own stamps, q and q̇;
* ``pose_setpoint`` (optional): PoseStamped, its own stamps, frame_id, position and quaternion.

Times in ns. ``log_ns`` (receive times) default to the stamps. Pure: the messages are encoded from the
installed ``.msg`` definitions (:meth:`robot_dynamics.bag.batch.MessageBatch.of`), without rclpy.
"""
from __future__ import annotations

import numpy as np

from robot_dynamics.bag.batch import MessageBatch, stamp_fields
from robot_dynamics.bag.writer import BagWriter, model_record

RELIABLE = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
            'deadline': {'sec': 9223372036, 'nsec': 854775807}, 'lifespan': {'sec': 9223372036, 'nsec': 854775807},
            'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
            'avoid_ros_namespace_conventions': False}


def _joint_state_rows(joints, stamp_ns, position, velocity, effort, names=None):
    n = len(joints)
    name = list(names or joints)
    k = len(name)
    batch = MessageBatch.of('sensor_msgs/msg/JointState', name=name,
                            position=[0.0] * (k if position is not None else 0),
                            velocity=[0.0] * (k if velocity is not None else 0),
                            effort=[0.0] * (k if effort is not None else 0))
    vals = stamp_fields(stamp_ns)
    for f, a in (('position', position), ('velocity', velocity), ('effort', effort)):
        if a is not None:
            vals[f] = np.asarray(a, float).reshape(-1, k if names else n)
    return batch.rows(len(stamp_ns), **vals)


def _pose_stream(pose):
    """('/pose_setpoint', type, log times, rows, None) of PoseStamped messages: one batch per frame_id
    (the strings are a batch template's), the rows in message order."""
    stamp = np.asarray(pose['stamp_ns'], np.int64)
    M = stamp.size
    position = np.asarray(pose['position'], float).reshape(M, 3)
    orientation = np.asarray(pose['orientation'], float).reshape(M, 4)
    frames = pose.get('frame_id', '')
    frames = [frames] * M if isinstance(frames, str) else list(frames)
    rows = [None] * M
    for frame in dict.fromkeys(frames):
        k = np.array([i for i, f in enumerate(frames) if f == frame])
        batch = MessageBatch.of('geometry_msgs/msg/PoseStamped', header={'frame_id': frame})
        vals = stamp_fields(stamp[k])
        for a, col in zip('xyz', position[k].T):
            vals[f'pose__position__{a}'] = col
        for a, col in zip('xyzw', orientation[k].T):
            vals[f'pose__orientation__{a}'] = col
        for i, r in zip(k.tolist(), batch.rows(k.size, **vals)):
            rows[i] = r
    return ('/pose_setpoint', 'geometry_msgs/msg/PoseStamped',
            np.asarray(pose.get('log_ns', stamp), np.int64), rows, None)


def write_run_bag(path, *, joints, stamp_ns, q, qd=None, tau=None, log_ns=None, q_d=None, qd_d=None,
                  tau_cmd=None, cs_log_ns=None, terms=None, effort_commands=True, setpoint=None,
                  model=None, model_joints=(), compression='zstd', chunk_size=1 << 20, overwrite=False,
                  pub_ns=None, cs_pub_ns=None, joint_reference=True, pose_setpoint=None):
    """Write the run; returns :class:`robot_dynamics.bag.writer.WrittenBag`.

    Args:
        joints: joint names; q, qd, tau: (N, n) measured state and applied torque.
        stamp_ns, log_ns: (N,) header stamps and receive times of joint_states.
        q_d, qd_d, tau_cmd, cs_log_ns: the controller's answers (one per state; NaN rows of
            q_d are states without an answer, not written); cs_log_ns their receive times.
        pub_ns, cs_pub_ns: send times (publish_time) of joint_states and of the answers (default:
            the receive times, as a recorder without source timestamps writes them).
        joint_reference: False writes controller_state as under cartesian_impedance: ``effort``
            only, ``position`` and ``velocity`` empty (q_d then only says which states were answered).
        terms: {term: (N, n)} for controller_terms.
        setpoint: {'stamp_ns', 'q', 'qd', 'log_ns'} arrays of a setpoint topic.
        pose_setpoint: {'stamp_ns', 'position' (M, 3), 'orientation' (M, 4: x, y, z, w),
            'frame_id' (one string, or M of them; default ''), 'log_ns'} of a pose_setpoint topic.
        model, model_joints: stored in the ``robot_dynamics`` metadata record.
    """
    stamp_ns = np.asarray(stamp_ns, np.int64)
    log_ns = stamp_ns if log_ns is None else np.asarray(log_ns, np.int64)
    streams = []       # (topic, type, log times, rows, publish times or None)
    streams.append(('/joint_states', 'sensor_msgs/msg/JointState', log_ns,
                    _joint_state_rows(joints, stamp_ns, q, qd, tau),
                    None if pub_ns is None else np.asarray(pub_ns, np.int64)))
    if q_d is not None:
        q_d = np.asarray(q_d, float)
        ans = np.isfinite(q_d).all(axis=1)
        cs_log = (log_ns if cs_log_ns is None else np.asarray(cs_log_ns, np.int64))[ans]
        cmd = None if tau_cmd is None else np.asarray(tau_cmd, float)[ans]
        streams.append(('/controller_state', 'sensor_msgs/msg/JointState', cs_log,
                        _joint_state_rows(joints, stamp_ns[ans], q_d[ans] if joint_reference else None,
                                          None if qd_d is None or not joint_reference
                                          else np.asarray(qd_d, float)[ans], cmd),
                        None if cs_pub_ns is None else np.asarray(cs_pub_ns, np.int64)[ans]))
        if cmd is not None and effort_commands:
            b = MessageBatch.of('std_msgs/msg/Float64MultiArray', data=[0.0] * len(joints))
            streams.append(('/effort_commands', 'std_msgs/msg/Float64MultiArray', np.maximum(cs_log - 1000, 0),
                            b.rows(int(ans.sum()), data=cmd), None))
        if terms:
            names = [f'{term}/{j}' for term in terms for j in joints]
            values = np.concatenate([np.asarray(terms[term], float)[ans] for term in terms], axis=1)
            streams.append(('/controller_terms', 'sensor_msgs/msg/JointState', cs_log + 1000,
                            _joint_state_rows(joints, stamp_ns[ans], None, None, values, names=names), None))
    if setpoint is not None:
        sp_stamp = np.asarray(setpoint['stamp_ns'], np.int64)
        streams.append(('/setpoint', 'sensor_msgs/msg/JointState',
                        np.asarray(setpoint.get('log_ns', sp_stamp), np.int64),
                        _joint_state_rows(joints, sp_stamp, setpoint['q'], setpoint.get('qd'), None), None))
    if pose_setpoint is not None:
        streams.append(_pose_stream(pose_setpoint))
    with BagWriter(path, compression=compression, chunk_size=chunk_size, overwrite=overwrite) as w:
        for topic, typ, _lt, _rows, _pt in streams:
            w.add_topic(topic, typ, qos_profiles=[RELIABLE])
        if model:
            w.add_metadata('robot_dynamics', model_record(str(model), model_joints))
        times = np.concatenate([s[2] for s in streams])
        which = np.concatenate([np.full(s[2].size, i) for i, s in enumerate(streams)])
        row = np.concatenate([np.arange(s[2].size) for s in streams])
        order = np.lexsort((which, times))
        records = [w.topics[s[0]] for s in streams]
        rows = [s[3] for s in streams]
        pubs = [s[4] for s in streams]
        for lt, i, r in zip(times[order].tolist(), which[order].tolist(), row[order].tolist()):
            pt = lt if pubs[i] is None else int(pubs[i][r])
            w.write_channel(records[i], rows[i][r].tobytes(), lt, pt, r + 1)
    return w.close()
