"""Issue 16, hostile input at the level of the pure checks: finite values of absurd magnitude are
refused like NaN (and called "out of range", not "non-finite"), no output of the controller core
carries a non-finite number, and a refusal quotes a bounded amount of the message.

The node-level regressions of the same items are in test/integration/test_hostile_input.py."""
import math

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.bounds import (
    EFFORT_BOUND,
    LINE_CHARS,
    POSITION_BOUND,
    VELOCITY_BOUND,
    clip,
    quote_names,
    verdict,
)
from robot_dynamics.control import InputRejected, TorqueControllerCore
from robot_dynamics.control.controller import counter_names
from robot_dynamics.control.joint_map import JointMap
from robot_dynamics.control.laws import LAWS
from robot_dynamics.sim.command import CommandInput

J = ['joint1', 'joint2']


@pytest.fixture
def model():
    return rd.load_model('planar_2r')


def test_verdict_separates_non_finite_from_out_of_range():
    assert verdict([], 1.0) is None
    assert verdict([-0.0, 1.0, -1.0], 1.0) is None               # the bound itself is in range
    assert verdict(np.array([0.5, -0.5]), 1.0) is None
    assert verdict([0.0, math.nan], 1.0) == 'non_finite'
    assert verdict([math.inf, -math.inf], 1.0) == 'non_finite'   # the sum is NaN
    assert verdict([1e308, 0.0], 1e6) == 'out_of_range'
    assert verdict([1e308, 1e308], 1e6) == 'out_of_range'        # the sum overflows: still finite values
    assert verdict([1e308, math.nan], 1e6) == 'non_finite'       # NaN wins
    assert verdict([math.nextafter(1.0, 2.0)], 1.0) == 'out_of_range'


def test_huge_finite_positions_are_out_of_range_not_non_finite():
    """Issue 16 item 10: [1e308, 1e308] was reported as "non-finite"."""
    jm = JointMap(J)
    for pos in ([1e308, 0.0], [1e308, 1e308], [-1e7, 0.0]):
        with pytest.raises(InputRejected) as exc:
            jm.gather(J, pos, [0.0, 0.0])
        assert exc.value.cause == 'out_of_range'
        assert 'non-finite' not in str(exc.value) and 'out of range' in str(exc.value)
        assert 'position[joint1]=' in str(exc.value) and '1e+06 rad or m' in str(exc.value)
    for field, bound in (('velocity', VELOCITY_BOUND), ('effort', EFFORT_BOUND)):
        arrays = {'velocity': [0.0, 0.0], 'effort': [0.0, 0.0], field: [0.0, bound * 1.5]}
        with pytest.raises(InputRejected, match=rf'{field}\[joint2\]') as exc:
            jm.gather(J, [0.0, 0.0], arrays['velocity'], arrays['effort'])
        assert exc.value.cause == 'out_of_range'
        arrays[field] = [0.0, bound]                               # at the bound: accepted
        jm.gather(J, [POSITION_BOUND, -POSITION_BOUND], arrays['velocity'], arrays['effort'])


def test_a_refusal_of_a_huge_message_quotes_a_few_entries():
    """Issue 16 item 10: a 100 000-name message gave a 1 MB log line."""
    n = 100_000
    names = [f'j{k}' for k in range(n)]
    cases = [
        (names, [math.nan] * n, [0.0] * n, 'non_finite'),
        (names, [1e300] * n, [0.0] * n, 'out_of_range'),
        (names, [0.0] * n, [0.0] * n, 'missing_joint'),
        (names + ['j1'], [0.0] * (n + 1), [0.0] * (n + 1), 'duplicate_joint'),
        (names, [], [], 'missing_position'),
        (['x' * 1_000_000], [0.0], [0.0], 'missing_joint'),      # one name of a megabyte
    ]
    for nm, pos, vel, cause in cases:
        with pytest.raises(InputRejected) as exc:
            JointMap(J, allow_extra=True).gather(nm, pos, vel, require_velocity=True)
        assert exc.value.cause == cause
        assert len(str(exc.value)) < LINE_CHARS, (cause, len(str(exc.value)))
    with pytest.raises(InputRejected, match=r"unknown joint name\(s\) \['j0'.*\(100000 names\)") as exc:
        JointMap(J).gather(names, [0.0] * n)
    assert len(str(exc.value)) < LINE_CHARS
    assert len(quote_names(['y' * 10_000] * 50)) < 700
    assert clip('z' * 5000, 100) == 'z' * 100 + '... (5000 characters)'


