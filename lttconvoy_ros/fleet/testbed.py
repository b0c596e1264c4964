"""A multi-host test bed inside one machine: a network namespace per host.

Each host is a network namespace of its own (held open by a sleeping
``unshare -n`` process) with one interface, ``eth0``, whose veth peer is
plugged into a bridge in the caller's namespace; hosts get 10.77.0.11,
10.77.0.12, ... The caller must already be network-isolated
(:func:`lttconvoy_ros.fleet.isolation.ensure_isolated`): the bridge then lives in a
namespace that has no route anywhere else, so no DDS traffic can leave.

DDS between the hosts: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no
multicast at all) and either ``ROS_STATIC_PEERS`` listing every host, or,
with ``discovery_server``, a Fast DDS discovery server on the first host and
``ROS_DISCOVERY_SERVER`` pointing at it: the two unicast set-ups a fleet on a
WiFi LAN would use. Processes are started in a host with
``nsenter -n`` (:meth:`TestBed.command`). Needs root (CAP_NET_ADMIN), as the
rest of the isolation does.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from typing import Sequence

from ..cli.discovery_server import server_command, server_environment
from ..core.errors import TestBedError

SUBNET = '10.77.0.'
DISCOVERY_PORT = 11811
BRIDGE = 'ltt0'



def _run(*command: str) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise TestBedError(f'test bed: `{" ".join(command)}` failed: {done.stderr.strip()}')


class TestBed:
    """Hosts joined by a bridge; ``close()`` (or the context manager) removes them."""

    def __init__(self, hosts: Sequence[str], discovery_server: bool = False) -> None:
        """``discovery_server``: run a Fast DDS discovery server on ``hosts[0]``."""
        for tool in ('ip', 'unshare', 'nsenter'):
            if shutil.which(tool) is None:
                raise TestBedError(f'test bed: `{tool}` is needed (iproute2 / util-linux)')
        self.hosts = list(dict.fromkeys(hosts))
        self.addresses: dict[str, str] = {}
        self._holders: dict[str, subprocess.Popen[bytes]] = {}
        self._server: subprocess.Popen[bytes] | None = None
        try:
            _run('ip', 'link', 'add', BRIDGE, 'type', 'bridge')
            _run('ip', 'link', 'set', BRIDGE, 'up')
            for k, host in enumerate(self.hosts):
                holder = subprocess.Popen(['unshare', '-n', 'sleep', 'infinity'])
                self._holders[host] = holder
                address = f'{SUBNET}{11 + k}'
                veth = f'lttv{k}'
                self._wait_for_namespace(holder)
                _run('ip', 'link', 'add', veth, 'type', 'veth', 'peer', 'name', 'eth0', 'netns', str(holder.pid))
                _run('ip', 'link', 'set', veth, 'master', BRIDGE, 'up')
                inside = ('nsenter', '-t', str(holder.pid), '-n')
                _run(*inside, 'ip', 'link', 'set', 'lo', 'up')
                _run(*inside, 'ip', 'addr', 'add', f'{address}/24', 'dev', 'eth0')
                _run(*inside, 'ip', 'link', 'set', 'eth0', 'up')
                self.addresses[host] = address
            if discovery_server:
                try:
                    server = server_command(self.addresses[self.hosts[0]], DISCOVERY_PORT)
                except FileNotFoundError as exc:
                    raise TestBedError(f'test bed: no Fast DDS discovery server: {exc}') from exc
                self._server = subprocess.Popen(self.command(self.hosts[0], server), env=server_environment(),
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _wait_for_namespace(holder: subprocess.Popen[bytes]) -> None:
        """Until the holder runs in its own namespace (after unshare's exec)."""
        deadline = time.monotonic() + 5.0
        mine = os.readlink('/proc/self/ns/net')
        while time.monotonic() < deadline:
            try:
                if os.readlink(f'/proc/{holder.pid}/ns/net') != mine:
                    return
            except OSError:
                pass
            time.sleep(0.01)
        raise TestBedError('test bed: a host namespace did not come up')

    def command(self, host: str, command: Sequence[str]) -> list[str]:
        """``command`` run inside ``host``'s network namespace."""
        return ['nsenter', '-t', str(self._holders[host].pid), '-n', '--', *command]

    def environment(self) -> dict[str, str]:
        """DDS settings for every process of the bed: unicast to the hosts only
        (through the discovery server, if there is one)."""
        if self._server is not None:
            return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '',
                    'ROS_DISCOVERY_SERVER': f'{self.addresses[self.hosts[0]]}:{DISCOVERY_PORT}'}
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'ROS_STATIC_PEERS': ';'.join(self.addresses.values())}

    def close(self) -> None:
        if self._server is not None and self._server.poll() is None:
            self._server.kill()
            self._server.wait()
        for holder in self._holders.values():
            if holder.poll() is None:
                holder.kill()
                holder.wait()
        self._holders.clear()
        subprocess.run(['ip', 'link', 'del', BRIDGE], capture_output=True)

    def __enter__(self) -> 'TestBed':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
