"""Recordings cut short (recorder killed, disk full) become valid rosbag2 MCAP."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from lttconvoy_ros.core.errors import RecordingError
from lttconvoy_ros.core.scenarios import load_builtin
from lttconvoy_ros.recording import bag
from lttconvoy_ros.recording.reader import read_recording
from lttconvoy_ros.recording.recover import recover
from lttconvoy_ros.recording.schema import SCENARIO_KEY


def cut_short(tmp_path: Path, messages: int = 3000) -> Path:
    """A recording whose writer never closed it: complete chunks, no summary,
    no metadata.yaml, as a SIGKILL leaves it."""
    writer = bag.BagWriter(tmp_path / 'live')
    writer.set_scenario(load_builtin('demo_2d'))
    for k in range(messages):
        stamp = 1_000_000_000 + k * 10_000_000
        writer.write('/robot1/odom', 'nav_msgs/msg/Odometry', stamp,
                     bag.odometry(stamp, 'map', 'robot1/base_link', [0.01 * k, 0.0], 0.0, [0.1, 0.0, 0.0], 0.0))
        if k == messages // 2:
            writer.flush()
    writer.flush()
    killed = tmp_path / 'killed'
    shutil.copytree(writer.path, killed, ignore=shutil.ignore_patterns('metadata.yaml'))
    return killed


def test_a_killed_recording_is_refused_by_rosbags_and_recovered_whole(tmp_path):
    killed = cut_short(tmp_path)
    with pytest.raises(FileNotFoundError, match='metadata'):
        Reader(killed).open()
    result = recover(killed, tmp_path / 'recovered')
    assert result.truncated and result.messages == 3000
    with Reader(tmp_path / 'recovered') as reader:
        assert reader.message_count == 3000
        assert [c.topic for c in reader.connections] == ['/robot1/odom']
    # The scenario, written at the start, survives the kill.
    assert 'demo_2d' in read_recording(tmp_path / 'recovered').custom_data[SCENARIO_KEY]


def test_recover_refuses_to_overwrite_its_source_or_an_existing_output(tmp_path):
    killed = cut_short(tmp_path, 10)
    with pytest.raises(RecordingError):
        recover(killed, killed)
    (tmp_path / 'exists').mkdir()
    with pytest.raises(RecordingError, match='overwrite'):
        recover(killed, tmp_path / 'exists')


def test_the_command_says_what_it_kept(tmp_path):
    killed = cut_short(tmp_path, 100)
    done = subprocess.run([sys.executable, '-m', 'lttconvoy_ros.cli.recover', str(killed), str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and '100 messages' in done.stdout and 'cut short' in done.stderr
    missing = subprocess.run([sys.executable, '-m', 'lttconvoy_ros.cli.recover', str(tmp_path / 'nope'),
                              str(tmp_path / 'out2')], capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and 'no such file' in missing.stderr and 'Traceback' not in missing.stderr


def test_a_file_cut_at_any_byte_is_read_and_recovered_without_an_error(tmp_path):
    """A disk fills, or power goes, at any byte: the reader and recover keep
    the complete chunks before the cut and never raise (whatever record the
    cut falls in: a chunk, a message index, a header's fixed fields)."""
    killed = cut_short(tmp_path, messages=600)
    (mcap,) = killed.glob('*.mcap')
    whole = mcap.read_bytes()
    # Every byte of the last 600 (the index records and the end of the last chunk), and 60 spread over the rest.
    cuts = sorted(set(range(max(0, len(whole) - 600), len(whole))) | set(range(0, len(whole), len(whole) // 60)))
    kept = []
    for k, cut in enumerate(cuts):
        source = tmp_path / f'cut{k}'
        source.mkdir()
        (source / mcap.name).write_bytes(whole[:cut])
        read = read_recording(source)
        result = recover(source, tmp_path / f'recovered{k}')
        assert result.messages == sum(len(t.messages) for t in read.topics.values()), cut
        kept.append(result.messages)
    assert kept == sorted(kept) and kept[-1] == 600   # more file, never fewer messages; the whole file, all
