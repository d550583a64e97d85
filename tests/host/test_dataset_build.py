"""Dataset building from a real BLF log (written with the ICD) and a reference CSV."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest
from seaskin_gateway.config_files import load_skin
from seaskin_gateway.core.errors import DataError
from seaskin_gateway.core.features import feature_map
from seaskin_gateway.core.icd import load_icd
from seaskin_host.cli import main
from seaskin_host.dataset.build import (
    BuildConfig,
    Reference,
    TaxelSeries,
    assemble_dataset,
    build_dataset,
    read_reference,
)
from seaskin_host.dataset.store import load_dataset
from seaskin_host.dataset.synthetic import synthetic_traces

NAMES = ("N1", "N2", "L", "R", "L'", "R'", "D")


def write_run(folder: Path, series: TaxelSeries, ref: Reference,
              drop: range = range(0)) -> None:
    """The taxel series as a BLF of TAXEL frames (through the ICD) and a reference CSV."""
    icd = load_icd()
    fm = feature_map(load_skin())
    counts = np.zeros((len(series.t), 8), np.int64)
    counts[:, list(fm.geometry.channels)] = np.round(series.taxel_v / icd.volts_per_count)
    folder.mkdir(parents=True, exist_ok=True)
    with can.BLFWriter(str(folder / "taxels.blf")) as w:
        for i, (t, c) in enumerate(zip(series.t.tolist(), counts.tolist(), strict=True)):
            frames = icd.encode_sample(0, i % 256, c)
            if i in drop:
                frames = frames[1:]  # an incomplete sample: dropped by the assembler
            for fid, data in frames:
                w.on_message_received(can.Message(timestamp=t, arbitration_id=fid, data=data,
                                                  is_extended_id=False))
    rows = np.column_stack([ref.t, ref.wrench[:, :3], np.zeros((len(ref.t), 2)),
                            ref.wrench[:, 3]])
    np.savetxt(folder / "reference.csv", rows, delimiter=",", header="t,fx,fy,fz,tx,ty,tz",
               comments="", fmt="%.6f")


def test_build_keeps_every_settled_load_with_its_baseline_removed(tmp_path) -> None:
    series, ref, loads = synthetic_traces(loads=6, seed=4)
    write_run(tmp_path / "run", series, ref)
    built = build_dataset(tmp_path / "run" / "taxels.blf", tmp_path / "run" / "reference.csv")
    ds = built.dataset
    assert ds.summary["loads_found"] == 6 and ds.summary["loads_kept"] == 6
    assert len(ds) == 6 * 40 and list(ds.trials) == list(range(6))
    for k in range(6):
        rows = ds.of_trials([k])
        assert np.allclose(rows.wrench.mean(axis=0), loads[k], atol=[0.02, 0.02, 0.04, 2e-4])
        # the per-load baseline (0.1 V offsets) is gone: what is left is the response
        assert np.abs(rows.taxel_v).max() < 0.09
        # hold samples come after the ramp has finished
        assert rows.t.min() > 0.6 + k * 3.6 + 0.5 and rows.t.max() < \
            0.6 + k * 3.6 + 3.0
    assert ds.summary["source"]["node"] == 0
    assert ds.summary["assembly"]["dropped"] == 0


def test_build_command_and_reasons(tmp_path, capsys) -> None:
    series, ref, _ = synthetic_traces(loads=4, seed=1)
    write_run(tmp_path / "run", series, ref, drop=range(2900, 2910))  # in load 1's hold
    assert main(["dataset", "build", "--taxels", str(tmp_path / "run" / "taxels.blf"),
                 "--reference", str(tmp_path / "run" / "reference.csv"),
                 "--out", str(tmp_path / "ds"), "--per-load", "20", "--plot"]) == 0
    out = capsys.readouterr().out
    ds = load_dataset(tmp_path / "ds")
    assert ds.summary["loads_kept"] == 3 and ds.summary["loads_dropped"] == 1
    assert list(ds.trials) == [0, 2, 3]
    assert len(ds) == 20 * 3
    assert ds.summary["assembly"]["dropped"] == 10
    assert "loads_kept" in out
    assert "dropped load at t=4." in out and "samples missing" in out
    assert (tmp_path / "ds" / "phases.png").stat().st_size > 10_000


def test_loads_that_never_settle_are_an_error() -> None:
    series, ref, _ = synthetic_traces(loads=3, creep_tau_s=4.0, creep_fraction=0.4)
    with pytest.raises(DataError, match="never settle"):
        assemble_dataset(series, ref, NAMES)
    # a looser criterion accepts them
    cfg = BuildConfig()
    from dataclasses import replace
    loose = replace(cfg, phases=replace(cfg.phases, settle_rate=0.5))
    _, summary = assemble_dataset(series, ref, NAMES, loose)
    assert summary["loads_kept"] == 3


def test_logs_that_do_not_overlap_are_an_error() -> None:
    series, ref, _ = synthetic_traces(loads=2)
    later = Reference(ref.t + 1000.0, ref.wrench, "ref.csv")
    with pytest.raises(DataError, match="do not overlap"):
        assemble_dataset(series, later, NAMES)


def test_reference_errors_name_file_and_column(tmp_path) -> None:
    p = tmp_path / "reference.csv"
    p.write_text("t,fx,fy,fz,tx,ty\n0,1,2,3,4,5\n")
    with pytest.raises(DataError, match=r"reference.csv: missing column\(s\) tz"):
        read_reference(p)
    p.write_text("t,fx,fy,fz,tx,ty,tz\n0,1,2,3,4,5,6\n0,1,2,3,4,5,6\n")
    with pytest.raises(DataError, match="line 3: time does not increase"):
        read_reference(p)
    with pytest.raises(DataError, match="not found"):
        read_reference(tmp_path / "nope.csv")


def test_gateway_baseline_agrees_with_the_per_load_one(tmp_path) -> None:
    series, ref, _ = synthetic_traces(loads=4, seed=6)
    write_run(tmp_path / "run", series, ref)
    args = (tmp_path / "run" / "taxels.blf", tmp_path / "run" / "reference.csv")
    trial = build_dataset(*args).dataset
    gw = build_dataset(*args, BuildConfig(baseline="gateway")).dataset
    assert gw.summary["baseline"].startswith("the gateway's")
    assert np.array_equal(gw.t, trial.t)
    # both remove the 0.1 V offsets; they differ by the slow creep left from the last load
    assert np.abs(gw.taxel_v - trial.taxel_v).max() < 2e-3
    assert np.abs(gw.taxel_v).max() < 0.09


def test_short_baselines_build_with_the_phase_options(tmp_path, capsys) -> None:
    """0.3 s between loads leaves less than recover_s + min_baseline_s + guard: every
    load is dropped with the defaults, the error says which options to change, and with
    them the same logs build."""
    series, ref, loads = synthetic_traces(loads=5, seed=2, rest_s=0.3)
    write_run(tmp_path / "run", series, ref)
    args = ["dataset", "build", "--taxels", str(tmp_path / "run" / "taxels.blf"),
            "--reference", str(tmp_path / "run" / "reference.csv"), "--out", str(tmp_path / "ds")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "5× less than 0.1 s unloaded before the ramp" in err and "--recover-s" in err
    assert len(err.strip().splitlines()) == 1
    assert main([*args, "--recover-s", "0.05", "--min-baseline-s", "0.05"]) == 0
    ds = load_dataset(tmp_path / "ds")
    assert ds.summary["loads_kept"] == 5 and len(ds) == 5 * 40
    for k in range(5):
        assert np.allclose(ds.of_trials([k]).wrench.mean(axis=0), loads[k],
                           atol=[0.02, 0.02, 0.04, 2e-4])
        assert np.abs(ds.of_trials([k]).taxel_v).max() < 0.09  # its own baseline removed


@pytest.mark.parametrize("option, value, words", [
    ("--recover-s", "-0.1", "recover_s (--recover-s) = -0.1: must be ≥ 0"),
    ("--min-hold-s", "0", "min_hold_s (--min-hold-s) = 0: must be > 0"),
    ("--settle-rate", "nan", "settle_rate (--settle-rate) = nan"),
    ("--min-baseline-s", "0.8", "min_baseline_s (0.8 s) is longer than baseline_s"),
])
def test_phase_options_are_checked(tmp_path, capsys, option, value, words) -> None:
    assert main(["dataset", "build", "--taxels", str(tmp_path / "none.blf"), "--reference",
                 str(tmp_path / "none.csv"), "--out", str(tmp_path / "ds"), option, value]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
