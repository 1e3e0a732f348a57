"""Status names '<fully qualified node>: <part>' matched by node, in or out of a namespace."""
from robot_dynamics.status_names import is_status_of, status_node


def test_a_bare_node_name_matches_in_any_namespace_a_qualified_one_only_itself():
    name = '/left_arm/simulated_plant: simulated plant'
    assert status_node(name) == '/left_arm/simulated_plant'
    assert is_status_of(name, 'simulated_plant')
    assert is_status_of(name, '/left_arm/simulated_plant')
    assert not is_status_of(name, '/simulated_plant')
    assert not is_status_of(name, '/right_arm/simulated_plant')
    assert not is_status_of(name, 'plant')                       # a suffix of the name is not the name
    assert not is_status_of('/my_simulated_plant: simulated plant', 'simulated_plant')


def test_the_part_after_the_colon():
    assert is_status_of('/torque_controller: control loop', 'torque_controller', 'control loop')
    assert not is_status_of('/torque_controller: inputs', 'torque_controller', 'control loop')
    assert is_status_of('/torque_controller: inputs', '/torque_controller', 'inputs')
