"""Raw-unit scalings of the BNO055 (datasheet BST-BNO055-DS000-14) used on the wire."""

ACCEL_LSB_PER_MPS2 = 100.0   # accelerometer, linear acceleration, gravity: 1 m/s^2 = 100 LSB
GYRO_LSB_PER_RADPS = 900.0   # gyroscope: 1 rad/s = 900 LSB
QUAT_LSB_PER_UNIT = 16384.0  # quaternion: 1 = 2^14 LSB
MAG_LSB_PER_UT = 16.0        # magnetometer: 1 uT = 16 LSB
TESLA_PER_UT = 1e-6
STANDARD_GRAVITY = 9.80665   # m/s^2, for g-unit ranges (REP 103 units are SI)

INT16_MIN, INT16_MAX = -32768, 32767


def to_raw(value: float, lsb_per_unit: float) -> int:
    """Quantize an SI value to the nearest raw count, saturating at the int16 range."""
    raw = round(value * lsb_per_unit)
    return max(INT16_MIN, min(INT16_MAX, raw))
