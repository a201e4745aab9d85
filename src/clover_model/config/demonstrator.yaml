# CLOVER laboratory demonstrator: the paper's Table_proto and Table_theraband, SI units.
#
# Convention (the paper's): every value is PER DYAD. The robot has three dyads and three
# TheraBand strips, one strip per dyad, so the masses below are one third of the robot
# (m1 and m5 are "one third of the actual part"; m1+..+m5 = 25.1 g = 75.3 g / 3) and the
# band energy E_P is that of one strip. Whole-robot mass and energies are 3x these; the
# efficiency, take-off velocity and times are the same for one dyad and for the robot.

# geometry [m]
a: 6.82e-2        # leg length
c: 5.50e-2        # fixed leg separation distance
l0: 8.50e-2       # band natural (undistorted) length
p: 0.70e-2        # knee offset along the leg axis (h = 2 a sin(theta) + 2 p)
q: 0.50e-2        # knee offset across the leg (anchorage point of the band)

# environment
g: 9.81           # gravitational acceleration [m/s^2]

# inertia, per dyad
I1: 6.28e-7       # mass moment of inertia, lower leg [kg m^2]
I2: 6.28e-7       # mass moment of inertia, upper leg [kg m^2]

# masses, per dyad [kg], bottom to top
m1: 2.70e-3       # foot (one third of the part); static until take-off
m2: 1.60e-3       # lower leg
m3: 3.10e-3       # knee
m4: 1.60e-3       # upper leg
m5: 16.10e-3      # head / upper body (one third of the part)

# TheraBand strip, Mooney-Rivlin fit (Table_theraband), one strip per dyad
A0: 7.0e-6        # cross-section [m^2] (7 mm^2)
C1: 68.88e+3      # Mooney-Rivlin C1 [Pa]
C2: 73.61e+3      # Mooney-Rivlin C2 [Pa]

# damping and initial condition
mu_c: 16.811e-3   # Coulomb friction torque coefficient [N m], identified from the 592 ms flight
theta0: 0.066     # initial (squat) leg angle [rad], 3.8 deg
