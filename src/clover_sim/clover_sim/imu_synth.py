"""Synthetic BNO055 on the upper plate: specific force, gyro, mag, quaternion, temperature.

The true specific force (plant) is sampled at an internal 1 kHz, passed through the sensor's
2nd-order Butterworth low-pass (62.5 Hz, scipy.signal), decimated to the output rate, given
white noise, clipped at the configured range (SatFlag set) and quantized to raw BNO055 units.
Time stamps come from McuClock: the MCU's uint32 microsecond counter with offset and drift.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from clover_msgs_py.protocol import ImuAux, ImuSample, SatFlag
from clover_msgs_py.protocol.scaling import (ACCEL_LSB_PER_MPS2, GYRO_LSB_PER_RADPS,
                                             MAG_LSB_PER_UT, QUAT_LSB_PER_UNIT, STANDARD_GRAVITY)

from .errors import SimInputError

INTERNAL_RATE = 1000.0           # Hz, the sensor's internal sampling before its low-pass
GYRO_RANGE = math.radians(2000)  # rad/s, BNO055 default gyro range
UINT32 = 1 << 32


@dataclass(frozen=True)
class ImuConfig:
    """Sensor configuration and noise (SI units; range in g)."""
    rate_hz: float = 150.0
    accel_range_g: float = 4.0
    lowpass_hz: float = 62.5
    accel_noise: float = 0.08        # m/s^2, white noise stddev per sample
    gyro_noise: float = 0.003        # rad/s
    mag_noise: float = 0.3           # uT
    vibration_g: float = 0.06        # g, motor vibration amplitude at full reel speed
    vibration_hz: float = 47.0       # Hz
    tilt: float = math.radians(1.5)  # rad, constant tilt of the sensor about x
    mag_field: tuple[float, float, float] = (20.0, 2.0, -42.0)   # uT in the sensor frame
    temperature_c: float = 26.0

    def __post_init__(self) -> None:
        if not 1 <= self.rate_hz <= 1000:
            raise SimInputError(f'IMU rate {self.rate_hz:g} Hz is not in 1..1000')
        if self.accel_range_g not in (2, 4, 8, 16):
            raise SimInputError(f'accel range {self.accel_range_g:g} g is not one of 2, 4, 8, 16')
        if not 0 < self.lowpass_hz < INTERNAL_RATE / 2:
            raise SimInputError(f'low-pass {self.lowpass_hz:g} Hz must be in (0, {INTERNAL_RATE / 2:g})')
        for name in ('accel_noise', 'gyro_noise', 'mag_noise', 'vibration_g'):
            if not getattr(self, name) >= 0:
                raise SimInputError(f'{name} must be >= 0')


@dataclass(frozen=True)
class McuClock:
    """The MCU's free-running microsecond counter: true time -> uint32 stamp (offset, drift, wrap)."""
    offset_s: float = 0.0
    drift_ppm: float = 0.0

    def stamp(self, t_true: float, t_boot: float = 0.0) -> int:
        """uint32 MCU microseconds at true time t_true (s) for an MCU booted at t_boot (s)."""
        elapsed = (t_true - t_boot) * (1.0 + self.drift_ppm * 1e-6) + self.offset_s
        return int(math.floor(elapsed * 1e6 + 0.5)) % UINT32


