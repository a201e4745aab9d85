"""Jump detector, live analysis node and offline analyzer for CLOVER IMU recordings."""
