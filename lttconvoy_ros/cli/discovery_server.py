"""``discovery_server``: the Fast DDS discovery server of a fleet, as one
process that stops cleanly on Ctrl-C.

    ros2 run lttconvoy_ros discovery_server -i 0 -l 192.168.1.10 -p 11811

Fast DDS ships the server as the binary ``fast-discovery-server`` and a
``fastdds discovery`` front end, a shell and a Python process in front of the
binary. A SIGINT sent to that front end (what ``launch`` sends on Ctrl-C)
never reaches the binary, so launch escalates to SIGTERM and logs the server
as died with -15. This executable finds the binary and replaces itself with
it (``exec``): the signal goes to the server, which shuts down and exits 0.
The arguments are the binary's own (``-h`` lists them); ROS arguments
(``--ros-args ...``) are dropped.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

BINARY = 'fast-discovery-server'
NOT_FOUND = (f'{BINARY} not found on PATH, next to fastdds or beside this Python; install Fast DDS '
             '(apt install ros-jazzy-fastrtps) and source /opt/ros/jazzy/setup.bash')


def find_server() -> Path | None:
    """The ``fast-discovery-server`` binary: on PATH (a sourced ROS install
    puts /opt/ros/<distro>/bin there), else next to the ``fastdds`` front end
    or this Python's executables (a venv of the Fast DDS wheels)."""
    found = shutil.which(BINARY)
    if found:
        return Path(found)
    places = [Path(sys.executable).parent]
    front_end = shutil.which('fastdds')
    if front_end:
        places.append(Path(front_end).resolve().parent)
    for place in places:
        if (place / BINARY).is_file() and os.access(place / BINARY, os.X_OK):
            return place / BINARY
    return None


def server_environment() -> dict[str, str]:
    """This environment, with the Fast DDS wheels' library folders on
    LD_LIBRARY_PATH when the binary comes from a venv of them (its RPATH
    does not reach them; a ROS install's setup.bash sets the path itself)."""
    prefix = Path(sys.executable).parent.parent
    folders = [prefix / 'lib', *sorted((prefix / 'lib').glob('python3*/site-packages/ros_fastrtps.libs'))]
    previous = os.environ.get('LD_LIBRARY_PATH', '')
    wanted = [str(folder) for folder in folders if folder.is_dir() and str(folder) not in previous.split(':')]
    return dict(os.environ, LD_LIBRARY_PATH=':'.join(p for p in (*wanted, previous) if p))


def server_command(address: str, port: int, server_id: int = 0) -> list[str]:
    """The command of a server ``server_id`` listening on ``address``:``port``
    (run it with :func:`server_environment`); FileNotFoundError if there is no binary."""
    server = find_server()
    if server is None:
        raise FileNotFoundError(NOT_FOUND)
    return [str(server), '-i', str(server_id), '-l', address, '-p', str(port)]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if '--ros-args' in args:  # started as a ROS node (launch_ros' Node adds them): not the binary's
        args = args[:args.index('--ros-args')]
    server = find_server()
    if server is None:
        print(f'discovery_server: cannot start: {NOT_FOUND}', file=sys.stderr)
        return 2
    sys.stdout.flush()
    os.execve(server, [BINARY, *args], server_environment())
    return 0  # not reached: exec replaces this process


if __name__ == '__main__':
    sys.exit(main())
