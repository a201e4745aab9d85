"""A damage-tolerant MCAP reader: every readable message of a damaged file, and what was lost.

A recording is often the only copy of a jump, so a truncated tail, a chunk whose CRC or
decompression fails, or a missing or damaged summary/footer must cost only what is damaged.
`BagReader` walks the file record by record (mcap's record classes parse each record from a
bounded slice), checks every chunk's CRC, skips what fails and resynchronises at the next record
that validates (a chunk's framing, a message index, a summary record), the way `mcap recover`
does. The footer and summary are read first from the end of the file, only trusted when their
CRC holds, and used to name what was lost (chunk times and message counts per topic from the
chunk and message indexes) and to decode later chunks when a chunk carrying channel definitions
is lost. `BagHealth` is the account: readable messages per topic, and each `Damage` (byte range,
time range, messages lost by topic when the file says, else "unknown").
"""
from __future__ import annotations

import mmap
import os
import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from .errors import InputError

MAGIC = b'\x89MCAP0\r\n'
EXIT_PARTIAL = 3            # `clover` exit status: damaged file, the readable part was used

_CHUNK, _MSG_INDEX, _DATA_END, _FOOTER, _HEADER, _MESSAGE = 0x06, 0x07, 0x0F, 0x02, 0x01, 0x05
_SCHEMA, _CHANNEL, _STATISTICS, _CHUNK_INDEX, _SUMMARY_OFFSET = 0x03, 0x04, 0x0B, 0x08, 0x0E
_VALID_OPS = frozenset(range(0x01, 0x10))
_MSG_HEAD = struct.Struct('<HIQQ')          # channel id, sequence, log time, publish time
_COMPRESSIONS = ('', 'zstd', 'lz4')
_MAX_CHUNK_OUT = 1 << 31    # never inflate a chunk beyond 2 GiB, whatever its header says
# a record header to resynchronise on: a known opcode, then a length below 4 GiB (schemas,
# channels and messages are only looked for in unchunked files)
_CANDIDATE = re.compile(rb'(?=[\x02-\x0f][\x00-\xff]{4}\x00\x00\x00\x00)', re.S)


class BagError(InputError):
    """A recording that cannot be read: missing, not MCAP, nothing readable, an unknown type."""


class BagPartialError(BagError):
    """Raised after the last readable message of a damaged file; `.health` says what was lost."""

    def __init__(self, health: 'BagHealth') -> None:
        super().__init__(f'{health.path}: damaged recording, read what was readable: '
                         f'{health.loss_text()}')
        self.health = health


# ---------------------------------------------------------------- the account

@dataclass
class TopicSpan:
    """Readable messages of one topic: count and log-time range (ns)."""
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    def add(self, t: int) -> None:
        self.count += 1
        self.first_ns = t if self.first_ns is None else min(self.first_ns, t)
        self.last_ns = t if self.last_ns is None else max(self.last_ns, t)


@dataclass
class Damage:
    """One unreadable stretch of a file and what it cost.

    `lost` maps topic -> messages lost when the file's indexes say so, None when unknown;
    `t_start`/`t_end` (ns) are exact when `time_exact` (chunk headers or indexes), else the
    readable messages on either side bound them.
    """
    start: int
    end: int
    kind: str                    # 'chunk', 'data', 'summary', 'tail'
    reason: str
    chunks: int = 0
    t_start: int | None = None
    t_end: int | None = None
    time_exact: bool = False
    lost: dict[str, int] | None = None
    at_least: bool = False       # `lost` counts only the last chunk's message indexes

    @property
    def lost_messages(self) -> int | None:
        """Messages lost, None when not known exactly."""
        return None if self.lost is None or self.at_least else sum(self.lost.values())

    def to_dict(self, t0: int | None = None) -> dict:
        return {'bytes': [self.start, self.end], 'kind': self.kind, 'reason': self.reason,
                'chunks': self.chunks, 'time_s': _rel(self.t_start, self.t_end, t0),
                'time_exact': self.time_exact, 'lost_messages': self.lost_messages,
                'lost': self.lost, 'lost_at_least': self.at_least}


