"""The rejection reasons of the CAN driver: stable snake_case strings, published in health and status.

Each reason counts events per source in a :class:`drivers.base.RejectionCounter`. All reasons except
``sequence_gap`` discard data: one frame, or every frame of one epoch. ``sequence_gap`` only records that epochs
were lost before an accepted one (their number is in the health report's ``lost_epochs``).
"""

from __future__ import annotations

#: reason -> what it means (docs/can.md's table is this one).
REASONS: dict[str, str] = {
    "error_frame": "an error frame (its controller/bus state is decoded into the health report)",
    "remote_frame": "a remote (RTR) frame: it carries no data",
    "unknown_id": "an identifier the signal map does not use",
    "id_type_mismatch": "a mapped identifier, but standard where the DBC says extended (or the reverse)",
    "fd_mismatch": "a CAN FD frame for a classic message (or the reverse)",
    "bad_length": "a data length other than the DBC's for this identifier",
    "out_of_range": "a value outside the DBC's declared [minimum, maximum] (rejects the whole epoch)",
    "not_finite": "a float signal that is NaN or infinite (rejects the whole epoch)",
    "bad_status": "a status signal with a rejecting bit set (rejects the whole epoch)",
    "duplicate": "a frame of an epoch already received (same counter and message)",
    "out_of_order": "a frame older than the current epoch (its counter is behind)",
    "sequence_gap": "epochs were lost before this one (counted; the new epoch is accepted)",
    "incomplete_epoch": "an epoch that lacks a message when the next epoch completes or a third begins, when it times"
    " out (epoch_timeout_s), when the bus is reopened, or when the source ends",
    "time_backwards": "an epoch whose sensor time does not advance",
    "time_jump": "an epoch whose sensor time runs ahead of the receive time by more than max_time_jump_s",
    "no_fix": "a GPS fix whose fix type is below min_fix_type",
    "bad_accuracy": "a GPS fix with a non-positive position or velocity accuracy",
    "internal_error": "a frame the decoder failed on unexpectedly (a bug: the frame is dropped, counted)",
}

#: Reasons that discard no data.
NON_DISCARDING = frozenset({"sequence_gap"})
