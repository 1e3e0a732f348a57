"""``robot-dynamics dds-profile``: a Fast DDS XML profile that keeps DDS on one interface address.

The multi-host counterpart of the loopback profile the package ships
(``config/dds/fastdds_localhost.xml``, used by :mod:`robot_dynamics.ros_env`): the same layout
(builtin transports off; shared memory for the processes on this host; UDPv4 whitelisted to one
address; discovery by unicast initial peers, answered at that address), with the interface
address of this host instead of 127.0.0.1 and the addresses of the other hosts as initial peers.
Nothing is sent through another interface of the host. No rclpy here.

Use it on each host with its own address (doc/distributed.md)::

    robot-dynamics dds-profile --address 10.0.0.1 --peer 10.0.0.2 -o dds_a.xml
    export FASTDDS_DEFAULT_PROFILES_FILE=$PWD/dds_a.xml FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/dds_a.xml
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET ROS_DOMAIN_ID=7
"""
from __future__ import annotations

import argparse
import ipaddress
import os
import sys
from xml.sax.saxutils import escape

from robot_dynamics.exceptions import RobotDynamicsError

PROFILE_NAME = 'robot_dynamics_host'
NAMESPACE = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'


class DDSProfileError(RobotDynamicsError, ValueError):
    """An address that a profile cannot confine DDS to (not IPv4, multicast, unspecified...)."""


def check_address(text, what='--address') -> str:
    """``text`` as a dotted IPv4 unicast address, or :class:`DDSProfileError` saying why not."""
    try:
        ip = ipaddress.IPv4Address(str(text).strip())
    except ipaddress.AddressValueError:
        raise DDSProfileError(f'{what} {text}: not an IPv4 address (e.g. 192.168.1.10); Fast DDS '
                              f'whitelists interfaces by IPv4 address') from None
    if ip.is_multicast or ip.is_unspecified or ip == ipaddress.IPv4Address('255.255.255.255'):
        raise DDSProfileError(f'{what} {ip}: a {"multicast" if ip.is_multicast else "wildcard/broadcast"} '
                              f'address; give the unicast address of an interface')
    return str(ip)


def fastdds_profile_xml(address, peers=(), *, shared_memory=True, profile_name=PROFILE_NAME) -> str:
    """The XML text of a Fast DDS profile confined to the interface ``address``.

    Args:
        address: this host's IPv4 address on the network the hosts share (the UDPv4 whitelist,
            where discovery is answered, and a peer itself, for the other processes of this host).
        peers: the other hosts' addresses (initial peers for discovery; unicast, no multicast needed).
        shared_memory: keep the SHM transport for processes on this host (default, as the
            loopback profile does).
        profile_name: the participant profile's name (it is the default profile either way).
    """
    own = check_address(address)
    others = []
    for p in peers:
        p = check_address(p, '--peer')
        if p != own and p not in others:
            others.append(p)
    locator = '          <locator><udpv4><address>{}</address></udpv4></locator>'.format
    transports = []
    descriptors = []
    if shared_memory:
        descriptors.append('    <transport_descriptor>\n'
                           '      <transport_id>robot_dynamics_shm</transport_id>\n'
                           '      <type>SHM</type>\n'
                           '    </transport_descriptor>')
        transports.append('robot_dynamics_shm')
    descriptors.append('    <transport_descriptor>\n'
                       '      <transport_id>robot_dynamics_udp</transport_id>\n'
                       '      <type>UDPv4</type>\n'
                       '      <interfaceWhiteList>\n'
                       f'        <address>{own}</address>\n'
                       '      </interfaceWhiteList>\n'
                       '    </transport_descriptor>')
    transports.append('robot_dynamics_udp')
    peer_note = ', '.join(others) if others else 'none (this host only)'
    lines = [
        '<?xml version="1.0" encoding="UTF-8" ?>',
        '<!--',
        f'  Fast DDS profile written by `robot-dynamics dds-profile`: DDS confined to {own}',
        f'  ({"shared memory for this host, " if shared_memory else ""}UDPv4 on {own} only, builtin '
        'transports off),',
        f'  discovery through unicast initial peers: {own} and {peer_note}.',
        '  Use with FASTDDS_DEFAULT_PROFILES_FILE / FASTRTPS_DEFAULT_PROFILES_FILE pointing here and',
        '  ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (see doc/distributed.md).',
        '-->',
        f'<profiles xmlns="{NAMESPACE}">',
        '  <transport_descriptors>',
        *descriptors,
        '  </transport_descriptors>',
        f'  <participant profile_name="{escape(profile_name)}" is_default_profile="true">',
        '    <rtps>',
        '      <useBuiltinTransports>false</useBuiltinTransports>',
        '      <userTransports>',
        *[f'        <transport_id>{t}</transport_id>' for t in transports],
        '      </userTransports>',
        '      <builtin>',
        '        <initialPeersList>',
        *[locator(a) for a in [own, *others]],
        '        </initialPeersList>',
        '        <metatrafficUnicastLocatorList>',
        locator(own),
        '        </metatrafficUnicastLocatorList>',
        '      </builtin>',
        '    </rtps>',
        '  </participant>',
        '</profiles>',
        '']
    return '\n'.join(lines)


