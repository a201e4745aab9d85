"""Synthetic BNO055 on the upper plate: specific force, gyro, mag, quaternion, temperature.

The chip as its datasheet (BST-BNO055-DS000-14) describes it: its outputs update on its own
clock (internal oscillator, rate error drawn per instance within +-1 %), at 100 Hz in the fusion
modes (table 3-14) with the accelerometer fixed at +-4 g / 62.5 Hz (table 3-4; section 3.5.2: in
fusion the ACC_Config is set by the fusion library and writes are not honoured), and at twice the
accelerometer bandwidth in the non-fusion modes (range 2/4/8/16 g, section 3.5.2). A read
returns the sample held since the chip's last update (`read`): read faster than it updates and
you get the same sample again. After power-on or reset the chip is in CONFIG mode (section 3.2),
where "all output data is reset to zero and sensor fusion is halted" (section 3.3.1): `reboot`.
CALIB_STAT (0x35) rises with time spent running (`calib`).

The true body-frame specific force (plant, 3 axes) is rotated into the tilted sensor frame,
sampled at an internal 1 kHz, clipped at the range (the ADC saturates BEFORE the digital
filter), passed through the sensor's 2nd-order Butterworth low-pass (62.5 Hz, clover_model.biquad),
decimated to the output rate, given white noise and quantized to raw BNO055 units (SatFlag
when an output axis is at the range). `sensor_chain` is the same chain on whole arrays (the
domain-randomisation generator, clover_sim.domain). Time stamps come from McuClock: the MCU's
uint32 microsecond counter with offset and drift.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from clover_model import biquad
from clover_msgs_py.protocol import ImuAux, ImuSample, SatFlag
from clover_msgs_py.protocol.scaling import (ACCEL_LSB_PER_MPS2, GYRO_LSB_PER_RADPS,
                                             MAG_LSB_PER_UT, QUAT_LSB_PER_UNIT, STANDARD_GRAVITY)

from .errors import SimInputError

INTERNAL_RATE = 1000.0           # Hz, the sensor's internal sampling before its low-pass
# Hz, the accelerometer's own ADC rate: the BNO055's accelerometer (the BMA280's) samples its
# unfiltered data at 2 kHz and outputs the filtered data at twice the bandwidth, i.e. every
# 2000 / (2 bw)-th of those (BMA280 datasheet BST-BMA280-DS000-11, section 4.3.1; the BNO055
# datasheet gives no internal rate); the ACCONLY capture's 500 Hz is every 4th
CHIP_ADC_RATE = 2000.0
FUSION_RATE = 100.0              # Hz, output rate of the IMU/NDOF fusion modes (table 3-14)
FUSION_RANGE_G = 4.0             # g, accelerometer range the fusion modes fix (table 3-4)
FUSION_LOWPASS_HZ = 62.5         # Hz, accelerometer bandwidth the fusion modes fix (table 3-4)
CLOCK_TOLERANCE = 0.01           # the chip's own clock: rate error within +-1 % (hardware notes)
# ACC_Config bandwidths (bits 2-4, section 3.5.2 / table 3-8), Hz; a non-fusion mode updates at
# twice the bandwidth. The model samples at INTERNAL_RATE, so it offers those below its Nyquist.
TO_CONFIG = 0.019                # s, any mode -> CONFIG (table 3-6); CONFIG -> any mode 7 ms
ACC_BANDWIDTHS = (7.81, 15.63, 31.25, 62.5, 125.0, 250.0, 500.0, 1000.0)
# OPR_MODE values (table 3-5)
MODE_CONFIG, MODE_ACCONLY, MODE_ACCGYRO, MODE_AMG, MODE_IMU, MODE_NDOF = 0x00, 0x01, 0x05, 0x07, 0x08, 0x0C
MODES = {'config': MODE_CONFIG, 'acconly': MODE_ACCONLY, 'accgyro': MODE_ACCGYRO, 'amg': MODE_AMG,
         'imu': MODE_IMU, 'ndof': MODE_NDOF}
FUSION_MODES = frozenset(range(0x08, 0x0D))     # IMU, COMPASS, M4G, NDOF_FMC_OFF, NDOF
# CALIB_STAT levels 1, 2, 3 reached after this long running in a fusion mode (s), per sensor
# (sys, gyr, acc, mag): the gyro calibrates within seconds at rest, the accelerometer needs
# several poses (section 3.11) so a docked robot stays at level 1, the magnetometer needs motion.
CALIB_SCHEDULE = {'sys': (4.0, 8.0, None), 'gyr': (0.5, 1.0, 2.0), 'acc': (3.0, None, None),
                  'mag': (2.0, 6.0, None)}


def is_fusion(mode: int) -> bool:
    """True for the BNO055's fusion operating modes (OPR_MODE 0x08-0x0C)."""
    return mode in FUSION_MODES
