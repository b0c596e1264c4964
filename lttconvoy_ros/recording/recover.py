"""Turn a recording that was cut short into a valid rosbag2 MCAP directory.

A recorder killed with SIGKILL, or stopped by a full disk, leaves an MCAP
file without its summary and footer (and no metadata.yaml): ``rosbags`` and
``ros2 bag`` refuse it. Its complete chunks are still there: they are read as
a stream and written again, message for message (the CDR bytes unchanged),
into a new recording that both read. Like ``mcap recover``, for rosbag2.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import NonSeekingReader

from ..core.errors import RecordingError
from .bag import BagWriter
from .reader import TRUNCATION_ERRORS, mcap_files
from .schema import SCENARIO_FILE, SCENARIO_KEY, TYPESTORE


@dataclass
class Recovered:
    """What a recovery kept, and what it had to leave out."""

    path: Path
    messages: int = 0
    truncated: bool = False
    notes: list[str] = field(default_factory=list)


def recover(source: str | Path, output: str | Path, overwrite: bool = False) -> Recovered:
    """Copy every complete message of ``source`` (a rosbag2 MCAP directory or
    an .mcap file) into a new rosbag2 MCAP directory ``output``."""
    source = Path(source)
    files, metadata = mcap_files(source)
    if Path(output).resolve() == source.resolve():
        raise RecordingError(f'{output}: write the recovered recording somewhere else than its source')
    result = Recovered(Path(output))
    with BagWriter(output, overwrite=overwrite) as writer:
        scenario = (metadata.get('custom_data') or {}).get(SCENARIO_KEY)
        stored = source / SCENARIO_FILE if source.is_dir() else None
        if scenario is None and stored is not None and stored.exists():
            scenario = stored.read_text()
        if scenario:
            writer.set_scenario(scenario)
        for file in files:
            _copy(file, writer, result)
        result.messages = writer.message_count
    return result


def _copy(file: Path, writer: BagWriter, result: Recovered) -> None:
    skipped: set[str] = set()
    try:
        with open(file, 'rb') as stream:
            for schema, channel, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                msgtype = schema.name if schema is not None else ''
                if msgtype not in TYPESTORE.types:
                    skipped.add(f'{channel.topic} ({msgtype or "no schema"})')
                    continue
                writer.write_cdr(channel.topic, msgtype, message.log_time, message.data)
    except TRUNCATION_ERRORS as exc:
        result.truncated = True
        result.notes.append(f'{file.name}: cut short ({type(exc).__name__}); kept every complete chunk before it')
    result.notes += [f'left out {topic}: a type rosbags does not know' for topic in sorted(skipped)]