def host_environment(profile_path, base=None, domain_id=None) -> dict:
    """A copy of ``base`` (default ``os.environ``) that uses the profile at ``profile_path``,
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` and, if given, ``ROS_DOMAIN_ID``."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    env['FASTDDS_DEFAULT_PROFILES_FILE'] = env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile_path)
    env['RMW_IMPLEMENTATION'] = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env.pop('ROS_STATIC_PEERS', None)       # the profile's initial peers say who the peers are
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    return env


def build_parser():
    p = argparse.ArgumentParser(
        prog='robot-dynamics dds-profile', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Write a Fast DDS XML profile that confines DDS to one interface address (UDPv4 '
                    'whitelist, unicast initial peers for discovery, shared memory kept for the '
                    'processes of this host): the multi-host counterpart of the loopback profile '
                    'config/dds/fastdds_localhost.xml.',
        epilog='example, controller host 192.168.1.20 and plant host 192.168.1.10:\n'
               '  robot-dynamics dds-profile --address 192.168.1.10 --peer 192.168.1.20 -o dds.xml\n'
               '  export FASTDDS_DEFAULT_PROFILES_FILE=$PWD/dds.xml \\\n'
               '         FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/dds.xml\n'
               '  export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET ROS_DOMAIN_ID=7\n'
               '  simulated_plant --ros-args -p model:=ur5e\n'
               '(and the same on the other host with its own --address and this one as --peer).\n'
               'Every process of a host uses that host\'s profile. See doc/distributed.md.')
    p.add_argument('--address', required=True, metavar='ADDR',
                   help="this host's IPv4 address on the network shared with the other hosts")
    p.add_argument('--peer', action='append', default=[], metavar='ADDR',
                   help='IPv4 address of another host (repeat for each host)')
    p.add_argument('-o', '--output', metavar='FILE', help='write the profile here (default: standard output)')
    p.add_argument('--no-shared-memory', action='store_true',
                   help='UDP only, also between the processes of this host')
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        xml = fastdds_profile_xml(args.address, args.peer, shared_memory=not args.no_shared_memory)
    except DDSProfileError as exc:
        print(f'robot-dynamics dds-profile: error: {exc}', file=sys.stderr)
        return 2
    if not args.output:
        sys.stdout.write(xml)
        return 0
    try:
        with open(args.output, 'w', encoding='utf-8') as f:
            f.write(xml)
    except OSError as exc:
        print(f'robot-dynamics dds-profile: error: {args.output}: {exc.strerror}', file=sys.stderr)
        return 1
    path = os.path.abspath(args.output)
    print(f'wrote {args.output}; use it with: export FASTDDS_DEFAULT_PROFILES_FILE={path} '
          f'FASTRTPS_DEFAULT_PROFILES_FILE={path} ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
