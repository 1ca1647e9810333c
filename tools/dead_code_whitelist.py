"""Names the dead-code check (vulture, ``tools/check.py``) must not report: public API and data that is read
by name (``dataclasses.fields``, a wire schema, a decoded record) rather than by attribute access.

Never imported at run time; vulture reads it as code that uses these names. Add a name here only when it is
meant to be used from outside the repository or is read through ``fields()``; remove dead code instead.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from alphanav.bridge.client import ReceivedState
    from alphanav.bridge.schema import PublisherStats
    from alphanav.drivers.can.errors import ErrorFrame
    from alphanav.estimator.health import Health
    from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GyroErrors
    from tests.integration.daemon_helpers import Judgement

    def _names_in_use(
        r: ReceivedState, p: PublisherStats, e: ErrorFrame, a: AccelErrors, g: GyroErrors, aa: AngularAccelErrors,
        j: Judgement,
    ) -> tuple[object, ...]:  # fmt: skip
        """Type-checked, so a name renamed or removed fails mypy here instead of rotting."""
        return (
            # public API: the health bit set's zero, a subscriber's wall-clock receive time, the publisher's
            # queue high water (status schema), the fields of a decoded CAN error frame
            Health.OK, r.t_recv_unix, p.queue_high_water, e.protocol_location, e.transceiver,
            # sensor error models: datasheet fields converted to SI through dataclasses.fields()
            a.bias_mg, a.bias_random_walk_mps3_rthz, a.quantization_mps2, a.range_mps2, a.scale_factor_ppm,
            a.scale_factor_std_ppm, a.misalignment_mrad, a.misalignment_std_mrad,
            g.bias_dph, g.bias_turn_on_std_dph, g.bias_random_walk_dph_rthr, g.bias_gauss_markov_std_dph,
            g.quantization_dps, g.range_dps,
            aa.bias_turn_on_std_mradps2, aa.bias_random_walk_radps3_rthz, aa.bias_gauss_markov_std_mradps2,
            aa.quantization_radps2, aa.range_radps2,
            # a test helper's verdict: its fields are read in assertion messages (its repr)
            j.max_error_m, j.mean_error_m,
        )  # fmt: skip
