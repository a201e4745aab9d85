"""MCAP recordings in rosbag2's layout: a chunked, compressed writer and a typed reader.

Files use profile `ros2`, schema encoding `ros2msg` (the full concatenated definition exactly as
rosbag2 writes it), message encoding `cdr` (rclpy.serialization) and the channel metadata
`offered_qos_profiles` / `topic_type_hash`, so rosbags and mcap-ros2-support read them. Chunks
are closed every `chunk_size` bytes and flushed: a SIGKILL loses at most the open chunk.
"""
from __future__ import annotations

import importlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

from .bag_reader import (EXIT_PARTIAL, BagError, BagHealth, BagPartialError, BagReader, Damage,
                         scan)
from .errors import InputError, OperationError
from .share import share_file

_SEPARATOR = '=' * 80
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))

# rosbag2's default offered QoS for a reliable, volatile, keep-last publisher (integers, the form
# every rosbag2 release and rosbags parse).
DEFAULT_QOS_YAML = (
    '- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n'
    '  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n'
    '  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n'
    '  liveliness: 1\n'
    '  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n'
    '  avoid_ros_namespace_conventions: false\n')


class BagWriteError(OperationError):
    """A recording that cannot be written (disk, closed writer, unknown topic)."""


@dataclass(frozen=True)
class TopicInfo:
    """One channel of a recording."""
    name: str
    type_name: str
    message_count: int
    offered_qos_profiles: str = ''
    type_hash: str = ''


# ---------------------------------------------------------------- message definitions

def _msg_file(package: str, name: str) -> Path:
    """share/<package>/msg/<name> from the ament index or the venv (clover_msgs_py.share)."""
    path = share_file(package, 'msg', name)
    if path is None:
        raise BagError(f'no message definition {package}/msg/{name} in the ament index '
                       f'(AMENT_PREFIX_PATH) or {sys.prefix}/share')
    return path


def _split_type(type_name: str) -> tuple[str, str]:
    """'sensor_msgs/msg/Imu' or 'sensor_msgs/Imu' -> ('sensor_msgs', 'Imu')."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'bad message type name {type_name!r} (want pkg/msg/Name)')


def _field_types(text: str, package: str) -> list[str]:
    """The complex field types ('pkg/Name') a .msg text refers to, in order."""
    out = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2 or '=' in parts[1] or '=' in parts[0]:
            continue                                   # constant
        base = parts[0].split('[', 1)[0].split('<=', 1)[0]
        if base in _PRIMITIVES:
            continue
        if '/' in base:
            out.append(base)
        elif base == 'Header':
            out.append('std_msgs/Header')
        else:
            out.append(f'{package}/{base}')
    return out


def message_definition(type_name: str) -> str:
    """The `ros2msg` schema text rosbag2 stores: the .msg, then each dependency after a separator."""
    package, name = _split_type(type_name)
    main = _read_msg(package, name)
    seen: set[str] = set()
    parts = [main]

    def visit(text: str, pkg: str) -> None:
        for dep in _field_types(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dname = _split_type(dep)
            dtext = _read_msg(dpkg, dname)
            parts.append(f'{_SEPARATOR}\nMSG: {dpkg}/{dname}\n{dtext}')
            visit(dtext, dpkg)

    visit(main, package)
    return '\n'.join(parts)


def _read_msg(package: str, name: str) -> str:
    path = _msg_file(package, f'{name}.msg')
    try:
        return path.read_text()
    except OSError:
        raise BagError(f'no message definition {package}/msg/{name} ({path})') from None


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash from the package's generated .json, '' when it is not installed."""
    package, name = _split_type(type_name)
    try:
        doc = json.loads(_msg_file(package, f'{name}.json').read_text())
    except (BagError, OSError, ValueError):
        return ''
    full = f'{package}/msg/{name}'
    for entry in doc.get('type_hashes', ()):
        if entry.get('type_name') == full:
            return entry.get('hash_string', '')
    return ''


