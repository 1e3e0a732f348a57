"""The names of this package's ``diagnostic_msgs/DiagnosticStatus`` entries: ``'<node>: <part>'``
with ``<node>`` the node's fully qualified name (``/left_arm/simulated_plant: simulated plant``,
``/torque_controller: control loop``), so that two arms in two namespaces never share a name
(diagnostic_aggregator keys on it). Pure: no rclpy."""
from __future__ import annotations


def status_node(name: str) -> str:
    """The fully qualified node name a status name starts with (``'/ns/node'``)."""
    return name.split(':', 1)[0].strip()


def is_status_of(name: str, node: str, part: str | None = None) -> bool:
    """Whether the status ``name`` is of ``node``: a fully qualified name (``'/ns/node'``, that
    node only) or a bare node name (``'node'``, in any namespace); with ``part``, also of that
    part (``'control loop'``, ``'inputs'``, ``'simulated plant'``)."""
    who, _, rest = name.partition(':')
    who = who.strip()
    if part is not None and rest.strip() != part:
        return False
    return who == node if node.startswith('/') else who.rsplit('/', 1)[-1] == node
