"""Runs of the estimator on car-figure8 with a constant gyro bias, shared by the gyro-bias tests and the bench.

The runs live in :mod:`alphanav.tools.bench.gyro_bias` (its docstring describes the data); this module keeps the
tests' import path.
"""

from __future__ import annotations

from alphanav.tools.bench.gyro_bias import BiasRun, errors_with_gyro_bias, run

__all__ = ["BiasRun", "errors_with_gyro_bias", "run"]
