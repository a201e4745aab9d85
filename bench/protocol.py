"""Protocol throughput: encode and Deframer frames/s, and the Deframer against a bare loop.

The bare loop does only what any decoder must (split at 0x00, COBS-decode, CRC-check, unpack) on
the same bytes, so the ratio shows the Deframer's own overhead (type lookup, length check,
dataclass construction, counters, chunk handling). Run: .venv/bin/python bench/protocol.py
"""
import random
import time
from binascii import crc32

from _figures import figure, main as bench_main

from clover_msgs_py.protocol import Deframer, ImuSample, encode
from clover_msgs_py.protocol.cobs import cobs_decode

N = 60_000
CHUNK = 230            # the SPP module's burst size


def best_of(fn, repeats=5) -> float:
    """Fastest of `repeats` runs, in seconds (the least disturbed by the shared machine)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def measure() -> dict:
    rng = random.Random(1)
    samples = [ImuSample(i * 6667, 16384, 0, 0, 0, *(rng.randint(-900, 900) for _ in range(3)),
                         *(rng.randint(-3924, 3924) for _ in range(3)), 0) for i in range(N)]
    wire = b''.join(encode(s, i & 0xFF) for i, s in enumerate(samples))
    chunks = [wire[i:i + CHUNK] for i in range(0, len(wire), CHUNK)]

    t_encode = best_of(lambda: [encode(s, i & 0xFF) for i, s in enumerate(samples)])

    def deframe():
        d = Deframer()
        n = 0
        for c in chunks:
            n += len(d.feed(c))
        assert n == N, n

    def bare():
        n = 0
        layout = ImuSample.LAYOUT
        for block in wire.split(b'\x00')[:-1]:
            body = cobs_decode(block)
            if crc32(body[:-4]) == int.from_bytes(body[-4:], 'little'):
                layout.unpack(body[2:-4])
                n += 1
        assert n == N, n

    t_deframe = best_of(deframe)
    t_bare = best_of(bare)
    return {'frames': N, 'bytes': len(wire), 'encode_fps': N / t_encode, 'deframe_fps': N / t_deframe,
            'bare_fps': N / t_bare, 'ratio': t_bare / t_deframe}


def report(r: dict) -> None:
    print(f'frames: {r["frames"]} IMU frames, {r["bytes"]} bytes, fed in {CHUNK}-byte chunks')
    print(f'encode:            {r["encode_fps"]:12,.0f} frames/s')
    print(f'Deframer decode:   {r["deframe_fps"]:12,.0f} frames/s')
    print(f'bare COBS+CRC loop:{r["bare_fps"]:12,.0f} frames/s')
    print(f'ratio Deframer / bare loop: {r["ratio"]:.2f} (1.0 = no overhead)')
    print(f'150 Hz IMU stream needs 150 frames/s: Deframer headroom x{r["deframe_fps"] / 150:,.0f}')


def figures(r: dict) -> list:
    return [
        figure('protocol: encode', f'{r["encode_fps"]:,.0f} frames/s', x=r['encode_fps']),
        figure('protocol: Deframer decode (230-byte chunks)', f'{r["deframe_fps"]:,.0f} frames/s',
               '>= 150 (the IMU stream)', r['deframe_fps'] >= 150, r['deframe_fps']),
        figure('protocol: ratio Deframer / bare COBS+CRC loop',
               f'{r["ratio"]:.2f} ({r["deframe_fps"]:,.0f} / {r["bare_fps"]:,.0f} frames/s)',
               '(1.0 = no overhead)', None, r['ratio']),
    ]


if __name__ == '__main__':
    bench_main(measure, report, figures)
