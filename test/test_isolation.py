"""scripts/isolated, the gate every DDS-starting command goes through: only
loopback and LOCALHOST discovery, for root and for any other user."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = 'tail -n +3 /proc/self/net/dev | cut -d: -f1 | tr -d " "; echo "range=$ROS_AUTOMATIC_DISCOVERY_RANGE"'


def run_isolated(as_other_user: bool) -> subprocess.CompletedProcess[str]:
    script = ROOT / 'scripts' / 'isolated'
    if as_other_user and os.geteuid() == 0:
        # nobody: no capabilities, as a robot owner's login would be. The
        # checkout may sit in a folder only root can enter (mktemp -d): the
        # script runs from a copy that nobody can read.
        folder = Path(tempfile.mkdtemp(prefix='lttconvoy_isolated_'))
        folder.chmod(0o755)
        copy = folder / 'isolated'
        shutil.copy(script, copy)
        copy.chmod(0o755)
        try:
            return subprocess.run(['setpriv', '--reuid=65534', '--regid=65534', '--clear-groups', str(copy),
                                   'sh', '-c', PROBE], capture_output=True, text=True, timeout=30)
        finally:
            shutil.rmtree(folder)
    return subprocess.run([str(script), 'sh', '-c', PROBE], capture_output=True, text=True, timeout=30)


def test_isolated_leaves_only_loopback_and_localhost_discovery():
    for as_other_user in (False, True):
        done = run_isolated(as_other_user)
        assert done.returncode == 0, (as_other_user, done.stderr)
        lines = done.stdout.split()
        assert lines == ['lo', 'range=LOCALHOST'], (as_other_user, done.stdout)
