"""The recorder: nothing received is lost on SIGTERM; refuses to overwrite."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import dds_test

pytestmark = dds_test
rclpy = pytest.importorskip('rclpy', reason='rclpy is installed by scripts/setup')

from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from ros_harness import wait_for  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

from lttconvoy_ros.recording.recover import recover  # noqa: E402


def test_recorder_loses_nothing_received_on_sigterm(ros, tmp_path):
    out = tmp_path / 'bag'
    log = tmp_path / 'log.txt'
    # A topic the convoy nodes publish reliably (odometry is recorded best effort).
    # The publisher's history holds the whole burst: with a shorter one, a
    # recorder slowed by a busy machine had samples overwritten before they
    # reached it (176 of 200 arrived once), which no recorder can record.
    publisher = ros.probe.create_publisher(Vector3Stamped, '/a/convoy/desired_velocity', 200)
    with open(log, 'wb') as handle:
        process = subprocess.Popen([str(Path(sys.executable).parent / 'recorder'), '--ros-args',
                                    '-p', f'output:={out}', '-p', 'fleet:=[a]'], stdout=handle,
                                   stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED='1'))
        wait_for(lambda: 'subscribed to /a/convoy/desired_velocity (reliable)' in log.read_text(), timeout_s=30,
                 what='the recorder to subscribe')
        wait_for(lambda: publisher.get_subscription_count() > 0, timeout_s=30, what='the subscription to match')
        for k in range(200):
            message = Vector3Stamped()
            message.header.stamp = ros.probe.get_clock().now().to_msg()
            message.vector.x = 0.001 * k
            publisher.publish(message)
            time.sleep(0.002)  # pace the burst like a 500 Hz source
        process.send_signal(signal.SIGTERM)  # straight after the last publish
        assert process.wait(timeout=15) == 0, log.read_text()
    with Reader(out) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get('/a/convoy/desired_velocity') == 200, (counts, log.read_text())

def test_recorder_refuses_to_overwrite(tmp_path):
    out = tmp_path / 'existing'
    out.mkdir()
    done = subprocess.run([str(Path(sys.executable).parent / 'recorder'), '--ros-args', '-p', f'output:={out}'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and 'overwrite:=true' in done.stderr and 'Traceback' not in done.stderr


def test_recorder_without_output_records_each_start_to_a_new_time_stamped_directory(tmp_path):
    """What a relaunch does: the same record_dir and label twice, each start
    its own <label>_<YYYY_MM_DD-HH_MM_SS> recording, both finalized."""
    recorder = str(Path(sys.executable).parent / 'recorder')
    for attempt in range(2):
        log = tmp_path / f'log{attempt}.txt'
        with open(log, 'wb') as handle:
            process = subprocess.Popen([recorder, '--ros-args', '-p', f'record_dir:={tmp_path / "runs"}',
                                        '-p', 'label:=hunter1', '-p', 'fleet:=[hunter1]'], stdout=handle,
                                       stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED='1'))
            wait_for(lambda log=log: 'recording' in log.read_text(), timeout_s=30, what='the recorder to start')
            process.send_signal(signal.SIGINT)
            assert process.wait(timeout=15) == 0, log.read_text()
    made = sorted(p.name for p in (tmp_path / 'runs').iterdir())
    assert len(made) == 2, made
    assert all(re.fullmatch(r'hunter1_\d{4}_\d\d_\d\d-\d\d_\d\d_\d\d(_\d+)?', name) for name in made), made
    assert all((tmp_path / 'runs' / name / 'metadata.yaml').exists() for name in made)
    bad = subprocess.run([recorder, '--ros-args', '-p', 'label:=a/b'], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "a label has no '/'" in bad.stderr and 'Traceback' not in bad.stderr


def test_recorder_on_a_full_disk_fails_in_one_line_and_leaves_a_recoverable_file(ros, tmp_path):
    """The recording directory on a 256 kB tmpfs (a mount namespace of its
    own): the recorder fills it, says so in one line, exits 1, and what it
    wrote becomes a valid recording with lttconvoy-recover."""
    probe = subprocess.run(['unshare', '-m', 'sh', '-c', f'mount -t tmpfs -o size=16k tmpfs {tmp_path}'],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f'cannot mount a small tmpfs here: {probe.stderr.strip()}')
    disk, copy, log = tmp_path / 'disk', tmp_path / 'copy', tmp_path / 'log.txt'
    disk.mkdir()
    recorder = Path(sys.executable).parent / 'recorder'
    script = (f'mount -t tmpfs -o size=256k tmpfs {disk} && {recorder} --ros-args -p output:={disk}/bag '
              f'-p fleet:=[a] -p flush_period_s:=0.2; code=$?; cp -r {disk}/bag {copy}; exit $code')
    publisher = ros.probe.create_publisher(Vector3Stamped, '/a/convoy/desired_velocity', 100)
    with open(log, 'wb') as handle:
        process = subprocess.Popen(['unshare', '-m', 'sh', '-c', script], stdout=handle, stderr=subprocess.STDOUT,
                                   env=dict(os.environ, PYTHONUNBUFFERED='1'))
        wait_for(lambda: publisher.get_subscription_count() > 0, timeout_s=30, what='the recorder subscribing')
        message = Vector3Stamped()
        deadline = time.monotonic() + 60
        while process.poll() is None and time.monotonic() < deadline:
            for _ in range(200):
                message.header.stamp = ros.probe.get_clock().now().to_msg()
                publisher.publish(message)
            time.sleep(0.05)
        assert process.wait(timeout=30) == 1, log.read_text()
    text = log.read_text()
    errors = [line for line in text.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1 and 'No space left on device' in errors[0] and 'lttconvoy-recover' in errors[0], text
    assert 'Traceback' not in text
    result = recover(copy, tmp_path / 'recovered')
    with Reader(tmp_path / 'recovered') as reader:
        assert reader.message_count == result.messages > 100
