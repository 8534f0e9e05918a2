"""The paper's controller numbers: sliding surfaces and observer gains, and the readings this project adds
where it is silent (docs/readings.md).

Section 3.2.4 (benchmark) and section 6 (AUV). Where the paper is silent the
value carries its source in the comment; everything else quotes the paper. They are
the controller FMUs' defaults and the values the scenario table binds.
"""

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
