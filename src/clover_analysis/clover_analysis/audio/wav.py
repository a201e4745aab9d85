"""WAV input for the audio timing: mono/stereo, 16/24/32-bit PCM or 32/64-bit float, 44.1/48 kHz.

Read with the standard `wave` module for PCM (it handles 24-bit, which scipy.io.wavfile maps to
int32) and scipy.io.wavfile for IEEE float; anything else is an AudioFormatError naming what the
file holds and what is accepted. Nothing is resampled: the timing is done at the file's rate.
"""
from __future__ import annotations

import struct
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AnalysisInputError

RATES = (44100, 48000)
MAX_CHANNELS = 2


class AudioFormatError(AnalysisInputError):
    """A file that is not a WAV this analysis accepts (exit status 2)."""


@dataclass(frozen=True, eq=False)
class Audio:
    """Samples scaled to [-1, 1] as float32, shape (n, channels), and what the file held."""

    rate: int
    samples: np.ndarray
    sample_format: str   # 'pcm16', 'pcm24', 'pcm32', 'float32', 'float64'
    path: str = ''

    @property
    def duration(self) -> float:
        """Length [s]."""
        return len(self.samples) / self.rate

    def mono(self) -> np.ndarray:
        """Channel mean (float64): an event on either microphone channel stays in it."""
        return self.samples.astype(np.float64).mean(axis=1)


def _riff_format(path: Path) -> tuple[int, int, int, int]:
    """(format tag, channels, rate, bits) from the fmt chunk; AudioFormatError if not RIFF/WAVE."""
    try:
        with open(path, 'rb') as fh:
            head = fh.read(12)
            if len(head) < 12 or head[:4] not in (b'RIFF', b'RF64') or head[8:12] != b'WAVE':
                raise AudioFormatError(f'{path}: not a WAV file (no RIFF/WAVE header)')
            while True:
                ch = fh.read(8)
                if len(ch) < 8:
                    raise AudioFormatError(f'{path}: WAV file without a fmt chunk')
                cid, size = ch[:4], struct.unpack('<I', ch[4:])[0]
                if cid == b'fmt ':
                    body = fh.read(size)
                    if len(body) < 16:
                        raise AudioFormatError(f'{path}: truncated fmt chunk')
                    tag, chans, rate = struct.unpack('<HHI', body[:8])
                    bits = struct.unpack('<H', body[14:16])[0]
                    if tag == 0xFFFE and len(body) >= 26:  # WAVE_FORMAT_EXTENSIBLE: subformat GUID
                        tag = struct.unpack('<H', body[24:26])[0]
                    return tag, chans, rate, bits
                fh.seek(size + (size & 1), 1)
    except OSError as exc:
        raise AudioFormatError(f'cannot read {path}: {exc.strerror or exc}') from None


def read_wav(path: str | Path) -> Audio:
    """Load one WAV file; AudioFormatError for anything outside the accepted formats."""
    path = Path(path)
    tag, chans, rate, bits = _riff_format(path)
    accepted = '16/24/32-bit PCM or 32/64-bit float, mono or stereo, 44100 or 48000 Hz'
    if chans < 1 or chans > MAX_CHANNELS:
        raise AudioFormatError(f'{path}: {chans} channels; accepted: {accepted}')
    if rate not in RATES:
        raise AudioFormatError(f'{path}: sample rate {rate} Hz; accepted: {accepted}')
    if tag == 1 and bits in (16, 24, 32):
        try:
            with wave.open(str(path), 'rb') as w:
                n = w.getnframes()
                raw = w.readframes(n)
        except (wave.Error, EOFError, OSError) as exc:
            raise AudioFormatError(f'{path}: unreadable PCM data ({exc})') from None
        width = bits // 8
        usable = len(raw) - len(raw) % (width * chans)
        raw = raw[:usable]
        if bits == 24:
            b = np.frombuffer(raw, np.uint8).reshape(-1, 3)
            v = (b[:, 0].astype(np.int32) | (b[:, 1].astype(np.int32) << 8)
                 | (b[:, 2].astype(np.int32) << 16))
            v = np.where(v >= 1 << 23, v - (1 << 24), v)
            x = v.astype(np.float32) / float(1 << 23)
        else:
            x = np.frombuffer(raw, np.int16 if bits == 16 else np.int32).astype(np.float32)
            x /= float(1 << (bits - 1))
        fmt = f'pcm{bits}'
    elif tag == 3 and bits in (32, 64):
        from scipy.io import wavfile
        try:
            _r, data = wavfile.read(str(path))
        except (ValueError, OSError) as exc:
            raise AudioFormatError(f'{path}: unreadable float data ({exc})') from None
        x = np.asarray(data, dtype=np.float32)
        fmt = f'float{bits}'
    else:
        kind = {1: 'PCM', 3: 'float', 6: 'A-law', 7: 'mu-law', 2: 'ADPCM', 85: 'MP3'}.get(tag, f'format {tag}')
        raise AudioFormatError(f'{path}: {bits}-bit {kind} samples; accepted: {accepted}')
    x = x.reshape(-1, chans)
    if len(x) == 0:
        raise AudioFormatError(f'{path}: no audio samples')
    if not np.all(np.isfinite(x)):
        raise AudioFormatError(f'{path}: non-finite float samples')
    return Audio(rate=rate, samples=x, sample_format=fmt, path=str(path))
