"""Health flags of a navigation state, and the estimator's counters.

The flags are a bit set so that a subscriber can test them cheaply and the schema stays stable: a bit's meaning
never changes; new bits are only added.
"""

from __future__ import annotations

from enum import IntFlag


class Health(IntFlag):
    """What is true of the estimator at the time of a navigation state."""

    OK = 0
    # bit 0 (1 << 0) is retired: it was ALIGNING, which no state ever carried (none is emitted while aligning);
    # a retired bit is never given another meaning
    #: No position or velocity aiding for longer than ``dead_reckoning_after`` (1 s by default).
    DEAD_RECKONING = 1 << 1
    #: AAINS: no gyro sample for longer than ``gyro_timeout``; the angular rate is pure inertial.
    GYRO_TIMEOUT = 1 << 2
    #: An IMU source delivered nothing for longer than the daemon's ``pipeline.source_timeout_s`` (set by the
    #: daemon's pipeline, live and in replay: the estimator itself sees only the samples that do arrive).
    IMU_TIMEOUT = 1 << 3
    #: The latest gyro update was rejected by its innovation gate.
    GYRO_REJECTED = 1 << 4
    #: The latest GPS position update was rejected by its innovation gate.
    GPS_POSITION_REJECTED = 1 << 5
    #: The latest GPS velocity update was rejected by its innovation gate.
    GPS_VELOCITY_REJECTED = 1 << 6
    #: An epoch was integrated with a held (previous) value because one driving input was missing.
    INPUT_HELD = 1 << 7
    #: A sample was refused (out of time order, time jump, not finite) since the previous state.
    SAMPLE_REFUSED = 1 << 8
    #: The covariance needed repair (asymmetry, a negative or non-finite variance, a variance above its bound).
    COVARIANCE_FAULT = 1 << 9
    #: The position (and velocity) were reset to GPS after persistent gate rejections.
    GPS_RESET = 1 << 10
    #: An IMU axis reached its configured measurement range (clipping); the epoch's input is suspect.
    IMU_CLIPPING = 1 << 11
    #: A numerical fault (a non-finite or implausible value, see ``limits``) in the navigation solution; the
    #: estimator aligns again.
    NUMERICAL_FAULT = 1 << 12
    #: AAINS: the angular rate was reset to the gyro after persistent gyro gate rejections.
    GYRO_RESET = 1 << 13
    #: AAINS: the gyro innovations show a persistent bias (an angular-accelerometer bias changed); its
    #: uncertainty was raised so that the filter learns the new bias.
    ANGULAR_ACCEL_BIAS_RELEARN = 1 << 14
    #: The attitude (with velocity and position) was reset from the in-motion yaw filters after GPS velocity was
    #: rejected persistently (``realigns.attitude``).
    ATTITUDE_RESET = 1 << 15
    #: AAINS with the 18-state model: the attitude corrections show a gyro bias that model cannot hold (it assumes a
    #: bias-free gyro); select ``estimator.gyro_bias_states`` (21 states). Stays set while the bias is seen.
    GYRO_BIAS_UNMODELLED = 1 << 16
    #: Input of a source was lost before any check could see it, within the daemon's
    #: ``pipeline.input_dropped_hold_s`` (1 s) before this state: frames the kernel dropped because the socket's
    #: receive buffer was full (``kernel_overflow``: a CPU too slow for its bus), or samples the daemon's own queue
    #: dropped (``queue_dropped``). Set by the daemon's pipeline on live input; a replay reads a log and drops
    #: nothing. The state may rest on epochs held or lost (see also ``input_held``).
    INPUT_DROPPED = 1 << 17


def health_names(flags: int) -> list[str]:
    """The names of the flags set in ``flags``, lower case, in bit order."""
    return [f.name.lower() for f in Health if f.value and flags & f.value and f.name]