@pytest.mark.parametrize('law', ['pd_gravity', 'computed_torque'])
def test_the_state_of_item_1_is_refused_by_the_core(model, law):
    """Issue 16 item 1: positions [1e308, ...] passed the input check (and the diagnostics timer
    then failed on them); item 3/4: q̇ = 1e307, 1e200 were answered."""
    core = TorqueControllerCore(model, control_law=law)
    for q, qd in (([1e308, 0.0], [0.0, 0.0]), ([1e308, 1e308], [0.0, 0.0]), ([0.0, 0.0], [1e307, 0.0]),
                  ([0.0, 0.0], [1e200, 1e200])):
        with pytest.raises(InputRejected) as exc:
            core.on_state(J, q, qd, [], 0)
        assert exc.value.cause == 'out_of_range'
    assert core.counters['joint_states.rejected.out_of_range'] == 4
    assert core.counters['commands'] == 0 and core.state is None


def test_setpoint_and_wrench_of_absurd_magnitude_are_refused(model):
    """Issue 16 item 3: a setpoint velocity of 1e307 gave infinite feedback and saturation terms."""
    core = TorqueControllerCore(model, control_law='pd_gravity')
    core.on_state(J, [0.0, 0.0], [0.0, 0.0], [], 0)
    for q, qd, ff in (([0.0, 0.0], [1e307, 0.0], []), ([1e308, 0.0], [], []), ([0.0, 0.0], [], [1e300, 0.0])):
        with pytest.raises(InputRejected) as exc:
            core.on_setpoint(J, q, qd, ff, 0, 1)
        assert exc.value.cause == 'out_of_range'
    assert core.counters['setpoint.rejected.out_of_range'] == 3
    for w, cause in (([1e308, 0, 0, 0, 0, 0], 'out_of_range'), ([0, 0, 0, 0, 0, math.nan], 'non_finite')):
        with pytest.raises(InputRejected, match='wrench') as exc:
            core.on_wrench('', w, 2)
        assert exc.value.cause == cause
    assert core.counters['wrench.rejected.out_of_range'] == core.counters['wrench.rejected.non_finite'] == 1
    names = counter_names()
    for key in ('joint_states.rejected.out_of_range', 'setpoint.rejected.out_of_range',
                'wrench.rejected.out_of_range', 'setpoint.rejected.malformed', 'wrench.rejected.malformed'):
        assert key in names


@pytest.mark.parametrize('law', list(LAWS))
def test_every_output_is_finite_at_the_bounds(law):
    """The largest inputs the checks let through give finite commands and terms on every law
    (Panda: 7 joints, friction-free; the terms add up to the command)."""
    model = rd.load_model('ur5e')
    n = model.dof
    names = list(model.joint_names)
    core = TorqueControllerCore(model, control_law=law, kp=[1e3], kd=[1e2])
    rng = np.random.default_rng(16)
    for k in range(20):
        sign = rng.choice([-1.0, 1.0], size=(4, n))
        q = sign[0] * POSITION_BOUND
        qd = sign[1] * VELOCITY_BOUND
        core.on_setpoint(names, -q, sign[2] * VELOCITY_BOUND, sign[3] * EFFORT_BOUND, 0, k)
        core.on_wrench('', rng.choice([-1.0, 1.0], 6) * EFFORT_BOUND, k)
        out = core.on_state(names, q, qd, [], k)
        for a in (out.effort, out.q_d, out.qd_d, out.terms):
            assert np.isfinite(a).all()
        np.testing.assert_allclose(out.terms.sum(axis=0), out.effort, rtol=0, atol=1e-6 * EFFORT_BOUND)


def test_the_plant_refuses_commands_of_absurd_magnitude():
    cmd = CommandInput(2, timeout=0.1)
    for data, cause in (([1e300, 0.0], 'out_of_range'), ([1e308, 1e308], 'out_of_range'),
                        ([-1e10, 0.0], 'out_of_range'), ([math.nan, 1e300], 'non_finite')):
        reason = cmd.offer(data, 0.0)
        assert isinstance(reason, str) and cmd.counters[cause] >= 1
        assert ('out of range' in reason) == (cause == 'out_of_range'), reason
    assert cmd.counters['out_of_range'] == 3 and cmd.counters['non_finite'] == 1
    assert cmd.status == 'never' and cmd.torque(0.0).tolist() == [0.0, 0.0]
    assert cmd.offer([EFFORT_BOUND, -EFFORT_BOUND], 0.0) is None        # at the bound: a command
    assert len(cmd.offer([math.nan] * 100_000, 0.0)) < LINE_CHARS
    assert len(cmd.malformed('x' * 100_000)) < LINE_CHARS
