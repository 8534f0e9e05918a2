"""NPS AUV II data: the single source of the vehicle's numbers.

Sources: Healey & Lienard (1993), IEEE J. Oceanic Eng. 18(3), and Fossen (1994),
"Guidance and control of ocean vehicles" (the public MSS toolbox ``npsauv.m``
carries the same values). The paper cites these but prints no numbers.

Primed (non-dimensional) coefficients are made dimensional by
``primed * (rho / 2) * L**k * U**j``; ``SCALING`` lists (k, j) per coefficient.
"""

LENGTH = 5.3  # m, vehicle length L
WEIGHT = 53_400.0  # N, W (= buoyancy B: neutrally buoyant)
MASS = 5454.54  # kg
IZ = 13_587.0  # kg m^2, yaw moment of inertia
IY = 13_587.0  # kg m^2, pitch moment of inertia
ZG = 0.061  # m, BG_z: vertical distance between centres of gravity and buoyancy
RHO = 1000.0  # kg/m^3, water density used by the data set
DESIGN_SPEED = 1.8288  # m/s, 6 ft/s cruise speed
FIN_LIMIT = 0.349  # rad, +-20 deg rudder and stern-plane travel
FIN_RATE_LIMIT = 0.52  # rad/s, 30 deg/s: a common AUV fin-servo slew rate (design note fin-limited-design.md)
# s, fin lag T_delta of Fossen's REMUS 100 model (PythonVehicleSimulator remus100.py, recent versions;
# early versions had 1.0 s)
FIN_TIME_CONSTANT = 0.1

STEERING = {
    "Yv_dot": -5.5e-2,
    "Yr_dot": 1.2e-3,
    "Nv_dot": 1.2e-3,
    "Nr_dot": -3.4e-3,
    "Yv": -1.0e-1,
    "Yr": 3.0e-2,
    "Nv": -7.4e-3,
    "Nr": -1.6e-2,
    "Y_dr": 2.7e-2,
    "N_dr": -1.3e-2,
}

DIVING = {
    "Mq_dot": -1.7e-2,
    "Mw_dot": -6.8e-3,
    "Mq": -6.8e-2,
    "Mw": 1.0e-1,
    "M_ds": -4.1e-2,
    "Zw_dot": -2.4e-1,
    "Zq_dot": -6.8e-3,
    "Zw": -3.0e-1,
    "Zq": -1.4e-1,
    "Z_ds": -7.3e-2,
}

# (k, j): dimensional = primed * rho/2 * L**k * U**j
SCALING = {
    "Yv": (2, 1), "Zw": (2, 1),
    "Y_dr": (2, 2), "Z_ds": (2, 2),
    "Yv_dot": (3, 0), "Zw_dot": (3, 0),
    "Yr": (3, 1), "Nv": (3, 1), "Zq": (3, 1), "Mw": (3, 1),
    "N_dr": (3, 2), "M_ds": (3, 2),
    "Yr_dot": (4, 0), "Nv_dot": (4, 0), "Zq_dot": (4, 0), "Mw_dot": (4, 0),
    "Nr": (4, 1), "Mq": (4, 1),
    "Nr_dot": (5, 0), "Mq_dot": (5, 0),
}

HYDRODYNAMIC_COEFFICIENTS = tuple(STEERING) + tuple(DIVING)
