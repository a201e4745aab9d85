"""Firmware in the loop: the robot's AVR firmware ELF run in simavr against the virtual plant.

`shim` builds and loads the small C host shim over libsimavr (ctypes), `bno055` is the sensor's
register model answering the firmware's I2C transactions, `server` couples both to the same
Plant and IMU model the Python virtual robot uses and serves the firmware's UART on a pty.
"""