GYRO_RANGE = math.radians(2000)  # rad/s, BNO055 default gyro range
UINT32 = 1 << 32


@dataclass(frozen=True)
class ImuConfig:
    """Sensor configuration and noise (SI units; range in g).

    `mode` is the operating mode the firmware puts the chip in at boot ('ndof', 'imu', or a
    non-fusion one: 'acconly', 'accgyro', 'amg'); None picks NDOF for rates up to the fusion
    rate and ACCGYRO above (the only honest way to more distinct samples than 100/s). In a fusion
    mode `imu_rate` may not exceed 100 Hz and the range is 4 g (the chip fixes both); in a
    non-fusion mode the chip updates at 2 x `lowpass_hz` (its bandwidth). `clock_error` is the
    chip clock's rate error (None: drawn within +-1 % from the seed).
    """
    imu_rate: float = FUSION_RATE
    accel_range_g: float = 4.0
    lowpass_hz: float = 62.5
    accel_noise: float = 0.08        # m/s^2, white noise stddev per sample
    gyro_noise: float = 0.003        # rad/s
    mag_noise_ut: float = 0.3           # uT
    vibration_g: float = 0.06        # g, motor vibration amplitude at full reel speed
    vibration_hz: float = 47.0       # Hz
    tilt: float = math.radians(1.5)  # rad, mounting tilt of the sensor (domain range 0..25 deg)
    tilt_azimuth: float = 0.0        # rad, axis of the tilt in the plate plane (0 = about x)
    mag_field: tuple[float, float, float] = (20.0, 2.0, -42.0)   # uT in the sensor frame
    temperature_c: float = 26.0
    mode: str | None = None
    clock_error: float | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.imu_rate <= 1000:
            raise SimInputError(f'IMU rate {self.imu_rate:g} Hz is not in 1..1000')
        if self.mode is not None and self.mode not in MODES or self.mode == 'config':
            raise SimInputError(f'IMU mode {self.mode!r} is not one of '
                                f'{", ".join(m for m in MODES if m != "config")}')
        if is_fusion(self.opr_mode):
            if self.imu_rate > FUSION_RATE:
                raise SimInputError(f'IMU rate {self.imu_rate:g} Hz: the BNO055 fusion modes output '
                                    f'{FUSION_RATE:g} Hz (datasheet table 3-14); use a non-fusion mode')
            if self.accel_range_g != FUSION_RANGE_G or self.lowpass_hz != FUSION_LOWPASS_HZ:
                raise SimInputError('the BNO055 fusion modes fix the accelerometer at 4 g / 62.5 Hz '
                                    '(datasheet table 3-4): use a non-fusion mode for another range')
        if self.clock_error is not None and not abs(self.clock_error) <= CLOCK_TOLERANCE:
            raise SimInputError(f'clock error {self.clock_error:g} is not within +-{CLOCK_TOLERANCE:g}')
        if self.accel_range_g not in (2, 4, 8, 16):
            raise SimInputError(f'accel range {self.accel_range_g:g} g is not one of 2, 4, 8, 16')
        if not 0 < self.lowpass_hz < INTERNAL_RATE / 2:
            raise SimInputError(f'low-pass {self.lowpass_hz:g} Hz must be in (0, {INTERNAL_RATE / 2:g})')
        for name in ('accel_noise', 'gyro_noise', 'mag_noise_ut', 'vibration_g'):
            if not getattr(self, name) >= 0:
                raise SimInputError(f'{name} must be >= 0')
        if not 0 <= self.tilt <= math.pi / 2:
            raise SimInputError(f'tilt {self.tilt:g} rad is not in 0..pi/2')

    @property
    def opr_mode(self) -> int:
        """The OPR_MODE value of `mode` (None: NDOF up to 100 Hz, ACCGYRO above)."""
        if self.mode is None:
            return MODE_NDOF if self.imu_rate <= FUSION_RATE else MODE_ACCGYRO
        return MODES[self.mode]

    def rotation(self) -> np.ndarray:
        """R such that a_sensor = a_body @ R (tilt about the in-plane axis at tilt_azimuth)."""
        return tilt_matrix(self.tilt, self.tilt_azimuth)


