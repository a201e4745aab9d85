"""Rewrite a damaged MCAP recording as a valid one: every readable record, a new summary and index.

The anchor is `mcap recover`: what `BagReader` can read (schemas, channels and messages of every
intact chunk, in file order, with their log/publish times and sequence numbers unchanged) goes
through mcap's Writer into a fresh file with chunk indexes, message indexes, statistics, summary
and footer, so rosbags and mcap-ros2-support open it. The output is written next to OUT and
renamed into place only when complete: a failure leaves no half-written file.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .bag_metadata import recording_file
from .bag_reader import BagError, BagHealth, BagReader


@dataclass
class RecoverResult:
    """What `recover` wrote, and the source file's health."""
    out: str
    messages: int
    channels: int
    health: BagHealth
    skipped: dict[str, int] = field(default_factory=dict)   # topic -> msgs without a schema


def recover(path: str | os.PathLike, out: str | os.PathLike, compression: str = 'zstd',
            chunk_size: int = 1024 * 1024) -> RecoverResult:
    """Copy every readable message of `path` into a valid MCAP file `out` (BagError when
    nothing is readable or `out` is `path` or cannot be written)."""
    from mcap.writer import CompressionType, Writer

    from .bag_records import zstd_ready
    kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
             'none': CompressionType.NONE}
    if compression not in kinds:
        raise BagError(f'compression {compression!r} is not one of zstd, lz4, none')
    if compression == 'zstd' and not zstd_ready():
        compression = 'lz4'
    src, dst = recording_file(path), Path(out)      # a bag directory: its MCAP file
    if dst.exists() and src.exists() and os.path.samefile(src, dst):
        raise BagError(f'{dst}: the output must not be the damaged file itself')
    tmp = dst.with_name(f'.{dst.name}.recovering')
    with BagReader(src) as reader:
        try:
            f = open(tmp, 'wb')
        except OSError as exc:
            raise BagError(f'cannot write {dst}: {exc.strerror}') from None
        try:
            result = _copy(reader, f, kinds[compression], chunk_size, Writer)
        except BaseException:
            f.close()
            tmp.unlink(missing_ok=True)
            raise
        f.close()
    health = reader.health
    if result[0] == 0 and (health.damage or health.unknown_channel):
        tmp.unlink(missing_ok=True)
        raise BagError(f'{src}: nothing readable to recover: {health.loss_text()}')
    try:
        os.replace(tmp, dst)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f'cannot write {dst}: {exc.strerror}') from None
    return RecoverResult(out=str(dst), messages=result[0], channels=result[1], health=health,
                         skipped=result[2])


def _copy(reader: BagReader, f, compression, chunk_size: int, Writer) -> tuple[int, int, dict]:
    header = reader.read_header()
    writer = Writer(f, chunk_size=chunk_size, compression=compression)
    writer.start(profile=header.profile if header is not None else 'ros2',
                 library=header.library if header is not None and header.library
                 else 'clover_msgs_py.bag_recover')
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    skipped: dict[str, int] = {}
    count = 0

    def channel_id(schema, channel) -> int | None:
        if channel.id in channel_ids:
            return channel_ids[channel.id]
        if channel.schema_id != 0 and schema is None:
            return None                                 # its schema was in a damaged part
        sid = 0
        if schema is not None:
            if schema.id not in schema_ids:
                schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                               schema.data)
            sid = schema_ids[schema.id]
        channel_ids[channel.id] = writer.register_channel(
            topic=channel.topic, message_encoding=channel.message_encoding, schema_id=sid,
            metadata=dict(channel.metadata))
        return channel_ids[channel.id]

    for schema, channel, message in reader.raw():
        cid = channel_id(schema, channel)
        if cid is None:
            skipped[channel.topic] = skipped.get(channel.topic, 0) + 1
            continue
        writer.add_message(channel_id=cid, log_time=message.log_time, data=message.data,
                           publish_time=message.publish_time, sequence=message.sequence)
        count += 1
    for _, (schema, channel) in sorted(reader.all_channels().items()):
        channel_id(schema, channel)                     # topics without readable messages too
    writer.finish()
    return count, len(channel_ids), skipped