@dataclass
class BagHealth:
    """What a reading pass found: records, chunks, readable messages per topic, and damage."""
    path: str
    size: int
    records: int = 0
    chunks: int = 0
    chunks_bad: int = 0
    messages: int = 0
    topics: dict[str, TopicSpan] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)
    summary: str = 'missing'     # 'ok', 'none' (written without one), 'missing', 'damaged: ...'
    footer: bool = False
    expected: dict[str, int] | None = None        # topic -> count from a trusted Statistics
    start_ns: int | None = None                   # the recording's first known message time
    end_ns: int | None = None
    unknown_channel: dict[int, int] = field(default_factory=dict)
    undecodable: dict[str, int] = field(default_factory=dict)
    complete: bool = False       # the pass reached the end of the file

    @property
    def clean(self) -> bool:
        """True when nothing is damaged and the summary proves nothing is missing."""
        return (not self.damage and self.summary in ('ok', 'none') and not self.unknown_channel
                and not self.undecodable)

    @property
    def lost(self) -> dict[str, int] | None:
        """topic -> messages lost, from a trusted Statistics record (None: not known)."""
        if self.expected is None:
            return None
        out = {t: n - (self.topics[t].count if t in self.topics else 0)
               for t, n in self.expected.items()}
        return {t: n for t, n in out.items() if n > 0}

    def span_text(self, topic: str | None = None) -> str:
        """'0.0-1.9 s and 2.9-6.3 s' (relative to the recording's start): where the readable
        messages (of `topic`, or all) are, less the lost chunks' time ranges inside."""
        spans = [self.topics[topic]] if topic in self.topics else \
            list(self.topics.values()) if topic is None else []
        firsts = [s.first_ns for s in spans if s.first_ns is not None]
        lasts = [s.last_ns for s in spans if s.last_ns is not None]
        if not firsts:
            return 'nothing'
        segments = [(min(firsts), max(lasts))]
        for d in sorted(self.damage, key=lambda d: d.t_start or 0):
            if not (d.time_exact and d.chunks and d.t_start is not None and d.t_end is not None):
                continue
            out = []
            for a, b in segments:
                if d.t_end < a or d.t_start > b or (d.t_start <= a and d.t_end >= b):
                    out.append((a, b))      # outside, or a chunk holding only the span's ends
                else:
                    if d.t_start > a:
                        out.append((a, d.t_start))
                    if d.t_end < b:
                        out.append((d.t_end, b))
            segments = out
        t0 = self.start_ns if self.start_ns is not None else segments[0][0]
        return ' and '.join(f'{(a - t0) / 1e9:.1f}-{(b - t0) / 1e9:.1f}' for a, b in segments) + ' s'

    def damage_texts(self) -> list[str]:
        """One line per damaged stretch, then the summary's state, for stderr."""
        out = [describe(d, self.start_ns) for d in self.damage]
        if self.summary not in ('ok', 'none') and not any(d.kind in ('summary', 'tail')
                                                          for d in self.damage):
            out.append(f'summary/footer {self.summary}')
        for cid, n in sorted(self.unknown_channel.items()):
            out.append(f'{n} msgs of channel {cid} skipped: its definition was in a damaged part')
        for topic, n in sorted(self.undecodable.items()):
            out.append(f'{n} msgs of {topic} skipped: they do not decode')
        lost = self.lost
        if lost:
            out.append('lost in all (from the file\'s statistics): ' + _topics_text(lost))
        elif lost == {} and self.damage:
            out.append('no message lost (the file\'s statistics agree)')
        return out

    def notice(self, verb: str = 'read', topic: str | None = None) -> str:
        """One line for stderr: 'analysed 0.0-12.4 s of T; 1 chunk (...) damaged and skipped'."""
        what = f' of {topic}' if topic else ''
        return f'{verb} {self.span_text(topic)}{what}; {self.loss_text()}'

    def loss_text(self) -> str:
        return '; '.join(self.damage_texts()) or 'nothing lost'

    def to_dict(self) -> dict:
        return {'path': self.path, 'size': self.size, 'clean': self.clean,
                'records': self.records, 'chunks': self.chunks, 'chunks_damaged': self.chunks_bad,
                'messages': self.messages, 'summary': self.summary, 'footer': self.footer,
                'time_s': _rel(self.start_ns, self.end_ns, self.start_ns),
                'topics': {t: {'messages': s.count,
                               'time_s': _rel(s.first_ns, s.last_ns, self.start_ns)}
                           for t, s in sorted(self.topics.items())},
                'damage': [d.to_dict(self.start_ns) for d in self.damage],
                'lost': self.lost, 'unknown_channel': self.unknown_channel,
                'undecodable': self.undecodable}


