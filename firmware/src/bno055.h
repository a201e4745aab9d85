// bno055.h -- the BNO055 9-DOF sensor over interrupt-driven Wire (TWI) at 0x28.
// Fusion mode NDOF, units m/s^2 (100 LSB), rad/s (900 LSB), quaternion 2^14 LSB, mag 16 LSB/uT.
#pragma once
#include <stdint.h>

struct ImuRaw {
  int16_t ax, ay, az, mx, my, mz, gx, gy, gz;
};

namespace bno055 {
bool begin(uint8_t range_g);                 // chip id check, units, accel range, NDOF
bool set_range(uint8_t range_g);             // CONFIG mode, page 1 ACC_Config, back to NDOF
bool read_motion(ImuRaw &raw);               // ACC, MAG, GYR in one 18-byte burst
bool read_quat(int16_t q[4]);                // w, x, y, z
bool read_aux(int8_t &temp_c, uint8_t &calib);
}
