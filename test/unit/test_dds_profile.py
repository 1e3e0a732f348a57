"""`robot-dynamics dds-profile`: the Fast DDS profile it writes parses, whitelists only the given
address for UDPv4, lists the peers (and the host itself) as initial peers, answers discovery at
the address, keeps shared memory unless told not to, and for 127.0.0.1 says what the shipped
loopback profile says. (That Fast DDS runs with it: test/integration/test_two_hosts.py.)"""
import xml.etree.ElementTree as ET

import pytest

from robot_dynamics.cli.main import main as rd_main
from robot_dynamics.dds_profile import DDSProfileError, fastdds_profile_xml, host_environment, main
from robot_dynamics.paths import dds_profile

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def meaning(xml_text):
    """What a profile tells Fast DDS, independent of ids, names and layout."""
    root = ET.fromstring(xml_text)
    descriptors = {d.findtext('f:transport_id', namespaces=NS): d for d in root.iterfind(
        'f:transport_descriptors/f:transport_descriptor', NS)}
    participants = root.findall('f:participant', NS)
    assert len(participants) == 1
    part = participants[0]
    rtps = part.find('f:rtps', NS)
    used = [descriptors[t.text] for t in rtps.iterfind('f:userTransports/f:transport_id', NS)]

    def addresses(path):
        return [a.text for a in rtps.iterfind(f'{path}/f:locator/f:udpv4/f:address', NS)]
    return {
        'default': part.get('is_default_profile'),
        'builtin_transports': rtps.findtext('f:useBuiltinTransports', namespaces=NS),
        'transports': sorted((d.findtext('f:type', namespaces=NS),
                              tuple(a.text for a in d.iterfind('f:interfaceWhiteList/f:address', NS)))
                             for d in used),
        'initial_peers': addresses('f:builtin/f:initialPeersList'),
        'metatraffic_unicast': addresses('f:builtin/f:metatrafficUnicastLocatorList'),
        'default_unicast': addresses('f:defaultUnicastLocatorList'),
    }


def test_profile_confines_dds_to_the_address_and_lists_the_peers():
    m = meaning(fastdds_profile_xml('10.0.0.1', ['10.0.0.2', '10.0.0.3', '10.0.0.2', '10.0.0.1']))
    assert m == {'default': 'true', 'builtin_transports': 'false',
                 'transports': [('SHM', ()), ('UDPv4', ('10.0.0.1',))],
                 'initial_peers': ['10.0.0.1', '10.0.0.2', '10.0.0.3'],     # itself first, no duplicates
                 'metatraffic_unicast': ['10.0.0.1'], 'default_unicast': []}
    udp_only = meaning(fastdds_profile_xml('10.0.0.1', ['10.0.0.2'], shared_memory=False))
    assert udp_only['transports'] == [('UDPv4', ('10.0.0.1',))]


def test_loopback_profile_says_what_the_shipped_one_says():
    shipped = meaning(dds_profile().read_text())
    assert shipped['transports'] == [('SHM', ()), ('UDPv4', ('127.0.0.1',))]     # what is compared
    assert meaning(fastdds_profile_xml('127.0.0.1')) == shipped


@pytest.mark.parametrize('address, why', [('eth0', 'not an IPv4 address'), ('10.0.0.300', 'not an IPv4'),
                                          ('fe80::1', 'not an IPv4'), ('239.255.0.1', 'multicast'),
                                          ('0.0.0.0', 'wildcard'), ('255.255.255.255', 'broadcast')])
def test_addresses_that_cannot_confine_dds_are_refused(address, why):
    with pytest.raises(DDSProfileError, match=why):
        fastdds_profile_xml(address)
    with pytest.raises(DDSProfileError, match=f'--peer {address}'):
        fastdds_profile_xml('10.0.0.1', [address])


def test_command_line(tmp_path, capsys):
    out = tmp_path / 'dds.xml'
    argv = ['dds-profile', '--address', '192.168.1.10', '--peer', '192.168.1.20', '-o', str(out)]
    assert rd_main(argv) == 0
    assert meaning(out.read_text())['initial_peers'] == ['192.168.1.10', '192.168.1.20']
    assert f'FASTDDS_DEFAULT_PROFILES_FILE={out}' in capsys.readouterr().err
    assert main(['--address', '10.1.2.3']) == 0                       # to standard output
    assert meaning(capsys.readouterr().out)['metatraffic_unicast'] == ['10.1.2.3']
    assert main(['--address', '224.0.0.1']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'multicast' in err
    with pytest.raises(SystemExit) as info:
        main(['--help'])
    assert info.value.code == 0
    assert 'robot-dynamics dds-profile --address 192.168.1.10 --peer 192.168.1.20' in capsys.readouterr().out


def test_host_environment():
    env = host_environment('/x/dds.xml', base={'ROS_STATIC_PEERS': '1.2.3.4', 'HOME': '/h'}, domain_id=7)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_DOMAIN_ID'] == '7'
    assert env['FASTDDS_DEFAULT_PROFILES_FILE'] == env['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/x/dds.xml'
    assert 'ROS_STATIC_PEERS' not in env and env['HOME'] == '/h'
