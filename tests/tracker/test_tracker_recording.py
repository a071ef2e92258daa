"""The tracker on a real scanner's recording (kept outside the repository, no ground truth).

All 1265 scans (512 beams, 10 Hz, NaN where the scanner had no reading) must go
through without any problem other than the NaN ranges, and the number of
confirmed tracks must stay plausible for a few people walking past a
stationary scanner. Speed is a benchmark figure (benchmarks/tracker.py), not
asserted here.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import LEG_TRACKER_DEMO

from itasc_people_tracker.tracker import PeopleTracker, TrackerConfig


@pytest.mark.parametrize("method", ["jpdaf", "sjpdaf"])
def test_real_recording(method):
    if not LEG_TRACKER_DEMO.exists():
        pytest.skip(f"{LEG_TRACKER_DEMO} not found (set ITASC_SHARED_DIR)")
    from rosbags.highlevel import AnyReader

    trk = PeopleTracker(TrackerConfig(method=method))
    n_confirmed, stamps, seen_ids = [], [], set()
    with AnyReader([LEG_TRACKER_DEMO]) as reader:
        for con, _, raw in reader.messages():
            m = reader.deserialize(raw, con.msgtype)
            stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            out = trk.step(stamp, np.asarray(m.ranges, dtype=float), m.angle_min, m.angle_increment,
                           m.range_min, m.range_max, m.angle_max)
            assert out.processed, out.warnings
            assert all(w.startswith("unusable ranges") for w in out.warnings), out.warnings
            assert out.stamp == stamp
            stamps.append(stamp)
            n_confirmed.append(len(out.tracks))
            for t in out.tracks:
                seen_ids.add(t.track_id)
                assert np.all(np.isfinite(t.position)) and np.all(np.isfinite(t.position_covariance))
                assert np.hypot(*t.position) < m.range_max + 1.0
    n = np.array(n_confirmed)
    assert len(stamps) == 1265
    assert 1 <= np.median(n) <= 5 and n.max() <= 10
    assert np.mean(n > 0) > 0.8  # people are around nearly all the time
    assert len(seen_ids) > 5
