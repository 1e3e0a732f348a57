"""The one-command demo (``robot-dynamics demo``, ``make demo``): closed-loop torque control of a
simulated arm, once per control law, recorded and compared.

For each law (default: ``pd_gravity`` and ``computed_torque``, side by side unless
``--sequential``) the demo starts, as separate processes on loopback DDS with a private
``ROS_DOMAIN_ID`` per law, the ``simulated_plant`` in lock-step
mode, the ``setpoint_generator`` in relay mode (a tour of trapezoidal and quintic moves with one
fast swing; the plant's states reach the controller through it, each followed by the setpoint of
the next state, so every state is answered with the reference at its own stamp) and the
``torque_controller``; the recorder runs inside this process and is subscribed to every topic
before the plant publishes its first state. When ``duration`` seconds of simulated time have
passed since the trajectory started, everything stops and the bag is closed. Then the bags are
analysed and compared: ``<output>/report.md`` (headline table, saturation, notes, plots) and
``<output>/report/`` (the comparison and each run's own report); the headline table is printed.

Gains: both laws get the same closed-loop bandwidth ω (``--bandwidth``, rad/s), critically damped:
computed torque K_p = ω², K_d = 2ω (1/s², 1/s, multiplied by D(q) inside the law); PD + gravity
K_p = ω² D_ii(q₀), K_d = 2ω D_ii(q₀) (N m/rad, N m s/rad) with D(q₀) the mass matrix at the start.
So the comparison shows what the model terms (D q̈_d, C q̇, coupling) buy, not a gain difference.
These are the controller's own default gains (``bandwidth_gains``, with its cap for a 1 ms loop,
which 20 rad/s does not reach), passed explicitly so the report can print them.

``--lesson gravity`` runs the plain-PD lesson instead (:mod:`robot_dynamics.apps.lessons.gravity`).

The package, by concern: :mod:`~robot_dynamics.apps.demo.main` (options and orchestration: the
set-up, the loops run side by side or one after the other, the exit status),
:mod:`~robot_dynamics.apps.demo.loop` (one law's processes, recorder and phases),
:mod:`~robot_dynamics.apps.demo.monitor` (the node that watches the graph: simulated time and
the plan) and :mod:`~robot_dynamics.apps.demo.report` (the bags analysed, compared and written
up in ``report.md``).
"""
from robot_dynamics.apps.demo.main import main

__all__ = ['main']
