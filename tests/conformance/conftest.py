"""Fixtures of the conformance suite: every robot (the Python virtual robot, the AVR firmware in
simavr) behind the same byte-level Link. The firmware is built here with `make -C firmware`;
a missing toolchain fails the tests with the Debian packages to install (never a skip).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from clover_sim.testing import SimProcess

from .link import Link

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / 'firmware'
ELF = FIRMWARE / 'build' / 'clover.elf'
FIRMWARE_PACKAGES = 'gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libsimavrparts1 libelf-dev pkg-config'
ROBOTS = ('python', 'firmware')


def firmware_version() -> int:
    text = (FIRMWARE / 'src' / 'protocol.h').read_text()
    return int(re.search(r'#define PROTOCOL_VERSION (\d+)', text).group(1))


@pytest.fixture(scope='session')
def firmware_elf() -> Path:
    """Build the firmware (make is incremental); fail loudly when the toolchain is missing."""
    missing = [t for t in ('make', 'avr-g++', 'avr-size', 'gcc', 'pkg-config') if shutil.which(t) is None]
    if missing or not Path('/usr/share/arduino/hardware/arduino/avr/cores/arduino').is_dir():
        pytest.fail(f'firmware toolchain missing ({", ".join(missing) or "arduino-core-avr"}): '
                    f'apt-get install {FIRMWARE_PACKAGES}', pytrace=False)
    proc = subprocess.run(['make', '-C', str(FIRMWARE)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f'make -C firmware failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}', pytrace=False)
    return ELF


class Robot:
    """One running robot: its port, protocol version, sim commands (stdin) and a Link."""

    def __init__(self, kind: str, sim: SimProcess, version: int) -> None:
        self.kind, self.sim, self.version = kind, sim, version
        self.link = Link(sim.port, version)

    def command(self, word: str) -> None:
        self.sim.command(word)


def start_robot(kind: str, firmware_elf: Path | None, *extra: str) -> SimProcess:
    args = list(extra)
    if kind == 'firmware':
        args += ['--firmware', str(firmware_elf)]
    return SimProcess(*args)


@pytest.fixture(params=ROBOTS)
def robot(request):
    """A fresh robot per test, handshaken (HELLO done), heartbeats off."""
    kind = request.param
    elf = request.getfixturevalue('firmware_elf') if kind == 'firmware' else None
    if kind == 'firmware':
        version = firmware_version()
    else:
        from clover_msgs_py.protocol import PROTOCOL_VERSION as version
    with start_robot(kind, elf) as sim:
        r = Robot(kind, sim, version)
        try:
            r.link.hello()
            yield r
        finally:
            r.link.close()