def _rel(a: int | None, b: int | None, t0: int | None) -> list[float] | None:
    if a is None or b is None:
        return None
    base = t0 if t0 is not None else a
    return [round((a - base) / 1e9, 3), round((b - base) / 1e9, 3)]


def _topics_text(counts: dict[str, int]) -> str:
    total = sum(counts.values())
    parts = ', '.join(f'{n} {t}' for t, n in sorted(counts.items(), key=lambda kv: -kv[1]))
    return f'{total} msgs ({parts})' if parts else f'{total} msgs'


def describe(d: Damage, t0: int | None) -> str:
    """'1 chunk (bytes 80211-90211, 12.4-13.4 s, 310 msgs: ...) damaged (CRC mismatch) and skipped'."""
    def sec(t: int) -> str:
        return f'{(t - (t0 if t0 is not None else t)) / 1e9:.1f}'

    where = f'bytes {d.start}-{d.end}'
    if d.t_start is not None and d.t_end is not None:
        when = (f', {sec(d.t_start)}-{sec(d.t_end)} s' if d.time_exact
                else f', between {sec(d.t_start)} and {sec(d.t_end)} s')
    elif d.t_start is not None:
        when = f', after {sec(d.t_start)} s'
    elif d.t_end is not None:
        when = f', before {sec(d.t_end)} s'
    else:
        when = ''
    if d.lost is None:
        what = ', messages unknown'
    elif d.lost:
        what = (', at least ' if d.at_least else ', ') + \
            _topics_text(d.lost).replace(' (', ': ', 1).rstrip(')')
    else:
        what = ', no messages'
    chunks = f'{d.chunks} chunk' + ('s' if d.chunks != 1 else '')
    if d.kind == 'summary':
        return (f'summary section ({where}) damaged ({d.reason}) and not used; the data '
                'section before it was read')
    if d.kind == 'index':
        return f'index data ({where}) damaged ({d.reason}) and not used; no messages lost'
    if d.kind == 'tail' and d.start == d.end:
        return f'file ends at byte {d.end}{when}: {d.reason}'
    if d.kind == 'tail':
        head = chunks if d.chunks else 'its end'
        return f'file truncated: {head} ({where}{when}{what}) cut off ({d.reason})'
    head = chunks if d.chunks else 'records'
    return f'{head} ({where}{when}{what}) damaged ({d.reason}) and skipped'


# ---------------------------------------------------------------- record parsing

class _Bad(Exception):
    """A record that does not parse or validate (internal)."""


class _View:
    """A read(n) stream over a slice of the mapped file, copying only what is read."""

    def __init__(self, mv: memoryview) -> None:
        self._mv, self._pos = mv, 0

    def read(self, n: int = -1) -> bytes:
        end = len(self._mv) if n < 0 else min(len(self._mv), self._pos + n)
        out = bytes(self._mv[self._pos:end])
        self._pos = end
        return out


def _parse_body(opcode: int, body, exact: bool):
    """The mcap record object of one record body; _Bad if it does not parse (or, when `exact`,
    does not use its body exactly)."""
    from mcap import records as R
    from mcap.data_stream import ReadDataStream
    readers = {_HEADER: R.Header.read, _FOOTER: R.Footer.read, _SCHEMA: R.Schema.read,
               _CHANNEL: R.Channel.read, _MSG_INDEX: R.MessageIndex.read,
               _CHUNK_INDEX: R.ChunkIndex.read, 0x09: R.Attachment.read,
               0x0A: R.AttachmentIndex.read, _STATISTICS: R.Statistics.read,
               0x0C: R.Metadata.read, 0x0D: R.MetadataIndex.read,
               _SUMMARY_OFFSET: R.SummaryOffset.read, _DATA_END: R.DataEnd.read}
    if opcode == _MSG_INDEX:                   # many 16-byte entries: struct, not streams
        if len(body) < 6:
            raise _Bad('short message index')
        cid, nbytes = struct.unpack_from('<HI', body, 0)
        if nbytes % 16 or 6 + nbytes > len(body) or (exact and 6 + nbytes != len(body)):
            raise _Bad('bad message index length')
        return R.MessageIndex(channel_id=cid, records=list(
            struct.iter_unpack('<QQ', body[6:6 + nbytes])))
    stream = ReadDataStream(_View(body))
    try:
        if opcode == _MESSAGE:
            if len(body) < 22:
                raise _Bad('short message')
            rec = R.Message.read(stream, len(body))
        elif opcode in readers:
            rec = readers[opcode](stream)
        else:
            raise _Bad(f'unknown opcode {opcode:#x}')
    except _Bad:
        raise
    except Exception as exc:       # noqa: BLE001 - any failure of a parser on damaged bytes
        raise _Bad(f'{type(exc).__name__} in a record') from None
    if exact and stream.count != len(body):
        raise _Bad('record length does not match its content')
    return rec


