"""The MCU's framing against the ICD's own one-sample encoders and cantools."""

from __future__ import annotations

import cantools
import numpy as np
from seaskin_gateway.core.icd import default_dbc_path, load_icd
from seaskin_gateway.core.types import SkinError
from seaskin_sim.mcu.framing import FRAME_TIME_S, depth_frames, status_frames, taxel_frames


def test_vectorised_taxel_frames_match_encode_sample_and_cantools() -> None:
    icd = load_icd()
    db = cantools.database.load_file(str(default_dbc_path()))
    rng = np.random.default_rng(3)
    n = 64
    counts = rng.integers(-(2**23), 2**23, (n, 8))
    counts[0] = 2**23 - 1
    counts[1] = -(2**23)
    sat = rng.random((n, 8)) < 0.2
    seq = np.arange(250, 250 + n)  # wraps past 255
    for node in (0, 3):
        block = taxel_frames(icd, node, seq, counts, sat, np.arange(n) * 0.002, slot=node)
        assert len(block) == 4 * n
        for i in range(n):
            want = icd.encode_sample(node, int(seq[i]) & 0xFF, counts[i].tolist(),
                                     sat[i].tolist())
            for k in range(4):
                j = 4 * i + k
                assert (int(block.ids[j]), block.payload(j)) == want[k]
                assert block.ts[j] == i * 0.002 + (4 * node + k) * FRAME_TIME_S
        decoded = db.decode_message(int(block.ids[5]), block.payload(5), scaling=False)
        assert decoded["seq"] == (int(seq[1]) & 0xFF)
        assert decoded["ch2"] == counts[1, 2]


def test_status_and_depth_frames_decode() -> None:
    icd = load_icd()
    st = status_frames(icd, 1, [0.5], [1234], [500], [SkinError.BROWN_OUT])
    s = icd.decode_status(int(st.ids[0]), st.payload(0))
    assert (s.node, s.uptime_ms, s.sample_rate_hz, s.errors) == (1, 1234, 500,
                                                                 SkinError.BROWN_OUT)
    dp = depth_frames(icd, [0.0, 0.05], [255, 256], [1_107_000.0, 101_325.0], [4.0, 20.5],
                      [False, True])
    a, b = (icd.decode_depth(int(dp.ids[i]), dp.payload(i)) for i in range(2))
    assert (a.seq, a.pressure_pa, round(a.temperature_c, 2), a.sensor_fault) == (
        255, 1_107_000, 4.0, False)
    assert (b.seq, b.sensor_fault) == (0, True)
