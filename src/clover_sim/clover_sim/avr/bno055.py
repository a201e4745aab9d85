"""BNO055 register model on the simulated I2C bus (address 0x28), fed by the IMU model.

Implements what a driver uses: CHIP_ID, PAGE_ID, the data registers (ACC, MAG, GYR, QUA, TEMP,
CALIB_STAT) with burst reads and auto-increment, UNIT_SEL, OPR_MODE, PWR_MODE and ACC_Config on
page 1 (its range bits set the model's clipping range). A read burst that starts at a data
register latches one fresh sample from the IMU model at that instant (the chip's shadowing:
a burst is coherent). Units are those of the protocol (UNIT_SEL m/s^2, rad/s), so the raw
register values are exactly the ImuSample's fields.
"""
from __future__ import annotations

from collections import deque
from typing import Callable

from clover_msgs_py.protocol import ImuAux, ImuSample

from .shim import TWI_READ, TWI_START, TWI_STOP, TWI_WRITE

ADDRESS = 0x28
CHIP_ID, ACC_ID, MAG_ID, GYR_ID = 0xA0, 0xFB, 0x32, 0x0F
REG_CHIP_ID, REG_PAGE_ID, REG_ACC, REG_MAG, REG_GYR, REG_QUA = 0x00, 0x07, 0x08, 0x0E, 0x14, 0x20
REG_TEMP, REG_CALIB, REG_UNIT_SEL, REG_OPR_MODE = 0x34, 0x35, 0x3B, 0x3D
REG_ACC_CONFIG = 0x08          # page 1
RANGES_G = (2.0, 4.0, 8.0, 16.0)


class Bno055Model:
    """Answers TWI events (the shim's callback) from a register map refreshed by `sensor`.

    sensor(t) -> ImuSample, aux() -> ImuAux, set_range(g) -> None; t_now() the sim time (s).
    """

    def __init__(self, sample: Callable[[float], ImuSample], aux: Callable[[], ImuAux],
                 set_range: Callable[[float], None], t_now: Callable[[], float]) -> None:
        self._sample, self._aux, self._set_range, self._t_now = sample, aux, set_range, t_now
        self.pages = [bytearray(128), bytearray(128)]
        p0 = self.pages[0]
        p0[0:4] = bytes((CHIP_ID, ACC_ID, MAG_ID, GYR_ID))
        p0[REG_CALIB] = 0xFF
        self.pages[1][REG_ACC_CONFIG] = 0x0D          # power-on: 4 g, 62.5 Hz, normal
        self.page = 0
        self.ptr = 0
        self._selected = False
        self._reading = False
        self._first_write = False
        self.samples = 0              # fresh samples latched (reads of the ACC block)
        self.sample_times: deque[float] = deque(maxlen=100000)   # sim time of each latch
        self.transactions = 0

    # ---- TWI events ----------------------------------------------------------------------------

    def on_twi(self, kind: int, byte: int) -> int:
        if kind == TWI_START:
            self._selected = (byte >> 1) == ADDRESS
            if not self._selected:
                return 0
            self.transactions += 1
            self._reading = bool(byte & 1)
            self._first_write = not self._reading
            if self._reading:
                self._latch(self.ptr)
            return 1
        if not self._selected:
            return 0
        if kind == TWI_WRITE:
            if self._first_write:
                self.ptr = byte & 0x7F
                self._first_write = False
            else:
                self._write(self.ptr, byte)
                self.ptr = (self.ptr + 1) & 0x7F
            return 1
        if kind == TWI_READ:
            value = self.pages[self.page][self.ptr]
            self.ptr = (self.ptr + 1) & 0x7F
            return value
        if kind == TWI_STOP:
            self._selected = False
        return 0

    # ---- registers -----------------------------------------------------------------------------

    def _write(self, reg: int, value: int) -> None:
        if reg == REG_PAGE_ID:
            self.page = value & 1
            for page in self.pages:
                page[REG_PAGE_ID] = self.page
            return
        if self.page == 1 and reg == REG_ACC_CONFIG:
            self.pages[1][reg] = value
            self._set_range(RANGES_G[value & 0x03])
            return
        if self.page == 0 and reg in (REG_UNIT_SEL, REG_OPR_MODE, 0x3E, 0x3F):
            self.pages[0][reg] = value

    def _latch(self, reg: int) -> None:
        """A read burst begins at `reg`: refresh the data registers it covers."""
        if self.page != 0:
            return
        p = self.pages[0]
        if REG_ACC <= reg < REG_QUA:
            t = self._t_now()
            s = self._sample(t)
            self.samples += 1
            self.sample_times.append(t)
            a = self._aux()
            self._put(REG_ACC, (s.ax, s.ay, s.az, a.mx, a.my, a.mz, s.gx, s.gy, s.gz))
            self._put(REG_QUA, (s.qw, s.qx, s.qy, s.qz))
            p[REG_TEMP] = a.temperature_c & 0xFF
            p[REG_CALIB] = a.calib

    def _put(self, reg: int, values) -> None:
        p = self.pages[0]
        for i, v in enumerate(values):
            v &= 0xFFFF
            p[reg + 2 * i] = v & 0xFF
            p[reg + 2 * i + 1] = v >> 8