def _chunk_framing(body) -> tuple[int, int, int, int, str, int]:
    """(start, end, size, crc, compression, data offset) of a chunk body; _Bad when its own
    lengths disagree (the framing check that makes a chunk a safe place to resync)."""
    if len(body) < 40:
        raise _Bad('short chunk')
    start, end, size, crc, clen = struct.unpack_from('<QQQII', body, 0)
    if clen > 16 or 32 + clen + 8 > len(body):
        raise _Bad('bad chunk header')
    try:
        comp = bytes(body[32:32 + clen]).decode()
    except UnicodeDecodeError:
        raise _Bad('bad chunk compression name') from None
    (dlen,) = struct.unpack_from('<Q', body, 32 + clen)
    off = 32 + clen + 8
    if dlen != len(body) - off:
        raise _Bad('chunk length does not match its data')
    if comp not in _COMPRESSIONS:
        raise _Bad(f'unknown chunk compression {comp!r}')
    return start, end, size, crc, comp, off


def _decompress(comp: str, data, size: int) -> bytes:
    limit = min(max(size, 16 * len(data), 1 << 20), _MAX_CHUNK_OUT)
    if comp == '':
        return bytes(data)
    if comp == 'lz4':
        import lz4.frame
        return lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=limit)
    try:
        import zstandard
    except ImportError:
        zstandard = None
    if zstandard is not None:
        return zstandard.ZstdDecompressor().decompressobj().decompress(bytes(data))
    try:
        from compression import zstd as _z
    except ImportError:
        from backports import zstd as _z
    return _z.ZstdDecompressor().decompress(bytes(data), max_length=limit)


def _chunk_records(body, framing) -> list:
    """(offset, record) of the Schema/Channel/Message records of a chunk whose data inflates
    and passes its CRC."""
    from mcap import records as R
    from mcap.data_stream import ReadDataStream
    _, _, size, crc, comp, off = framing
    try:
        data = _decompress(comp, body[off:], size)
    except Exception as exc:       # noqa: BLE001 - zstd/lz4 raise their own types on bad data
        raise _Bad(f'decompression failed: {type(exc).__name__}') from None
    if crc and zlib.crc32(data) != crc:
        raise _Bad('CRC mismatch')
    out, pos = [], 0
    mv = memoryview(data)
    while pos < len(data):
        if pos + 9 > len(data):
            raise _Bad('chunk records end early')
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if pos + 9 + length > len(data):
            raise _Bad('chunk record runs past the chunk')
        body_i = mv[pos + 9:pos + 9 + length]
        pos += 9 + length
        if opcode == _MESSAGE:                          # the hot path: struct, not streams
            if length < 22:
                raise _Bad('short message in a chunk')
            cid, seq, log_time, pub_time = _MSG_HEAD.unpack_from(data, pos - length)
            out.append((pos - 9 - length, R.Message(channel_id=cid, sequence=seq,
                                                    log_time=log_time, publish_time=pub_time,
                                                    data=data[pos - length + 22:pos])))
            continue
        if opcode not in (_SCHEMA, _CHANNEL):
            continue                                    # unknown in-chunk record: skip
        stream = ReadDataStream(_View(body_i))
        try:
            rec = R.Schema.read(stream) if opcode == _SCHEMA else R.Channel.read(stream)
        except Exception as exc:   # noqa: BLE001
            raise _Bad(f'{type(exc).__name__} in a chunk record') from None
        out.append((pos - 9 - length, rec))
    return out, len(data)


