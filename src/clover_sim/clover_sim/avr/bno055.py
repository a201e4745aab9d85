"""BNO055 register model on the simulated I2C bus (address 0x28), fed by the IMU model.

Implements what a driver uses: CHIP_ID, PAGE_ID, the data registers (ACC, MAG, GYR, QUA, TEMP,
CALIB_STAT) with burst reads and auto-increment (done by the shim, in C, on its register image),
UNIT_SEL, OPR_MODE, PWR_MODE and ACC_Config on page 1 (its range bits set the model's range). A read burst that starts at a data
register latches one fresh sample from the IMU model at that instant (the chip's shadowing:
a burst is coherent). Units are those of the protocol (UNIT_SEL m/s^2, rad/s), so the raw
register values are exactly the ImuSample's fields.
"""
from __future__ import annotations

from collections import deque
from typing import Callable

from clover_msgs_py.protocol import ImuAux, ImuSample

from .shim import TWI_SAMPLE, TWI_WRITE

ADDRESS = 0x28
CHIP_ID, ACC_ID, MAG_ID, GYR_ID = 0xA0, 0xFB, 0x32, 0x0F
REG_CHIP_ID, REG_PAGE_ID, REG_ACC, REG_MAG, REG_GYR, REG_QUA = 0x00, 0x07, 0x08, 0x0E, 0x14, 0x20
REG_TEMP, REG_CALIB, REG_UNIT_SEL, REG_OPR_MODE = 0x34, 0x35, 0x3B, 0x3D
REG_ACC_CONFIG = 0x08          # page 1
RANGES_G = (2.0, 4.0, 8.0, 16.0)


class Bno055Model:
    """The register image (2 pages x 128 bytes, owned by the shim) and what writes/reads mean.

    The shim does the byte-level I2C (pointer, auto-increment, PAGE_ID); it calls on_twi only
    when a read burst starts on page 0 (refresh the data registers from sample(t) and aux()) and
    after each register write (ACC_Config on page 1 sets the model's range).
    """

    def __init__(self, regs, sample: Callable[[float], ImuSample], aux: Callable[[], ImuAux],
                 set_range: Callable[[float], None], t_now: Callable[[], float]) -> None:
        self.regs = regs                 # ctypes uint8 array of 256: page 0 then page 1
        self._sample, self._aux, self._set_range, self._t_now = sample, aux, set_range, t_now
        for i, v in enumerate((CHIP_ID, ACC_ID, MAG_ID, GYR_ID)):
            regs[i] = v
        regs[REG_CALIB] = 0xFF
        regs[128 + REG_ACC_CONFIG] = 0x0D          # power-on: 4 g, 62.5 Hz, normal
        self.samples = 0
        self.sample_times: deque[float] = deque(maxlen=100000)   # sim time of each latch

    def on_twi(self, kind: int, value: int) -> int:
        if kind == TWI_SAMPLE:
            if REG_ACC <= value < REG_QUA:
                self._latch()
        elif kind == TWI_WRITE:
            page, reg, byte = value >> 16, (value >> 8) & 0x7F, value & 0xFF
            if page == 1 and reg == REG_ACC_CONFIG:
                self._set_range(RANGES_G[byte & 0x03])
        return 0

    def _latch(self) -> None:
        """A read burst begins in the motion block: one fresh, coherent sample at this instant."""
        t = self._t_now()
        s = self._sample(t)
        a = self._aux()
        self.samples += 1
        self.sample_times.append(t)
        self._put(REG_ACC, (s.ax, s.ay, s.az, a.mx, a.my, a.mz, s.gx, s.gy, s.gz))
        self._put(REG_QUA, (s.qw, s.qx, s.qy, s.qz))
        self.regs[REG_TEMP] = a.temperature_c & 0xFF
        self.regs[REG_CALIB] = a.calib

    def _put(self, reg: int, values) -> None:
        r = self.regs
        for i, v in enumerate(values):
            v &= 0xFFFF
            r[reg + 2 * i] = v & 0xFF
            r[reg + 2 * i + 1] = v >> 8
