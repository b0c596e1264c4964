"""How every command-line tool ends: one line and exit 2 on a ConvoyError, 130 on Ctrl-C."""

from lttconvoy_ros.cli.common import EXIT_ERROR, EXIT_INTERRUPTED, run_cli
from lttconvoy_ros.core.errors import ScenarioError


def test_errors_and_interrupts_end_without_a_traceback(capsys):
    def bad() -> int:
        raise ScenarioError('robots[0].position: expected 2 finite numbers')

    def interrupted() -> int:
        raise KeyboardInterrupt

    assert run_cli('tool', bad) == EXIT_ERROR == 2
    assert capsys.readouterr().err == 'tool: error: robots[0].position: expected 2 finite numbers\n'
    assert run_cli('tool', interrupted) == EXIT_INTERRUPTED == 130
    assert 'interrupted' in capsys.readouterr().err
    assert run_cli('tool', lambda: 0) == 0


def test_a_tool_started_with_sigint_ignored_still_stops_on_sigint():
    """Started in the background of a script (SIGINT ignored, inherited), a
    tool sent SIGINT ends with 130 and its one line, not silently later."""
    import signal
    import subprocess
    import sys
    code = ('import time\nfrom lttconvoy_ros.cli.common import run_cli\n'
            'def body():\n'
            "    print('ready', flush=True)  # inside the tool: its handler is set\n"
            '    time.sleep(60)\n'
            '    return 0\n'
            "raise SystemExit(run_cli('tool', body))\n")
    process = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert process.stdout.readline().strip() == 'ready'
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=30) == 130
    assert 'tool: interrupted' in process.stderr.read()


def test_a_reader_that_stops_reading_ends_the_tool_without_a_traceback():
    """``lttconvoy-sim --json | head -c 10``: the pipe closes under the
    tool's output; it ends with exit 1 and says nothing on stderr."""
    import subprocess
    import sys
    code = ('from lttconvoy_ros.cli.common import run_cli\n'
            'def body():\n'
            "    for _ in range(100000):\n"
            "        print('x' * 100)\n"
            '    return 0\n'
            "raise SystemExit(run_cli('tool', body))\n")
    process = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdout.read(10) == b'x' * 10
    process.stdout.close()   # the reader goes away with 10 MB still to come
    assert process.wait(timeout=60) == 1
    assert process.stderr.read() == b''