@dataclass
class _Rec:
    opcode: int
    start: int
    end: int
    record: object = None        # the mcap record (for a chunk: its header fields only)
    inner: list | None = None    # a good chunk's records
    error: str | None = None     # a framed chunk whose content is damaged
    framing: tuple | None = None
    size: int = 0                # a chunk's inflated size


# ---------------------------------------------------------------- the reader

class BagReader:
    """One pass over an MCAP file that survives damage; `health` is its account afterwards."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        try:
            self._file = open(self.path, 'rb')
        except OSError as exc:
            raise BagError(f'cannot read {self.path}: {exc.strerror}') from None
        try:
            self._size = os.fstat(self._file.fileno()).st_size
            head = self._file.read(18)
            self._file.seek(max(0, self._size - 8))
            tail = self._file.read(8)
            # a damaged leading magic is still MCAP when a Header record or the end magic says so
            self._bad_magic = head[:8] != MAGIC
            if self._bad_magic and not ((len(head) == 18 and head[8] == _HEADER and
                                         head[13:18] == bytes(5)) or
                                        (self._size > 16 and tail == MAGIC)):
                raise BagError(f'{self.path} is not an MCAP file')
            self._map = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        except BagError:
            self._file.close()
            raise
        except (OSError, ValueError) as exc:
            self._file.close()
            raise BagError(f'cannot read {self.path}: {exc}') from None
        self._mv = memoryview(self._map)
        self.health = BagHealth(path=str(self.path), size=self._size)
        self.schemas: dict[int, object] = {}
        self.channels: dict[int, object] = {}
        self.header = None
        self._summary_schemas: dict[int, object] = {}
        self._summary_channels: dict[int, object] = {}
        self._chunk_indexes: list = []
        self._summary_start: int | None = None
        self._chunked = False
        self._last_time: int | None = None
        self._last_good: dict[int, list[int]] = {}
        self._awaiting: list[Damage] = []
        self._read_tail()
        if self._bad_magic:
            self.health.damage.append(Damage(0, 8, 'data', 'the file\'s leading magic is wrong',
                                             lost={}))

    # ---- footer and summary, from the end

    def _read_tail(self) -> None:
        h, n, mv = self.health, self._size, self._mv
        fstart = n - 8 - 29
        if n < 8 + 29 + 8 or bytes(mv[n - 8:n]) != MAGIC or mv[fstart] != _FOOTER or \
                struct.unpack_from('<Q', mv, fstart + 1)[0] != 20:
            h.summary = 'missing'
            return
        h.footer = True
        s_start, _, s_crc = struct.unpack_from('<QQI', mv, fstart + 9)
        if s_start == 0:
            h.summary = 'none'
            return
        if not 8 <= s_start <= fstart:
            h.summary = 'damaged: footer points outside the file'
            return
        if s_crc and zlib.crc32(mv[s_start:fstart + 9 + 16]) != s_crc:
            h.summary = 'damaged: summary CRC mismatch'
            return
        from mcap import records as R
        schemas, channels, indexes, stats = {}, {}, [], None
        pos = s_start
        while pos < fstart:
            if pos + 9 > fstart:
                h.summary = 'damaged: summary records do not add up'
                return
            opcode, length = struct.unpack_from('<BQ', mv, pos)
            if pos + 9 + length > fstart:
                h.summary = 'damaged: summary records do not add up'
                return
            try:
                rec = _parse_body(opcode, mv[pos + 9:pos + 9 + length], exact=False) \
                    if opcode in _VALID_OPS else None
            except _Bad as exc:
                h.summary = f'damaged: {exc}'
                return
            if isinstance(rec, R.Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, R.Channel):
                channels[rec.id] = rec
            elif isinstance(rec, R.ChunkIndex):
                indexes.append(rec)
            elif isinstance(rec, R.Statistics):
                stats = rec
            pos += 9 + length
        h.summary = 'ok'
        self._summary_start = s_start
        self._summary_schemas, self._summary_channels = schemas, channels
        self._chunk_indexes = sorted(indexes, key=lambda c: c.chunk_start_offset)
        self._chunked = bool(indexes)
        if stats is not None:
            counts: dict[str, int] = {}
            for cid, c in stats.channel_message_counts.items():
                topic = channels[cid].topic if cid in channels else f'channel {cid}'
                counts[topic] = counts.get(topic, 0) + c
            h.expected = counts
            if stats.message_count:
                h.start_ns, h.end_ns = stats.message_start_time, stats.message_end_time

    # ---- one record

    def _record_at(self, pos: int, strict: bool) -> _Rec:
        """The record at `pos`; _Bad if it cannot be framed (or, `strict`, does not validate)."""
        n, mv = self._size, self._mv
        if pos + 9 > n:
            raise _Bad('file ends inside a record header')
        opcode, length = struct.unpack_from('<BQ', mv, pos)
        if opcode not in _VALID_OPS:
            raise _Bad(f'unknown record opcode {opcode:#x}')
        end = pos + 9 + length
        if end > n:
            raise _Bad(f'file ends inside a {_op_name(opcode)} record')
        body = mv[pos + 9:end]
        if opcode == _CHUNK:
            framing = _chunk_framing(body)
            rec = _Rec(_CHUNK, pos, end, framing=framing)
            try:
                rec.inner, rec.size = _chunk_records(body, framing)
            except _Bad as exc:
                rec.error = str(exc)
            return rec
        if strict:
            if opcode == _HEADER or (opcode in (_MESSAGE, _SCHEMA, _CHANNEL) and self._chunked):
                raise _Bad('not a resync point')     # in a chunked file: a broken chunk's content
            if opcode == _MSG_INDEX and (length < 6 or (length - 6) % 16):
                raise _Bad('bad message index length')
        record = _parse_body(opcode, body, exact=strict)
        if strict:
            if opcode == _MESSAGE and record.channel_id not in self.channels and \
                    record.channel_id not in self._summary_channels:
                raise _Bad('message of an unknown channel')
            if end < n and not (end + 8 == n and bytes(mv[end:n]) == MAGIC):
                if end + 9 > n or mv[end] not in _VALID_OPS or \
                        end + 9 + struct.unpack_from('<Q', mv, end + 1)[0] > n:
                    raise _Bad('not followed by a record')
        return _Rec(opcode, pos, end, record=record)

    def _resync(self, pos: int) -> _Rec | None:
        """The first record after `pos` that validates, or None (damage to the end)."""
        for m in _CANDIDATE.finditer(self._map, pos):
            try:
                return self._record_at(m.start(), strict=True)
            except _Bad:
                continue
        return None

    # ---- the walk

    def raw(self) -> Iterator[tuple[object, object, object]]:
        """(schema, channel, message) of every readable message, in file order."""
        from mcap import records as R
        h, n = self.health, self._size
        pos = 8
        pending: tuple[int, str, tuple | None] | None = None     # open damage
        lost_chunk: Damage | None = None     # damage whose message indexes may follow
        in_summary = False
        while pos < n:
            try:
                rec = self._record_at(pos, strict=pending is not None)
            except _Bad as exc:
                if pending is None:
                    pending = (pos, str(exc), self._peek_chunk(pos))
                rec = self._resync(pos + 1)
                if rec is None:
                    break
            if pending is not None:
                lost_chunk = self._close_damage(pending, rec.start, in_summary)
                pending = None
            h.records += 1
            pos = rec.end
            op = rec.opcode
            if op == _CHUNK:
                self._chunked = True
                if rec.error is not None:
                    h.chunks_bad += 1
                    lost_chunk = self._add_damage(Damage(
                        rec.start, rec.end, 'chunk', rec.error, chunks=1, t_start=rec.framing[0],
                        t_end=rec.framing[1], time_exact=True))
                    continue
                h.chunks += 1
                lost_chunk = None
                self._check_chunk_header(rec)
                yield from self._emit([r for _, r in rec.inner])
                self._last_good = {}
                for off, r in rec.inner:
                    if isinstance(r, R.Message):
                        self._last_good.setdefault(r.channel_id, []).append((r.log_time, off))
                for entries in self._last_good.values():
                    entries.sort()
                continue
            if op == _MSG_INDEX:
                if lost_chunk is not None:
                    self._count_index(lost_chunk, rec.record)
                elif self._last_good.get(rec.record.channel_id, []) != \
                        sorted(rec.record.records):
                    self._add_damage(Damage(rec.start, rec.end, 'index', 'a message index does '
                                            'not match its chunk', lost={}))
                continue
            lost_chunk = None
            if op in (_SCHEMA, _CHANNEL, _MESSAGE) and not in_summary:
                yield from self._emit([rec.record])
            elif op == _HEADER:
                self.header = rec.record
            elif op in (_DATA_END, _CHUNK_INDEX, _STATISTICS, _SUMMARY_OFFSET, _FOOTER):
                in_summary = True
            if op == _FOOTER and pos + 8 <= n and bytes(self._mv[pos:pos + 8]) == MAGIC:
                pos += 8
                break
        if pending is not None:                      # nothing validates up to the end
            self._close_damage(pending, n, in_summary, tail=True)
            pos = n
        if pos < n:
            self._add_damage(Damage(pos, n, 'data', 'bytes after the end of the file', lost={}))
        if h.summary == 'missing' and not in_summary and \
                not any(d.kind == 'tail' for d in h.damage):
            self._add_damage(Damage(n, n, 'tail', 'no summary or footer after the last complete '
                                    'record: a chunk being written when the file ended is lost'))
        self._finish()

    def _check_chunk_header(self, rec: _Rec) -> None:
        """A good chunk whose header fields outside the CRC (times, size) disagree with its
        content: index damage (readers that trust the header may filter wrongly), no loss."""
        from mcap import records as R
        start, end, size = rec.framing[0], rec.framing[1], rec.framing[2]
        times = [r.log_time for _, r in rec.inner if isinstance(r, R.Message)]
        problem = None
        if times and (min(times), max(times)) != (start, end):
            problem = 'chunk header times do not match its messages'
        elif size != rec.size:
            problem = 'chunk header size does not match its data'
        if problem:
            self._add_damage(Damage(rec.start, rec.end, 'index', problem, lost={}))

    def _peek_chunk(self, pos: int) -> tuple | None:
        """A chunk header's (start, end) times at `pos` even when the chunk is cut off."""
        mv, n = self._mv, self._size
        if pos + 9 + 32 > n or mv[pos] != _CHUNK:
            return None
        start, end = struct.unpack_from('<QQ', mv, pos + 9)
        return (start, end) if start <= end else None

    def _add_damage(self, d: Damage) -> Damage:
        if not d.time_exact and d.kind in ('data', 'tail'):
            d.t_start = self._last_time
            self._awaiting.append(d)
        self.health.damage.append(d)
        return d

    def _close_damage(self, pending, end: int, in_summary: bool, tail: bool = False) -> Damage:
        start, reason, peek = pending
        summary = in_summary or (self._summary_start is not None and start >= self._summary_start)
        d = Damage(start, end, 'summary' if summary else 'tail' if tail else 'data', reason)
        if summary:
            d.lost = {}
        elif peek is not None:
            d.chunks, d.t_start, d.t_end, d.time_exact = 1, peek[0], peek[1], True
        return self._add_damage(d)

    def _count_index(self, d: Damage, index) -> None:
        """Count a message index that follows damage into it, unless it indexes the last good
        chunk (same channel, same log times)."""
        times = sorted(t for t, _ in index.records)
        if not times or (d.kind != 'chunk' and
                         self._last_good.get(index.channel_id) == sorted(index.records)):
            return
        ch = self.channels.get(index.channel_id) or self._summary_channels.get(index.channel_id)
        topic = ch.topic if ch is not None else f'channel {index.channel_id}'
        d.lost = d.lost or {}
        d.at_least = d.kind != 'chunk'      # unframed: more chunks may hide in the stretch
        d.lost[topic] = d.lost.get(topic, 0) + len(times)
        d.chunks = max(d.chunks, 1)
        if not d.time_exact or d.kind != 'chunk':
            lo = [times[0]] + ([d.t_start] if d.time_exact and d.t_start is not None else [])
            hi = [times[-1]] + ([d.t_end] if d.time_exact and d.t_end is not None else [])
            d.t_start, d.t_end, d.time_exact = min(lo), max(hi), True
            if d in self._awaiting:
                self._awaiting.remove(d)

    def _emit(self, records) -> Iterator[tuple[object, object, object]]:
        from mcap import records as R
        h = self.health
        for rec in records:
            if isinstance(rec, R.Schema):
                self.schemas.setdefault(rec.id, rec)
            elif isinstance(rec, R.Channel):
                self.channels.setdefault(rec.id, rec)
            elif isinstance(rec, R.Message):
                ch = self.channels.get(rec.channel_id) or \
                    self._summary_channels.get(rec.channel_id)
                if ch is None:
                    h.unknown_channel[rec.channel_id] = h.unknown_channel.get(rec.channel_id, 0) + 1
                    continue
                self.channels.setdefault(ch.id, ch)
                schema = self.schemas.get(ch.schema_id) or \
                    self._summary_schemas.get(ch.schema_id)
                if schema is not None:
                    self.schemas.setdefault(schema.id, schema)
                h.messages += 1
                h.topics.setdefault(ch.topic, TopicSpan()).add(rec.log_time)
                self._last_time = rec.log_time if self._last_time is None else \
                    max(self._last_time, rec.log_time)
                for d in self._awaiting:
                    d.t_end = rec.log_time
                self._awaiting.clear()
                yield schema, ch, rec

    def _finish(self) -> None:
        """Name the losses from a trusted summary: the chunk indexes overlapping each damaged
        stretch and their message indexes; then the recording's time range."""
        h = self.health
        h.complete = True
        for d in h.damage:
            if d.kind in ('summary', 'index') or not self._chunk_indexes:
                continue
            idx = [c for c in self._chunk_indexes
                   if c.chunk_start_offset < max(d.end, d.start + 1) and
                   c.chunk_start_offset + c.chunk_length > d.start]
            if not idx:
                d.chunks, d.lost = 0, {}                 # between chunks: indexes only
                continue
            d.chunks = len(idx)
            d.t_start = min(c.message_start_time for c in idx)
            d.t_end = max(c.message_end_time for c in idx)
            d.time_exact = True
            counted: dict[str, int] = {}
            if all(self._count_from_index(counted, c) for c in idx):
                d.lost, d.at_least = counted, False
            elif not (d.kind == 'chunk' and len(idx) == 1 and d.lost is not None):
                d.at_least = d.lost is not None
        times = [x for s in h.topics.values() for x in (s.first_ns, s.last_ns)] + \
            [x for d in h.damage for x in (d.t_start, d.t_end) if x is not None]
        if h.start_ns is not None:
            times += [h.start_ns, h.end_ns]
        if times:
            h.start_ns, h.end_ns = min(times), max(times)

    def _count_from_index(self, counted: dict[str, int], c) -> bool:
        """Add the messages of chunk index `c` to `counted` from its message indexes (False when
        one is unreadable)."""
        for cid, off in c.message_index_offsets.items():
            try:
                rec = self._record_at(off, strict=False)
            except _Bad:
                return False
            if rec.opcode != _MSG_INDEX:
                return False
            ch = self.channels.get(cid) or self._summary_channels.get(cid)
            topic = ch.topic if ch is not None else f'channel {cid}'
            if rec.record.records:
                counted[topic] = counted.get(topic, 0) + len(rec.record.records)
        return True

    def read_header(self):
        """The file's Header record (profile, library), None when it is damaged."""
        try:
            rec = self._record_at(8, strict=False)
        except _Bad:
            return None
        return rec.record if rec.opcode == _HEADER else None

    def all_channels(self) -> dict[int, tuple[object, object]]:
        """id -> (schema or None, channel) of every channel known (data, then trusted summary)."""
        out = {}
        for cid, ch in {**self._summary_channels, **self.channels}.items():
            out[cid] = (self.schemas.get(ch.schema_id) or self._summary_schemas.get(ch.schema_id),
                        ch)
        return out

    def close(self) -> None:
        try:
            self._mv.release()
            self._map.close()
        except (BufferError, ValueError):
            pass
        self._file.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _op_name(opcode: int) -> str:
    from mcap.opcode import Opcode
    try:
        return Opcode(opcode).name.title().replace('_', '')
    except ValueError:
        return f'opcode {opcode:#x}'


def scan(path: str | os.PathLike) -> BagHealth:
    """Walk the whole file (nothing decoded) and return its health (BagError: not MCAP)."""
    with BagReader(path) as reader:
        for _ in reader.raw():
            pass
        return reader.health


def finish_pass(health: BagHealth, on_damage) -> None:
    """After a pass: BagError if nothing was readable from a damaged file; then `on_damage(health)`
    for a damaged file, or BagPartialError when no callback was given."""
    if health.clean:
        return
    if health.messages == 0 and (health.damage or health.unknown_channel):
        raise BagError(f'{health.path}: nothing readable: {health.loss_text()}')
    if on_damage is None:
        raise BagPartialError(health)
    on_damage(health)