@dataclass
class ImuSynth:
    """Streaming sensor model: call sample(t, plant) at increasing true times t (s)."""
    config: ImuConfig = field(default_factory=ImuConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._sos = signal.butter(2, self.config.lowpass_hz, fs=INTERNAL_RATE, output='sos')
        self._zi = None
        self._t_int = None            # next internal sample time
        self._last = STANDARD_GRAVITY
        self.accel_range_g = float(self.config.accel_range_g)   # SET_PARAM ACCEL_RANGE_G changes it

    def _filtered(self, t: float, plant) -> tuple[float, float]:
        """Run the internal 1 kHz chain up to t; (low-passed specific force, vibration level)."""
        dt = 1.0 / INTERNAL_RATE
        if self._t_int is None:
            g = float(plant.specific_force(np.array([t]))[0])
            self._zi = signal.sosfilt_zi(self._sos) * g
            self._t_int = t
        n = int((t - self._t_int) / dt) + 1
        if n <= 0:
            return self._last, float(plant.vibration(np.array([t]))[0])
        ts = self._t_int + dt * np.arange(n)
        self._t_int = ts[-1] + dt
        c = self.config
        vib = plant.vibration(ts)
        x = plant.specific_force(ts)
        x = x + vib * c.vibration_g * STANDARD_GRAVITY * np.sin(2 * math.pi * c.vibration_hz * ts)
        y, self._zi = signal.sosfilt(self._sos, x, zi=self._zi)
        self._last = float(y[-1])
        return self._last, float(vib[-1])

    def sample(self, t: float, plant, t_us: int) -> ImuSample:
        """The IMU frame for true time t (s), stamped t_us (MCU clock)."""
        c = self.config
        f, vib = self._filtered(t, plant)
        rng = self._rng
        fy = f * math.sin(c.tilt) + rng.normal(0.0, c.accel_noise)
        fz = f * math.cos(c.tilt) + rng.normal(0.0, c.accel_noise)
        fx = rng.normal(0.0, c.accel_noise) + vib * 0.3 * c.vibration_g * STANDARD_GRAVITY * rng.standard_normal()
        limit = self.accel_range_g * STANDARD_GRAVITY
        sat = SatFlag.NONE
        raw = []
        for value, flag in ((fx, SatFlag.ACCEL_X), (fy, SatFlag.ACCEL_Y), (fz, SatFlag.ACCEL_Z)):
            if abs(value) >= limit:
                sat |= flag
                value = math.copysign(limit, value)
            raw.append(int(round(value * ACCEL_LSB_PER_MPS2)))
        gyro = []
        for _ in range(3):
            w = rng.normal(0.0, c.gyro_noise) + vib * 0.05 * rng.standard_normal()
            if abs(w) >= GYRO_RANGE:
                sat |= SatFlag.GYRO
                w = math.copysign(GYRO_RANGE, w)
            gyro.append(int(round(w * GYRO_LSB_PER_RADPS)))
        qw = int(round(math.cos(c.tilt / 2) * QUAT_LSB_PER_UNIT))
        qx = int(round(math.sin(c.tilt / 2) * QUAT_LSB_PER_UNIT))
        return ImuSample(t_us=t_us, qw=qw, qx=-qx, qy=0, qz=0, gx=gyro[0], gy=gyro[1], gz=gyro[2],
                         ax=raw[0], ay=raw[1], az=raw[2], sat=int(sat))

    def aux(self, t_us: int) -> ImuAux:
        """The slow IMU_AUX frame: magnetometer (noisy), temperature, calibrated CALIB_STAT."""
        c = self.config
        m = [int(round((v + self._rng.normal(0.0, c.mag_noise)) * MAG_LSB_PER_UT)) for v in c.mag_field]
        return ImuAux(t_us=t_us, mx=m[0], my=m[1], mz=m[2],
                      temperature_c=int(round(c.temperature_c)), calib=0xFF)


@dataclass(frozen=True)
class Session:
    """An in-process IMU stream of one or more jumps with its ground truth (no pty, no link)."""
    samples: tuple[ImuSample, ...]
    times: np.ndarray                 # true time of each sample (s)
    truth: tuple                      # truth.JumpTruth per jump
    events: tuple                     # EVENT messages the firmware sent (repeats included)
    rate_hz: float
    clock: McuClock

    def accel_z(self) -> np.ndarray:
        """Specific force along z of every sample (m/s^2)."""
        return np.array([s.az for s in self.samples]) / ACCEL_LSB_PER_MPS2


def synthesize_session(jumps: int = 1, *, params=None, imu: ImuConfig = ImuConfig(),
                       clock: McuClock = McuClock(), seed: int = 0, speed_permille: int = 1000,
                       reel_max_speed: float | None = None, rest_before: float = 0.5,
                       rest_after: float = 1.0, contact=None) -> Session:
    """Run the firmware as fast as possible through `jumps` jumps (arm, wind, jump, redock)."""
    from . import jump_profile
    from .firmware import Firmware, FirmwareConfig
    from clover_msgs_py.protocol import ArmCmd, Event, ReelWind, StreamConfig
    if jumps < 1:
        raise SimInputError('jumps must be >= 1')
    params = params if params is not None else jump_profile.load()
    profile = jump_profile.build_profile(params, contact=contact or jump_profile.ContactModel())
    extra = {} if reel_max_speed is None else {'reel_max_speed': reel_max_speed}
    fw_cfg = FirmwareConfig(imu=imu, clock=clock, seed=seed, watchdog_ms=600000.0, **extra)
    fw = Firmware(fw_cfg, profile)
    out: list = []
    cmd = [0]

    def send(msg_factory, t):
        cmd[0] += 1
        out.extend(fw.handle(msg_factory(cmd[0]), t))

    step = 1.0 / imu.rate_hz / 2
    t = 0.0

    def run_until(t_end, stop=None):
        nonlocal t
        while t < t_end:
            t = min(t + step, t_end)
            out.extend(fw.step(t))
            if stop is not None and stop():
                return

    run_until(0.05)
    send(lambda i: StreamConfig(cmd_id=i, rate_hz=int(round(imu.rate_hz)), fields=7), t)
    for k in range(jumps):
        run_until(t + rest_before)
        send(lambda i: ArmCmd(cmd_id=i), t)
        send(lambda i: ReelWind(cmd_id=i, speed_permille=speed_permille, max_duration_ms=65535), t)
        n = len(fw.plant.jumps)
        run_until(t + 120.0, stop=lambda: len(fw.plant.jumps) > n)
        run_until(fw.plant.jumps[-1].t_landing + rest_after)
        if k < jumps - 1:
            out.extend(fw.redock(t))
    samples = [(tt, m) for tt, m in out if isinstance(m, ImuSample)]
    events = tuple(m for _, m in out if isinstance(m, Event))
    return Session(samples=tuple(m for _, m in samples), times=np.array([tt for tt, _ in samples]),
                   truth=tuple(fw.truths), events=events, rate_hz=imu.rate_hz, clock=clock)
