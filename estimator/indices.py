"""Named slices of the 18-state error vector of eq. 10 and of its 21-state extension with the gyro bias (AAINS on
real hardware). Never index the error state with bare numbers."""

from __future__ import annotations

#: Position error, m, NED.
DP = slice(0, 3)
#: Velocity error, m/s, NED.
DV = slice(3, 6)
#: Attitude error eps_n, rad, NED (see the package docstring for its sign).
EPS = slice(6, 9)
#: Angular-rate error, rad/s, body (in TINS: the gyro bias error).
DOMEGA = slice(9, 12)
#: Accelerometer bias error, m/s^2, body.
BA = slice(12, 15)
#: Angular-accelerometer bias error, rad/s^2, body.
BALPHA = slice(15, 18)

#: AAINS with ``gyro_bias_states``: the gyro bias error, rad/s, body, ``b_g_est - b_g_true`` where the gyro reads
#: ``omega_measured = omega_true + b_g_true + noise``. The 18 states above keep their places.
BG = slice(18, 21)

#: The paper's error state (eq. 10).
N_STATES = 18
#: The error state extended with the gyro bias (AAINS, ``EstimatorConfig.gyro_bias_states``).
N_STATES_GYRO_BIAS = 21

#: Block names in order, as used in schemas and reports.
BLOCKS: dict[str, slice] = {
    "dp_n": DP,
    "dv_n": DV,
    "eps_n": EPS,
    "domega_b": DOMEGA,
    "b_a": BA,
    "b_alpha": BALPHA,
}

#: The 21-state layout's block names in order.
BLOCKS_GYRO_BIAS: dict[str, slice] = {**BLOCKS, "b_g": BG}
