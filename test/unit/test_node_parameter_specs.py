"""Every node's parameter table as data (no node started): scalar numbers carry a finite range that
is both the validator and the descriptor's range, huge values are refused, the controller core
refuses timeouts it would overflow or round to "off", and params-file keys match as rcl does."""
import math
from pathlib import Path

import pytest

from robot_dynamics.control.controller import TIMEOUTS, TorqueControllerCore
from robot_dynamics.control.gains import ControlConfigError
from robot_dynamics.nodes import (
    bag_player,
    mcap_recorder,
    setpoint_generator,
    simulated_plant,
    torque_controller,
)
from robot_dynamics.ros.params import Range, Type, _node_pattern, plain

TABLES = {'torque_controller': torque_controller.SPECS, 'simulated_plant': simulated_plant.SPECS,
          'setpoint_generator': setpoint_generator.SPECS, 'mcap_recorder': mcap_recorder._specs(),
          'bag_player': bag_player.SPECS}
SCALARS = [(node, s) for node, specs in TABLES.items() for s in specs
           if s.type in (Type.DOUBLE, Type.INTEGER)]


@pytest.mark.parametrize('node, spec', SCALARS, ids=[f'{n}.{s.name}' for n, s in SCALARS])
def test_every_scalar_number_has_a_finite_range_in_its_descriptor(node, spec):
    assert isinstance(spec.validate, Range), f'{node}.{spec.name} has no Range'
    lo, hi = spec.validate.descriptor_bounds
    assert math.isfinite(lo) and math.isfinite(hi) and lo <= spec.default <= hi
    assert spec.validate(spec.default) is None
    d = spec.descriptor()
    rng = d.floating_point_range if spec.type == Type.DOUBLE else d.integer_range
    assert len(rng) == 1 and (rng[0].from_value, rng[0].to_value) == (lo, hi)
    # the value that killed the controller (OverflowError), its negative, NaN: refused with a reason
    for bad in (1e300, -1e300, math.nan, hi * 2 + 1):
        value = bad if spec.type == Type.DOUBLE or not math.isfinite(bad) else int(bad)
        reason = spec.validate(value)
        assert isinstance(reason, str) and 'must be' in reason, (spec.name, bad)


@pytest.mark.parametrize('node, doc', [('torque_controller', 'torque_controller.md'),
                                       ('simulated_plant', 'simulated_plant.md')])
def test_the_docs_tables_state_each_range(node, doc):
    text = (Path(__file__).resolve().parents[2] / 'doc' / doc).read_text()
    for s in TABLES[node]:
        if isinstance(s.validate, Range):
            row = next(line for line in text.splitlines() if line.startswith(f'| `{s.name}`'))
            assert f'| {s.validate.brief()} |' in row, (s.name, row)


@pytest.mark.parametrize('key', TIMEOUTS)
def test_controller_timeouts_zero_or_between_the_documented_bounds(key):
    spec = next(s for s in torque_controller.SPECS if s.name == key)
    for value in (0.0, 1e-6, 0.5, 1e6):
        assert spec.validate(value) is None, value
    for value in (1e-12, 5e-7, 1e6 * 1.5, 1e300, -0.1):
        assert '(0 = off, else at least 1e-06 s)' in spec.validate(value), value


def test_the_core_refuses_what_it_would_overflow_or_round_to_off():
    import robot_dynamics as rd
    model = rd.load_model('planar_2r')
    for key, value in (('state_timeout', 1e300), ('setpoint_hold_ahead', 1e300), ('wrench_timeout', 1e300),
                       ('setpoint_timeout', 1e-12)):
        with pytest.raises(ControlConfigError, match=key):
            TorqueControllerCore(model, **{key: value})
        core = TorqueControllerCore(model)
        assert key in core.check(**{key: value})          # a reason, not OverflowError
    assert TorqueControllerCore(model, setpoint_timeout=1e-6).setpoint_timeout_ns == 1000


@pytest.mark.parametrize('key, fqn, matches', [
    ('/**', '/torque_controller', True), ('/**', '/a/b/torque_controller', True),
    ('torque_controller', '/torque_controller', True), ('/torque_controller', '/torque_controller', True),
    ('torque_controller', '/a/torque_controller', False), ('setpoint_generator', '/torque_controller', False),
    ('/*/torque_controller', '/a/torque_controller', True),
    ('/*/torque_controller', '/torque_controller', False),
    ('/a/torque_controller', '/a/torque_controller', True),
    ('/**/torque_controller', '/x/y/torque_controller', True),
])
def test_params_file_keys_match_node_names(key, fqn, matches):
    assert bool(_node_pattern(key).match(fqn)) is matches


def test_plain_drops_sphinx_markup():
    text = plain('Subscribes ``effort_commands``, steps the :class:`robot_dynamics.sim.Simulator` '
                 '(:mod:`~robot_dynamics.sim.lockstep`)')
    assert text == 'Subscribes effort_commands, steps the robot_dynamics.sim.Simulator (lockstep)'
