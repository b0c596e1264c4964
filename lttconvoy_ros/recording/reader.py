"""Reading recordings: a rosbag2 MCAP directory or a bare ``.mcap`` file.

The MCAP is read as a stream (mcap's non-seeking reader), so a file that was
never finalized (a recorder killed with SIGKILL, a full disk) is read up to
its last complete chunk, and what was lost is said. Messages are decoded with
the rosbags Jazzy type store (no rclpy needed); only the types the analysis
uses are decoded, other topics are listed and skipped.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader

from ..core.errors import RecordingError
from . import schema
from .schema import SCENARIO_FILE, SCENARIO_KEY, TYPESTORE

# What the mcap reader raises on a file cut short, wherever the cut falls (a
# record's header, its body, an index record's fixed fields).
TRUNCATION_ERRORS = (McapError, EOFError, ValueError, OSError, struct.error)

DECODED_TYPES = {schema.ODOMETRY, schema.POSE_STAMPED, schema.VECTOR3_STAMPED, schema.TWIST,
                 schema.TWIST_STAMPED, schema.DIAGNOSTIC_ARRAY}


# The fleet's own types the analysis has no use for: skipped without a note.
KNOWN_UNUSED = {schema.MULTI_DOF_JOINT_STATE}


@dataclass
class TopicMessages:
    topic: str
    msgtype: str
    log_times_ns: list[int] = field(default_factory=list)
    messages: list[Any] = field(default_factory=list)
    topic_source: str = ''
    """The recording it came from, in a directory of recordings."""


@dataclass
class Recording:
    path: Path
    topics: dict[str, TopicMessages]
    custom_data: dict[str, str]
    notes: list[str]
    truncated: bool = False
    skipped_topics: dict[str, str] = field(default_factory=dict)

    def of_type(self, msgtype: str) -> list[TopicMessages]:
        return [t for t in self.topics.values() if t.msgtype == msgtype]


def mcap_files(path: Path) -> tuple[list[Path], dict[str, Any]]:
    """The .mcap files of a recording and its metadata (empty if none)."""
    if not path.exists():
        raise RecordingError(f'{path}: no such file or directory')
    if path.is_file():
        if path.suffix != '.mcap':
            raise RecordingError(f'{path}: not an .mcap file or a rosbag2 directory')
        return [path], {}
    metadata: dict[str, Any] = {}
    metadata_path = path / 'metadata.yaml'
    if metadata_path.exists():
        try:
            metadata = (yaml.safe_load(metadata_path.read_text()) or {}).get('rosbag2_bagfile_information', {})
        except yaml.YAMLError as exc:
            raise RecordingError(f'{metadata_path}: not valid YAML ({exc})') from None
        if metadata.get('storage_identifier') not in (None, 'mcap'):
            raise RecordingError(f'{path}: storage {metadata.get("storage_identifier")!r} is not supported; '
                                 'record with -s mcap or convert (ros2 bag convert)')
    listed = [path / name for name in metadata.get('relative_file_paths', [])]
    files = [p for p in listed if p.exists()] or sorted(path.glob('*.mcap'))
    if not files:
        raise RecordingError(f'{path}: no .mcap file in this directory (is it a rosbag2 MCAP recording?)')
    return files, metadata


def read_recording(path: str | Path, run: int | None = None) -> Recording:
    """Read every message of the types the analysis uses: of one recording,
    or of a directory of recordings made side by side (one per robot and
    one of the target: :func:`recording_parts`) as one. A directory that
    holds the recordings of several runs (:func:`recording_runs`) is read
    for one of them: ``run`` (1 for the first by time), default the latest."""
    path = Path(path)
    parts = recording_parts(path)
    if not parts:
        if run not in (None, 1):
            raise RecordingError(f'{path}: one recording, so one run; --run {run} does not exist')
        return _read_one(path)
    runs = recording_runs(parts)
    if not runs:
        raise RecordingError(f'{path}: none of its recordings ({", ".join(p.name for p in parts)}) holds a message')
    if run is not None and not 1 <= run <= len(runs):
        raise RecordingError(f'{path}: holds {len(runs)} run(s) (recordings whose times overlap); '
                             f'--run must be 1..{len(runs)}, got {run}')
    chosen = runs[(run or len(runs)) - 1]
    merged = Recording(path, {}, {}, [])
    if len(runs) > 1:
        merged.notes.append(f'{len(runs)} runs in this directory (recordings whose times overlap); read run '
                            f'{runs.index(chosen) + 1}: {", ".join(p.name for p in chosen)} (choose with --run N)')
    for part in chosen:
        recording = _read_one(part)
        for topic, entry in recording.topics.items():
            if topic in merged.topics:
                merged.notes.append(f'{topic}: in more than one of the recordings; kept the one in '
                                    f'{merged.topics[topic].topic_source}')
                continue
            entry.topic_source = part.name
            merged.topics[topic] = entry
        merged.custom_data = {**recording.custom_data, **merged.custom_data}
        merged.notes += [f'{part.name}: {note}' for note in recording.notes]
        merged.truncated |= recording.truncated
        merged.skipped_topics.update(recording.skipped_topics)
    return merged


def recording_span_ns(path: Path) -> tuple[int, int] | None:
    """(first, last) log time of a recording, ns since the epoch: from its
    metadata.yaml, else from its messages (a recording never finalized);
    None when it holds none."""
    files, metadata = mcap_files(path)
    start = (metadata.get('starting_time') or {}).get('nanoseconds_since_epoch')
    duration = (metadata.get('duration') or {}).get('nanoseconds')
    if metadata.get('message_count') and start is not None and duration is not None:
        return int(start), int(start) + int(duration)
    first, last = None, None
    for file in files:
        try:
            with open(file, 'rb') as stream:
                for _, _, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                    first = message.log_time if first is None else min(first, message.log_time)
                    last = message.log_time if last is None else max(last, message.log_time)
        except TRUNCATION_ERRORS:
            pass  # what was read before the cut counts
    return None if first is None or last is None else (first, last)


def recording_runs(parts: list[Path]) -> list[list[Path]]:
    """The recordings of a directory grouped by run, earliest first: a run is
    a set of recordings whose time spans overlap, one after another
    (recorders started for one run record side by side; a relaunch starts
    after the last run's recorders stopped). Empty recordings are left out."""
    spans = sorted((span, part) for part in parts if (span := recording_span_ns(part)) is not None)
    runs: list[list[Path]] = []
    end = None
    for (first, last), part in spans:
        if end is None or first > end:
            runs.append([])
            end = last
        runs[-1].append(part)
        end = max(end, last)
    return runs


def recording_parts(path: Path) -> list[Path]:
    """The recordings inside ``path`` when it is a directory of recordings
    (no .mcap or metadata.yaml of its own, sub-directories with them), else []."""
    if not path.is_dir() or (path / 'metadata.yaml').exists() or any(path.glob('*.mcap')):
        return []
    return sorted(p for p in path.iterdir() if p.is_dir() and ((p / 'metadata.yaml').exists() or any(p.glob('*.mcap'))))


def _read_one(path: Path) -> Recording:
    files, metadata = mcap_files(path)
    notes: list[str] = []
    if path.is_dir() and not (path / 'metadata.yaml').exists():
        notes.append('no metadata.yaml: the recording was not finalized (recorder killed?)')
    result = Recording(path, {}, dict(metadata.get('custom_data') or {}), notes)
    stored = path / SCENARIO_FILE if path.is_dir() else None
    if SCENARIO_KEY not in result.custom_data and stored is not None and stored.exists():
        result.custom_data[SCENARIO_KEY] = stored.read_text()  # written at the start: survives a kill
    for file in files:
        count = 0
        last_ns = None
        try:
            with open(file, 'rb') as stream:
                for message_schema, channel, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                    msgtype = message_schema.name if message_schema is not None else ''
                    if msgtype not in DECODED_TYPES:
                        result.skipped_topics[channel.topic] = msgtype or 'no schema'
                        continue
                    entry = result.topics.setdefault(channel.topic, TopicMessages(channel.topic, msgtype))
                    if entry.msgtype != msgtype:
                        notes.append(f'{channel.topic}: carries both {entry.msgtype} and {msgtype}; kept the first')
                        continue
                    try:
                        decoded = TYPESTORE.deserialize_cdr(message.data, msgtype)
                    except Exception as exc:  # a corrupt payload must not end the analysis
                        notes.append(f'{channel.topic}: a message failed to decode ({type(exc).__name__})')
                        continue
                    entry.log_times_ns.append(message.log_time)
                    entry.messages.append(decoded)
                    count += 1
                    last_ns = message.log_time
        except TRUNCATION_ERRORS as exc:
            result.truncated = True
            where = 'at the start' if last_ns is None else f'after {count} messages'
            notes.append(f'{file.name}: truncated or damaged {where} ({type(exc).__name__}); '
                         'messages after the last complete chunk are lost')
    notes += [f'ignored {topic} ({msgtype}): not a type the analysis uses'
              for topic, msgtype in sorted(result.skipped_topics.items()) if msgtype not in KNOWN_UNUSED]
    return result
