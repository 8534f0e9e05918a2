"""The numbers the paper prints, and the readings this project adds where it is silent (README).

Section 3.2.4 (benchmark) and section 6 (AUV). Where the paper is silent the
value carries its source in the comment; everything else quotes the paper.
"""
import math

# Section 3.2.4: third-order benchmark
SURFACE_BENCHMARK = (1.0, 0.96, 0.2)  # S, "obtained using LQR"
K1_BENCHMARK = 2.0  # signDO gain on the benchmark (the AUV value is K1 = 1)

# Section 6: sliding surfaces of the AUV planes
SURFACE_Y = (0.017, 0.082, 0.051)  # S_y, steering [v r psi]
SURFACE_Z = (0.016, 0.065, 0.039)  # S_z, diving [q theta z], z positive up

# Observer gains (section 6) and K of eq. (16), never printed: the UDE law (26)
# is derived with K2 = K, so K = 5.
K = 5.0
K1 = 1.0  # signDO, eq. (21)
K2 = 5.0  # UDE, eq. (26)
K3 = 0.2  # STA, eq. (31)
K4 = 5.0  # STA, eq. (31)
TAU = 0.1  # s, UDE low-pass filter time constant, eq. (24)

# Disturbance profiles d = bias + amplitude * sin(omega t + phase), eqs. (49)-(51)
# and the benchmark's disturbances of section 3.2.4.
PROFILES = {
    "slow": (0.0, 1.0, 0.2, 0.0),  # eq. (49): sin(0.2 t)
    "fast1": (0.0, 2.5, 1.0, math.pi / 2),  # eq. (50): 2.5 sin(t + pi/2)
    "fast2": (2.0, 5.0, 1.8, -math.pi / 2),  # eq. (51): 2 + 5 sin(1.8 t - pi/2)
    "benchmark_fast": (0.0, 5.0, 1.2, 0.0),  # section 3.2.4: 5 sin(1.2 t)
}
