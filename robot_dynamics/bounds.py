"""Which numbers a topic input may carry, and how a refusal quotes it (no rclpy, no model).

A message from another process is checked value by value before anything is computed with it.
Two kinds of number are refused, by the controller and by the plant alike:

* **non-finite**: NaN, +Inf, -Inf;
* **out of range**: finite, but of a magnitude no joint of a manipulator reaches, so that it can
  only be a fault (an uninitialised field, a unit error, a corrupted message, an adversary). The
  bounds are fixed physical bounds, the same for every model (``doc/conventions.md``, "Input
  ranges"):

  ================ ============= ===============================================================
  quantity         bound         why
  ================ ============= ===============================================================
  position         1e6 rad or m  160 000 turns of a continuous joint, 1000 km of a prismatic one;
                                 at 1e6 a double still resolves 1e-10 rad, beyond it sin(q)
                                 and cos(q) lose precision (1e16: a whole radian per ulp)
  velocity         1e6 rad/s     ~1e4 × the fastest joint made (UR5e wrist: 3.1 rad/s); the
                   or m/s        plant already faults at max(10 × velocity limit, 100)
  effort, wrench   1e9 N m or N  ~1e4 × the largest joint torque of an industrial arm; keeps every
                                 term of a command (and their sum) far from overflow
  acceleration     1e9 rad/s²    of a JointTrajectory point: ~1e5 × a fast joint's (1e4 rad/s²);
                   or m/s²       a spline over 1 ns between bounded points stays finite
  ================ ============= ===============================================================

  With every input within these bounds and finite gains, every law's terms are finite (C q̇ is
  of the order of q̇²: 1e12 × an inertia), so no output carries a non-finite number because an
  input was large.

:func:`verdict` is the fast check (one ``sum``, one ``min``, one ``max``: ~0.3 µs for 7 values),
:func:`detail` the text of a refusal, quoting at most :data:`QUOTE_ITEMS` entries, and
:func:`quote_names` / :func:`clip` keep every log line short whatever the message's size (a
100 000-name message gives a line of a few hundred characters, not a megabyte).
"""
from __future__ import annotations

import math

import numpy as np

POSITION_BOUND = 1e6     # rad or m
VELOCITY_BOUND = 1e6     # rad/s or m/s
EFFORT_BOUND = 1e9       # N m or N: joint efforts, feed-forward torques, commands, wrenches
ACCELERATION_BOUND = 1e9     # rad/s^2 or m/s^2: JointTrajectory point accelerations
QUATERNION_TOLERANCE = 0.1   # pose quaternions: |‖q‖ − 1| up to this is normalised; beyond (zero included): refused

UNITS = {'position': 'rad or m', 'velocity': 'rad/s or m/s', 'effort': 'N m or N', 'wrench': 'N or N m',
         'data': 'N m or N', 'acceleration': 'rad/s^2 or m/s^2'}
BOUNDS = {'position': POSITION_BOUND, 'velocity': VELOCITY_BOUND, 'effort': EFFORT_BOUND,
          'wrench': EFFORT_BOUND, 'data': EFFORT_BOUND, 'acceleration': ACCELERATION_BOUND}

NON_FINITE, OUT_OF_RANGE = 'non_finite', 'out_of_range'
QUOTE_ITEMS = 8          # entries (values or names) a refusal quotes
QUOTE_CHARS = 64         # characters of one quoted name
LINE_CHARS = 1000        # the longest text a node logs for one refused message


def verdict(values, bound: float):
    """None when every entry of the 1-D sequence ``values`` is finite with ``|x| <= bound``;
    else :data:`NON_FINITE` (some entry is NaN or ±Inf) or :data:`OUT_OF_RANGE`."""
    v = values.tolist() if isinstance(values, np.ndarray) else values
    if not len(v):
        return None
    if math.isfinite(sum(v)) and -bound <= min(v) and max(v) <= bound:
        return None
    if not all(math.isfinite(x) for x in v):
        return NON_FINITE
    if all(-bound <= x <= bound for x in v):
        return None          # the sum overflowed, every entry is in range (needs > 1e299 entries)
    return OUT_OF_RANGE


def detail(cause: str, names, **fields) -> str:
    """What is wrong, entry by entry, for a refusal with ``cause``: ``position[joint1]=nan``
    (non-finite) or ``velocity[joint2]=1e+200`` and the bound (out of range), at most
    :data:`QUOTE_ITEMS` entries and the number of the others. ``fields``: {field: values}."""
    parts, more, used = [], 0, []
    for field, values in fields.items():
        bound = BOUNDS.get(field, math.inf)
        for k, x in enumerate(values.tolist() if isinstance(values, np.ndarray) else values):
            bad = not math.isfinite(x) if cause == NON_FINITE else math.isfinite(x) and abs(x) > bound
            if not bad:
                continue
            if field not in used:
                used.append(field)
            if len(parts) >= QUOTE_ITEMS:
                more += 1
                continue
            who = _short(names[k]) if k < len(names) else f'#{k}'
            parts.append(f'{field}[{who}]={x:g}')
    text = ', '.join(parts) + (f' and {more} more' if more else '')
    if cause == OUT_OF_RANGE:
        text += ' (bounds: ' + ', '.join(f'|{f}| <= {BOUNDS.get(f, math.inf):g} {UNITS.get(f, "")}'.rstrip()
                                         for f in used) + ')'
    return text


def quote_names(names) -> str:
    """``names`` as a short list text: at most :data:`QUOTE_ITEMS` names of at most
    :data:`QUOTE_CHARS` characters each, then how many there are in all."""
    names = list(names)
    shown = ', '.join(repr(_short(n)) for n in names[:QUOTE_ITEMS])
    if len(names) > QUOTE_ITEMS:
        return f'[{shown}, ... ({len(names)} names)]'
    return f'[{shown}]'


def clip(text: str, limit: int = LINE_CHARS) -> str:
    """``text`` cut to at most ``limit`` characters (saying how long it was)."""
    if len(text) <= limit:
        return text
    return text[:limit] + f'... ({len(text)} characters)'


def _short(name) -> str:
    name = str(name)
    return name if len(name) <= QUOTE_CHARS else name[:QUOTE_CHARS] + '...'