def message_class(type_name: str):
    """The Python class of a ROS message type name."""
    package, name = _split_type(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {package}/msg/{name} is not installed') from None


# ---------------------------------------------------------------- zstd without `zstandard`

def _zstd_ready() -> bool:
    """Make the mcap package's zstd work via backports.zstd / compression.zstd if needed."""
    import mcap.stream_reader as sr
    import mcap.writer as mw
    if mw.zstandard is not None and sr.zstandard is not None:
        return True
    try:
        from compression import zstd as _z  # Python 3.14
    except ImportError:
        try:
            from backports import zstd as _z
        except ImportError:
            return False

    class _Shim:
        @staticmethod
        def compress(data: bytes) -> bytes:
            return _z.compress(data)

        @staticmethod
        def decompress(data: bytes, size: int = -1) -> bytes:
            return _z.decompress(data)

    mw.zstandard = mw.zstandard or _Shim
    sr.zstandard = sr.zstandard or _Shim
    return True


# ---------------------------------------------------------------- writer

class BagWriter:
    """rosbag2-layout MCAP writer; use as a context manager or call close()."""

    def __init__(self, path: str | os.PathLike, chunk_size: int = 256 * 1024,
                 compression: str = 'zstd') -> None:
        from mcap.writer import CompressionType, Writer
        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE, '': CompressionType.NONE}
        if compression not in kinds:
            raise InputError(f'compression {compression!r} is not one of zstd, lz4, none')
        if compression == 'zstd' and not _zstd_ready():
            compression = 'lz4'
        self.path = Path(path)
        self.compression = compression or 'none'
        try:
            self._file = open(self.path, 'wb')
        except OSError as exc:
            raise BagWriteError(f'cannot write {self.path}: {exc.strerror}') from None
        self._writer = Writer(self._file, chunk_size=int(chunk_size), compression=kinds[compression])
        self._writer.start(profile='ros2', library='clover_msgs_py.bag')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence = 0
        self._closed = False
        self._chunk_size = int(chunk_size)

    def add_topic(self, name: str, type_name: str, qos: str = DEFAULT_QOS_YAML) -> int:
        """Register a topic (type like 'sensor_msgs/msg/Imu'); returns its channel id."""
        if name in self._channels:
            if self._channels[name][1] != type_name:
                raise BagWriteError(f'topic {name} already has type {self._channels[name][1]}')
            return self._channels[name][0]
        package, short = _split_type(type_name)
        full = f'{package}/msg/{short}'
        if full not in self._schemas:
            self._schemas[full] = self._writer.register_schema(
                name=full, encoding='ros2msg', data=message_definition(full).encode())
        metadata = {'offered_qos_profiles': qos or ''}
        digest = type_hash(full)
        if digest:
            metadata['topic_type_hash'] = digest
        cid = self._writer.register_channel(topic=name, message_encoding='cdr',
                                            schema_id=self._schemas[full], metadata=metadata)
        self._channels[name] = (cid, full)
        return cid

    def write(self, topic: str, msg, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one message (a ROS message or its CDR bytes) to a registered topic."""
        if self._closed:
            raise BagWriteError('write on a closed BagWriter')
        try:
            cid, _ = self._channels[topic]
        except KeyError:
            raise BagWriteError(f'topic {topic} was not added') from None
        if not isinstance(msg, (bytes, bytearray, memoryview)):
            from rclpy.serialization import serialize_message
            msg = serialize_message(msg)
        log_time_ns = int(log_time_ns)
        self._writer.add_message(channel_id=cid, log_time=log_time_ns, data=bytes(msg),
                                 publish_time=int(publish_time_ns if publish_time_ns is not None
                                                  else log_time_ns),
                                 sequence=self._sequence)
        self._sequence += 1

    def flush(self) -> None:
        """Push written bytes to the OS (complete chunks only; the open chunk stays in memory)."""
        self._file.flush()

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class CheckpointedBagWriter(BagWriter):
    """BagWriter whose file is a complete MCAP (summary, footer) after every checkpoint.

    A checkpoint closes the open chunk, then writes the summary + footer after it; the next
    checkpoint truncates that provisional tail and appends the new chunk and a new tail. Chunks
    are only closed by checkpoints (the mcap writer's own size limit is disabled and applied
    here), so between checkpoints nothing touches the file: a SIGKILL leaves the file of the
    last checkpoint, readable by every MCAP reader. Only a kill inside a checkpoint (a few ms)
    leaves a file without footer, which clover_msgs_py.bag and mcap's stream reader still read.
    """

    def __init__(self, path, chunk_size: int, compression: str) -> None:
        super().__init__(path, chunk_size=2 ** 62, compression=compression)
        self._limit = int(chunk_size)
        self._open_bytes = 0
        self._open_messages = 0
        self._tail: int | None = None           # offset of the provisional summary, if any

    def write(self, topic, msg, log_time_ns, publish_time_ns=None) -> None:
        super().write(topic, msg, log_time_ns, publish_time_ns)
        self._open_messages += 1
        self._open_bytes += len(msg) if isinstance(msg, (bytes, bytearray, memoryview)) else 0
        if self._open_bytes >= self._limit:
            self.checkpoint()

    def _drop_tail(self) -> None:
        if self._tail is not None:
            self._file.seek(self._tail)
            self._file.truncate()
            # finish() appends to the writer's summary-offset list: start it again
            self._writer._Writer__summary_offsets.clear()   # noqa: SLF001
            self._tail = None

    def checkpoint(self) -> None:
        """Close the open chunk (if it has messages) and leave a complete file on disk."""
        if self._closed or (self._open_messages == 0 and self._tail is not None):
            return
        self._drop_tail()
        self._writer.flush()                    # the open chunk + its message indexes
        self._tail = self._file.tell()
        self._writer.finish()                   # DataEnd, summary, footer, magic (stream open)
        self._file.flush()
        self._open_bytes = self._open_messages = 0

    def close(self) -> None:
        if self._closed:
            return
        self._drop_tail()
        super().close()


# ---------------------------------------------------------------- reader (bag_reader.py)
#
# Every reader below reads a damaged file as far as it is readable (bag_reader.BagReader): it
# yields every message of every intact chunk, then, when anything was damaged, calls
# `on_damage(health)` with the account of what was lost, or raises BagPartialError (a BagError
# carrying `.health`) when no callback was given. A file with nothing readable raises BagError.

def _reader(path: str | os.PathLike) -> BagReader:
    _zstd_ready()
    return BagReader(path)


def iter_raw(path: str | os.PathLike, channels: dict | None = None, on_damage=None):
    """(schema, channel, message) records in file order with the CDR undecoded (for replay).

    `channels`, if given, collects every channel seen as id -> (schema, channel).
    """
    from .bag_reader import finish_pass
    with _reader(path) as reader:
        for schema, channel, message in reader.raw():
            if channels is not None and channel.id not in channels:
                channels[channel.id] = (schema, channel)
            yield schema, channel, message
        if channels is not None:
            for cid, entry in reader.all_channels().items():
                channels.setdefault(cid, entry)
        finish_pass(reader.health, on_damage)


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None, on_damage=None
                  ) -> Iterator[tuple[str, str, int, int, object]]:
    """Yield (topic, type_name, log_time_ns, publish_time_ns, ros_msg) in file order.

    A message that does not decode is skipped and counted in the health (`undecodable`).
    """
    from rclpy.serialization import deserialize_message

    from .bag_reader import finish_pass
    wanted = None if topics is None else set(topics)
    classes: dict[int, tuple[str, object]] = {}
    with _reader(path) as reader:
        for schema, channel, message in reader.raw():
            if wanted is not None and channel.topic not in wanted:
                continue
            if channel.id not in classes:
                if schema is None or channel.message_encoding != 'cdr':
                    continue
                classes[channel.id] = (schema.name, message_class(schema.name))
            type_name, cls = classes[channel.id]
            try:
                msg = deserialize_message(message.data, cls)
            except Exception:       # noqa: BLE001 - rclpy raises plain exceptions on bad CDR
                bad = reader.health.undecodable
                bad[channel.topic] = bad.get(channel.topic, 0) + 1
                continue
            yield channel.topic, type_name, message.log_time, message.publish_time, msg
        finish_pass(reader.health, on_damage)


def list_topics(path: str | os.PathLike, on_damage=None) -> list[TopicInfo]:
    """The topics of a recording with their types and readable message counts."""
    chans: dict[int, tuple] = {}
    counts: dict[int, int] = {}
    for _, channel, _ in iter_raw(path, chans, on_damage):
        counts[channel.id] = counts.get(channel.id, 0) + 1
    return [TopicInfo(name=ch.topic, type_name=sc.name if sc is not None else '',
                      message_count=counts.get(cid, 0),
                      offered_qos_profiles=ch.metadata.get('offered_qos_profiles', ''),
                      type_hash=ch.metadata.get('topic_type_hash', ''))
            for cid, (sc, ch) in sorted(chans.items())]


def check(path: str | os.PathLike) -> BagHealth:
    """The health of a recording (records, chunks, CRCs, summary, topics, damage)."""
    _zstd_ready()
    return scan(path)


__all__ = ['BagError', 'BagHealth', 'BagPartialError', 'BagReader', 'BagWriteError', 'BagWriter',
           'CheckpointedBagWriter', 'DEFAULT_QOS_YAML', 'Damage', 'EXIT_PARTIAL', 'TopicInfo',
           'check', 'iter_raw', 'list_topics', 'message_class', 'message_definition',
           'read_messages', 'type_hash']
