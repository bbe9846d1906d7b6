"""The inertial tracker's IMU samples, queued between reads, through VQF in one batch.

A game frame (60 Hz) brings one or two IMU samples (100 Hz); per sample the tracker paid
VQF's Python call, a quaternion array and four row writes into its buffer, more than VQF's
C++ update itself (~1 us). The tracker queues the admitted samples and runs them here when
anything reads the orientation or the buffer (the next robot sample, a state published on
IMU samples, a gap, a restart): one ``updateBatch`` (the same numbers as one update at a
time, bit for bit) and one block write per field.
"""
from __future__ import annotations

import numpy as np

from tracking.inertial.buffer import SampleBuffer
from tracking.inertial.orientation import OrientationFilter
from tracking.inertial.rest import BiasDrift


def process_imu(queue: list[tuple], orientation: OrientationFilter, drift: BiasDrift, buf: SampleBuffer) -> np.ndarray:
    """Run queued samples (t s, gyr (3,) rad/s, acc (3,) m/s^2, dt s since the previous one or
    None, missed: samples missed before it) through the orientation filter, a missed
    sample's rotation integrated with the next sample's values (the filter steps a fixed
    period per update); the bias drift C per sample with its quaternion and bias (when the
    drift is active); gyr, acc, quaternion and C into ``buf``. Returns the newest quaternion
    (4,) [w, x, y, z], S to I."""
    rows = buf.append_rows([x[0] for x in queue])
    data = buf.data
    # the readings straight into their rows; VQF reads them there (contiguous rows of a
    # C-ordered array: no copy on either side)
    gyr, acc = data["gyr"][rows], data["acc"][rows]
    gyr[:] = [x[1] for x in queue]
    acc[:] = [x[2] for x in queue]
    if any([x[4] for x in queue]):
        repeat = [x[4] + 1 for x in queue]
        quats, bias = orientation.update_batch(np.repeat(gyr, repeat, axis=0), np.repeat(acc, repeat, axis=0))
        last = np.cumsum(repeat) - 1  # each sample's own update comes after its missed ones
        quats, bias = quats[last], bias[last]
    else:
        quats, bias = orientation.update_batch(gyr, acc)
    if drift.active:
        values = [drift.value if x[3] is None else drift.update(x[3], q, b) for x, q, b in zip(queue, quats, bias)]
    else:
        values = drift.value
    data["quat"][rows] = quats
    data["drift"][rows] = values
    return quats[-1]