def tilt_matrix(tilt: float, azimuth: float) -> np.ndarray:
    """Row-vector rotation: body-frame vectors @ R = sensor-frame vectors (Rodrigues)."""
    n = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    Rot = np.eye(3) + math.sin(tilt) * K + (1 - math.cos(tilt)) * (K @ K)
    return Rot      # (v @ Rot) = Rot^T v: the sensor frame is the body frame rotated by +tilt


def sensor_chain(f_body: np.ndarray, t0: float, imu_rate: float, phase: float, rng,
                 config: 'ImuConfig', rotation: np.ndarray | None = None,
                 input_rate: float = INTERNAL_RATE):
    """Whole-array BNO055 chain: body-frame force at input_rate from t0 -> (t, accel, sat).

    Rotation into the sensor frame, clip at the range, 62.5 Hz Butterworth, sampling at
    t0 + phase + k / imu_rate (the latest internal sample), white noise, 0.01 m/s^2 quantisation.
    input_rate: the chip's internal sampling (INTERNAL_RATE; CHIP_ADC_RATE for a chain whose edges
    are timed to well under 1 ms, the jump-capture mode: a 1 kHz input puts each edge up to 1 ms
    late at random and warps a 250 Hz filter, fs / 4).
    """
    R = config.rotation() if rotation is None else rotation
    lim = config.accel_range_g * STANDARD_GRAVITY
    x = np.clip(f_body @ R, -lim, lim)
    from scipy import signal      # whole arrays (offline synthesis): scipy's C loop, loaded by this path only
    sos = biquad.butter2_lowpass(config.lowpass_hz, input_rate)
    zi = biquad.steady_state(sos)[:, :, None] * x[0][None, None, :]
    y, _ = signal.sosfilt(sos, x, axis=0, zi=zi)
    n_out = int((len(x) / input_rate - phase) * imu_rate)
    t = t0 + phase + np.arange(max(n_out, 0)) / imu_rate
    idx = np.minimum(np.floor((t - t0) * input_rate + 1e-9).astype(np.int64), len(y) - 1)
    a = y[idx] + rng.normal(0.0, config.accel_noise, (len(idx), 3))
    a = np.clip(np.round(a * ACCEL_LSB_PER_MPS2) / ACCEL_LSB_PER_MPS2, -lim, lim)
    sat = (np.abs(a) >= lim).any(axis=1)
    return t, a, sat


