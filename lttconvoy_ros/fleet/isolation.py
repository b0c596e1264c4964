"""Keep simulated-fleet DDS traffic on this machine.

Fast DDS multicasts discovery on every interface by default. Every command of
this package that starts a simulated fleet (the fleet runner, the demo, the
tests) runs in a network namespace with only loopback and with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``. :func:`ensure_isolated` re-executes
the current command that way if it is not already. (A convoy node on a real
robot must of course use the network: the nodes themselves do not isolate.)
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from ..core.errors import FleetError


def only_loopback() -> bool:
    """True if this process's network namespace has no interface but ``lo``.

    Reads /proc/self/net/dev, which follows the calling process's namespace
    (/sys/class/net follows the namespace that mounted sysfs).
    """
    try:
        lines = Path('/proc/self/net/dev').read_text().splitlines()[2:]
    except OSError:
        return False
    interfaces = {line.split(':', 1)[0].strip() for line in lines if ':' in line}
    return interfaces <= {'lo'}


def is_isolated() -> bool:
    return only_loopback() and os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def ensure_isolated(argv: list[str] | None = None) -> None:
    """Re-exec ``argv`` (default: this process) in a loopback-only namespace;
    FleetError if that cannot be done."""
    if is_isolated():
        return
    if os.environ.get('LTTCONVOY_ISOLATED') == '1':
        raise FleetError('network isolation failed (interfaces other than lo are visible '
                         'after unshare -n); refusing to start DDS')
    unshare = shutil.which('unshare')
    if unshare is None:
        raise FleetError('refusing to start DDS: `unshare` (util-linux) is needed to keep '
                         'simulated-fleet traffic on loopback')
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 90 + 10))
    env['LTTCONVOY_ISOLATED'] = '1'
    command = argv or [sys.executable, *sys.orig_argv[1:]]
    # A user other than root needs a user namespace of its own to make a network namespace.
    flags = '-n' if os.geteuid() == 0 else '-rn'
    os.execvpe(unshare, [unshare, flags, 'sh', '-c', 'ip link set lo up && exec "$@"', 'isolated',
                         *command], env)
