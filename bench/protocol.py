"""Protocol throughput: encode and Deframer frames/s, and the Deframer against a bare loop.

The bare loop does only what any decoder must (split at 0x00, COBS-decode, CRC-check, unpack) on
the same bytes, so the ratio shows the Deframer's own overhead (type lookup, length check,
dataclass construction, counters, chunk handling). Run: .venv/bin/python bench/protocol.py
"""
import random
import time

from clover_msgs_py.protocol import Deframer, ImuSample, encode
from clover_msgs_py.protocol.cobs import cobs_decode
from clover_msgs_py.protocol.codec import crc16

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


def main() -> None:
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
            if crc16(body[:-2]) == int.from_bytes(body[-2:], 'little'):
                layout.unpack(body[2:-2])
                n += 1
        assert n == N, n

    t_deframe = best_of(deframe)
    t_bare = best_of(bare)
    print(f'frames: {N} IMU frames, {len(wire)} bytes, fed in {CHUNK}-byte chunks')
    print(f'encode:            {N / t_encode:12,.0f} frames/s')
    print(f'Deframer decode:   {N / t_deframe:12,.0f} frames/s')
    print(f'bare COBS+CRC loop:{N / t_bare:12,.0f} frames/s')
    print(f'ratio Deframer / bare loop: {t_bare / t_deframe:.2f} (1.0 = no overhead)')
    print(f'150 Hz IMU stream needs 150 frames/s: Deframer headroom x{N / t_deframe / 150:,.0f}')


if __name__ == '__main__':
    main()