ZERO_SAMPLE = ImuSample(t_us=0, qw=0, qx=0, qy=0, qz=0, gx=0, gy=0, gz=0, ax=0, ay=0, az=0, sat=0)
SETTLED = 1e-9     # m/s^2: the chain is at its steady state (a millionth of an ADC count)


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
        self._sos = biquad.butter2_lowpass(self.config.lowpass_hz, INTERNAL_RATE)
        self._zi = None
        self._t_int = None            # next internal sample time
        self._last = np.array([0.0, 0.0, STANDARD_GRAVITY])
        self._R = self.config.rotation()
        self.accel_range_g = float(self.config.accel_range_g)   # SET_PARAM ACCEL_RANGE_G changes it
        self.bandwidth_hz = float(self.config.lowpass_hz)       # ACC_Config's bandwidth (non-fusion)
        self._filter_hz = self.bandwidth_hz                       # the filter _sos implements
        self._zi_unit = biquad.steady_state(self._sos)[:, :, None]   # steady state per unit input
        self._steady_lim = None       # the clip limit for which the chain sits at its steady state
        c = self.config               # the mounting quaternion is constant: computed once
        self._quat = (int(round(math.cos(c.tilt / 2) * QUAT_LSB_PER_UNIT)),
                      -int(round(math.sin(c.tilt / 2) * math.cos(c.tilt_azimuth) * QUAT_LSB_PER_UNIT)),
                      -int(round(math.sin(c.tilt / 2) * math.sin(c.tilt_azimuth) * QUAT_LSB_PER_UNIT)))
        # the chip's own clock and output register state (sample-and-hold)
        draw = np.random.default_rng([self.seed, 55055])
        self.clock_error = (float(draw.uniform(-CLOCK_TOLERANCE, CLOCK_TOLERANCE))
                            if c.clock_error is None else float(c.clock_error))
        self._phase = float(draw.uniform(0.0, 1.0))   # of a period: where the chip's grid starts
        self.opr_mode = MODE_CONFIG                   # power-on (section 3.2)
        self._config_since = -math.inf                # when the last switch into CONFIG began
        self._grid_t0 = 0.0
        self._held: ImuSample | None = None
        self._held_n: int | None = None
        self._t_running: float | None = None          # since when the chip runs a non-CONFIG mode
        self.reboots = 0
        self.reads = 0

    # ---- the chip: operating mode, own clock, sample-and-hold ----------------------------------

    @property
    def fusion(self) -> bool:
        """The chip runs a fusion mode (range, bandwidth and rate fixed by the chip)."""
        return is_fusion(self.opr_mode)

    @property
    def range_in_force_g(self) -> float:
        """The accelerometer range the chip applies: 4 g in fusion, ACC_Config's otherwise."""
        return FUSION_RANGE_G if self.fusion else self.accel_range_g

    @property
    def bandwidth_in_force(self) -> float:
        """The accelerometer's filter bandwidth: 62.5 Hz in fusion, ACC_Config's otherwise."""
        return FUSION_LOWPASS_HZ if self.fusion else self.bandwidth_hz

    @property
    def nominal_rate(self) -> float:
        """Output updates per second, nominal: 100 Hz in fusion (table 3-14), twice the
        accelerometer bandwidth otherwise (the BMA280's data rate), 0 in CONFIG mode."""
        if self.opr_mode == MODE_CONFIG:
            return 0.0
        return FUSION_RATE if self.fusion else 2.0 * self.bandwidth_hz

    @property
    def update_period(self) -> float:
        """Seconds between the chip's output updates, on its own clock (inf in CONFIG mode)."""
        if self.opr_mode == MODE_CONFIG:
            return math.inf
        return 1.0 / (self.nominal_rate * (1.0 + self.clock_error))

    def write_acc_config(self, range_g: float, bandwidth_hz: float, t: float | None = None) -> bool:
        """ACC_Config (page 1, 0x08): range and bandwidth, taken in CONFIG mode only (section
        3.3.1: the only mode in which the writable registers change), and only once the switch
        into it is done (19 ms, table 3-6) when a write time t is given; False if not taken."""
        if range_g not in (2, 4, 8, 16) or bandwidth_hz not in ACC_BANDWIDTHS:
            raise SimInputError(f'ACC_Config {range_g:g} g / {bandwidth_hz:g} Hz is not in table 3-8')
        if not bandwidth_hz < INTERNAL_RATE / 2:
            raise SimInputError(f'bandwidth {bandwidth_hz:g} Hz: the model samples at {INTERNAL_RATE:g} Hz')
        if self.opr_mode != MODE_CONFIG or (t is not None and t < self._config_since + TO_CONFIG):
            return False
        self.accel_range_g, self.bandwidth_hz = float(range_g), float(bandwidth_hz)
        return True

    def _retune(self) -> None:
        """The filter follows the bandwidth in force after a mode change; its output continues
        from where it was (the new filter starts at its steady state for the last output)."""
        bw = self.bandwidth_in_force
        if bw == self._filter_hz:
            return
        self._filter_hz = bw
        self._sos = biquad.butter2_lowpass(bw, INTERNAL_RATE)
        self._zi_unit = biquad.steady_state(self._sos)[:, :, None]
        if self._zi is not None:
            self._zi = self._zi_unit * self._last[None, None, :]
        self._steady_lim = None

    def set_mode(self, mode: int, t: float) -> None:
        """An OPR_MODE write at true time t: outputs restart on a new grid (7 ms to leave CONFIG,
        table 3-6); CONFIG zeroes the outputs (section 3.3.1)."""
        was_config = self.opr_mode == MODE_CONFIG
        self.opr_mode = mode
        self._held, self._held_n = None, None
        if mode == MODE_CONFIG:
            if not was_config:
                self._config_since = t
            return
        self._retune()
        self._grid_t0 = t + 0.007 + self._phase * self.update_period
        if was_config and self._t_running is None:
            self._t_running = t

    def reboot(self, t: float) -> None:
        """The chip resets on its own (brown-out, ESD, its watchdog): CONFIG mode, power-on range,
        calibration lost (fault injection)."""
        self.opr_mode = MODE_CONFIG
        self.accel_range_g = FUSION_RANGE_G
        self.bandwidth_hz = FUSION_LOWPASS_HZ        # ACC_Config's power-on 0x0D (table 3-7)
        self._config_since = -math.inf               # a reset, not a switch: no 19 ms to wait
        self._held, self._held_n, self._t_running = None, None, None
        self.reboots += 1

    def update_index(self, t: float) -> int | None:
        """The index of the chip's latest output update at true time t (None: none yet)."""
        if self.opr_mode == MODE_CONFIG or t < self._grid_t0:
            return None
        return math.floor((t - self._grid_t0) / self.update_period + 1e-9)

    def update_time(self, n: int) -> float:
        """True time of the chip's n-th output update since its last mode change."""
        return self._grid_t0 + n * self.update_period

    def read(self, t: float, plant) -> ImuSample:
        """What a burst read of the data registers returns at true time t: the sample of the
        chip's latest update, held until the next one (t_us 0: the MCU stamps it); all zeros in
        CONFIG mode or before the first update."""
        self.reads += 1
        n = self.update_index(t)
        if n is None:
            return ZERO_SAMPLE
        if n != self._held_n:
            self._held = self.sample(self.update_time(n), plant, 0)
            self._held_n = n
        return self._held

    def calib(self, t: float) -> int:
        """CALIB_STAT (0x35) at true time t: sys|gyr|acc|mag, 2 bits each, rising with the time
        the chip has run a fusion mode (CALIB_SCHEDULE); 0 in CONFIG and non-fusion modes."""
        if not self.fusion or self._t_running is None:
            return 0
        run = t - self._t_running
        out = 0
        for shift, name in ((6, 'sys'), (4, 'gyr'), (2, 'acc'), (0, 'mag')):
            if name == 'mag' and self.opr_mode == MODE_IMU:
                continue                              # IMU mode runs no magnetometer
            level = sum(1 for after in CALIB_SCHEDULE[name] if after is not None and run >= after)
            out |= level << shift
        return out

    def _filtered(self, t: float, plant) -> tuple[np.ndarray, float]:
        """Run the internal 1 kHz chain up to t; (low-passed sensor-frame force, vibration level)."""
        dt = 1.0 / INTERNAL_RATE
        lim = self.range_in_force_g * STANDARD_GRAVITY
        if self._t_int is None:
            f0 = np.clip(plant.specific_force(np.array([t]))[0] @ self._R, -lim, lim)
            self._zi = biquad.steady_state(self._sos)[:, :, None] * f0[None, None, :]
            self._t_int = t
        n = int((t - self._t_int) / dt) + 1
        if n <= 0:
            return self._last, float(plant.vibration(np.array([t]))[0])
        t_last = self._t_int + dt * (n - 1)
        quiet = plant.quiet(self._t_int, t_last)
        if quiet and self._steady_lim == lim:
            # at rest (docked or landed, reel off) with the filter settled: the chain's output is
            # its constant input, as the 1 kHz loop would compute it to within 1e-9 m/s^2
            self._t_int = t_last + dt
            return self._last, 0.0
        self._steady_lim = None
        ts = self._t_int + dt * np.arange(n)
        self._t_int = ts[-1] + dt
        c = self.config
        vib = plant.vibration(ts)
        x = plant.specific_force(ts)
        x[:, 2] += vib * c.vibration_g * STANDARD_GRAVITY * np.sin(2 * math.pi * c.vibration_hz * ts)
        x = np.clip(x @ self._R, -lim, lim)           # the ADC clips before the digital filter
        if n > 16:
            y, self._zi = biquad.sosfilt(self._sos, x, axis=0, zi=self._zi)
            self._last = y[-1].copy()
        else:                                        # a few samples: the biquad by hand (fast)
            b0, b1, b2, _, a1, a2 = self._sos[0]
            z1, z2 = self._zi[0, 0].copy(), self._zi[0, 1].copy()
            for xi in x:
                yi = b0 * xi + z1
                z1 = b1 * xi - a1 * yi + z2
                z2 = b2 * xi - a2 * yi
            self._zi = np.stack([z1, z2])[None]
            self._last = yi
        if quiet:
            f_rest = x[-1]                # the constant input of a plant at rest
            steady = self._zi_unit * f_rest[None, None, :]
            if np.abs(self._last - f_rest).max() < SETTLED and np.abs(self._zi - steady).max() < SETTLED:
                self._zi, self._last, self._steady_lim = steady, f_rest.copy(), lim
        return self._last, float(vib[-1])

    def sample(self, t: float, plant, t_us: int) -> ImuSample:
        """The IMU frame for true time t (s), stamped t_us (MCU clock)."""
        c = self.config
        f, vib = self._filtered(t, plant)
        # one draw for the sample, in the order of separate draws (3 accel, vibration, then gyro
        # noise and vibration per axis): the same numbers, a sixth of the calls
        z = self._rng.standard_normal(10).tolist()
        # white noise grows with the square root of the bandwidth (a noise density, table 0-2):
        # config.accel_noise is at config.lowpass_hz
        sd = c.accel_noise * math.sqrt(self._filter_hz / c.lowpass_hz)
        fx, fy, fz = (f[0] + sd * z[0], f[1] + sd * z[1], f[2] + sd * z[2])
        fx += vib * 0.3 * c.vibration_g * STANDARD_GRAVITY * z[3]
        limit = self.range_in_force_g * STANDARD_GRAVITY
        sat = SatFlag.NONE
        raw = []
        for value, flag in ((fx, SatFlag.ACCEL_X), (fy, SatFlag.ACCEL_Y), (fz, SatFlag.ACCEL_Z)):
            if abs(value) >= limit:
                sat |= flag
                value = math.copysign(limit, value)
            raw.append(int(round(value * ACCEL_LSB_PER_MPS2)))
        gyro = []
        for k in (4, 6, 8):
            w = c.gyro_noise * z[k] + vib * 0.05 * z[k + 1]
            if abs(w) >= GYRO_RANGE:
                sat |= SatFlag.GYRO
                w = math.copysign(GYRO_RANGE, w)
            gyro.append(int(round(w * GYRO_LSB_PER_RADPS)))
        qw, qx, qy = self._quat
        if self.opr_mode == MODE_ACCONLY:      # gyro and fusion suspended (3.3.2.1): registers zero
            gyro, qw, qx, qy = [0, 0, 0], 0, 0, 0
            sat &= ~SatFlag.GYRO
        return ImuSample(t_us=t_us, qw=qw, qx=qx, qy=qy, qz=0, gx=gyro[0], gy=gyro[1], gz=gyro[2],
                         ax=raw[0], ay=raw[1], az=raw[2], sat=int(sat))

    def aux(self, t_us: int, t: float | None = None) -> ImuAux:
        """The slow IMU_AUX frame: magnetometer (noisy), temperature, CALIB_STAT at true time t
        (`calib`; t None: fully calibrated, 0xFF). Zeros in CONFIG mode, as the chip outputs."""
        c = self.config
        if self.opr_mode in (MODE_CONFIG, MODE_ACCONLY) and t is not None:   # ACCONLY: mag suspended
            return ImuAux(t_us=t_us, mx=0, my=0, mz=0, temperature_c=0, calib=0)
        m = [int(round((v + self._rng.normal(0.0, c.mag_noise_ut)) * MAG_LSB_PER_UT)) for v in c.mag_field]
        return ImuAux(t_us=t_us, mx=m[0], my=m[1], mz=m[2],
                      temperature_c=int(round(c.temperature_c)),
                      calib=0xFF if t is None else self.calib(t))
