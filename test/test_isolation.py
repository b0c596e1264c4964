"""scripts/isolated, the gate every DDS-starting command goes through: only
loopback and LOCALHOST discovery, for root and for any other user."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = 'tail -n +3 /proc/self/net/dev | cut -d: -f1 | tr -d " "; echo "range=$ROS_AUTOMATIC_DISCOVERY_RANGE"'


def run_isolated(as_other_user: bool) -> subprocess.CompletedProcess[str]:
    command = [str(ROOT / 'scripts' / 'isolated'), 'sh', '-c', PROBE]
    if as_other_user and os.geteuid() == 0:
        # nobody: no capabilities, as a robot owner's login would be.
        command = ['setpriv', '--reuid=65534', '--regid=65534', '--clear-groups', *command]
    return subprocess.run(command, capture_output=True, text=True, timeout=30)


def test_isolated_leaves_only_loopback_and_localhost_discovery():
    for as_other_user in (False, True):
        done = run_isolated(as_other_user)
        assert done.returncode == 0, (as_other_user, done.stderr)
        lines = done.stdout.split()
        assert lines == ['lo', 'range=LOCALHOST'], (as_other_user, done.stdout)
