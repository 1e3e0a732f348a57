"""Joint-name matching of message-like arrays into model order, and every refusal cause."""
import array
import math

import numpy as np
import pytest

from robot_dynamics.control.joint_map import InputRejected, JointMap, finite
from robot_dynamics.exceptions import JointMismatch

JOINTS = ('a', 'b', 'c')


def d(*values):
    return array.array('d', values)   # what rclpy gives for float64[] fields


def test_any_order_is_matched_by_name():
    jm = JointMap(JOINTS)
    q, qd, tau = jm.gather(['c', 'a', 'b'], d(3.0, 1.0, 2.0), d(30.0, 10.0, 20.0), d())
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(qd, [10.0, 20.0, 30.0])
    assert tau is None


def test_identity_order_returns_copies():
    jm = JointMap(JOINTS)
    pos = d(1.0, 2.0, 3.0)
    q, _, _ = jm.gather(['a', 'b', 'c'], pos)
    pos[0] = 99.0
    assert q[0] == 1.0


def test_cache_follows_a_change_of_names():
    jm = JointMap(JOINTS)
    q1, _, _ = jm.gather(['a', 'b', 'c'], [1.0, 2.0, 3.0])
    q2, _, _ = jm.gather(['b', 'c', 'a'], [2.0, 3.0, 1.0])
    q3, _, _ = jm.gather(['a', 'b', 'c'], [1.0, 2.0, 3.0])
    for q in (q1, q2, q3):
        np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])


def test_extra_names_ignored_only_when_allowed():
    names = ['gripper', 'c', 'b', 'a']
    q, _, _ = JointMap(JOINTS, allow_extra=True).gather(names, [9.0, 3.0, 2.0, 1.0])
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    with pytest.raises(InputRejected, match="unknown joint name.*gripper") as exc:
        JointMap(JOINTS).gather(names, [9.0, 3.0, 2.0, 1.0])
    assert exc.value.cause == 'unknown_joint'


@pytest.mark.parametrize('names, pos, vel, eff, cause', [
    (['a', 'b', 'c'], [1.0, math.nan, 3.0], [], [], 'non_finite'),
    (['a', 'b', 'c'], [1.0, 2.0, 3.0], [0.0, math.inf, 0.0], [], 'non_finite'),
    (['a', 'b', 'c'], [1.0, 2.0, 3.0], [], [0.0, 0.0, -math.inf], 'non_finite'),
    (['a', 'b', 'c', 'x'], [1.0, 2.0, 3.0, math.nan], [], [], 'non_finite'),   # even on an ignored joint
    (['a', 'b', 'c'], [1.0, 2.0], [], [], 'length_mismatch'),
    (['a', 'b', 'c'], [1.0, 2.0, 3.0], [1.0], [], 'length_mismatch'),
    (['a', 'b', 'c'], [1.0, 2.0, 3.0], [], [1.0, 2.0, 3.0, 4.0], 'length_mismatch'),
    (['a', 'b', 'c'], [], [1.0, 2.0, 3.0], [], 'missing_position'),
    (['a', 'b', 'c'], [1.0, 2.0, 3.0], [], [], 'missing_velocity'),
    (['a', 'b', 'b'], [1.0, 2.0, 3.0], [0.0] * 3, [], 'duplicate_joint'),
    (['a', 'b'], [1.0, 2.0], [0.0] * 2, [], 'missing_joint'),
])
def test_refusal_causes(names, pos, vel, eff, cause):
    jm = JointMap(JOINTS, allow_extra=True)
    with pytest.raises(InputRejected) as exc:
        jm.gather(names, d(*pos), d(*vel), d(*eff), require_velocity=True)
    assert exc.value.cause == cause
    assert str(exc.value)


def test_messages_name_the_joints():
    jm = JointMap(JOINTS)
    with pytest.raises(InputRejected, match=r"velocity\[b\]=nan"):
        jm.gather(['a', 'b', 'c'], [0.0] * 3, [0.0, math.nan, 0.0])
    with pytest.raises(InputRejected, match=r"\['c'\] missing"):
        jm.gather(['a', 'b'], [0.0] * 2)


def test_a_refused_list_does_not_poison_the_cache():
    jm = JointMap(JOINTS)
    with pytest.raises(InputRejected):
        jm.gather(['a', 'a', 'c'], [1.0, 2.0, 3.0])
    q, _, _ = jm.gather(['c', 'b', 'a'], [3.0, 2.0, 1.0])
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])


def test_bad_target_lists():
    with pytest.raises(JointMismatch):
        JointMap([])
    with pytest.raises(JointMismatch, match='duplicate'):
        JointMap(['a', 'a'])


def test_finite():
    assert finite(d(1.0, -2.0))
    assert finite([])
    assert not finite([1.0, math.inf, -math.inf])
    assert not finite([1e308, 1e308])    # the sum overflows: too large to compute with anyway
    assert not finite(np.array([0.0, math.nan]))
