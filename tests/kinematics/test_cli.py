"""``seaskin-host kinematics estimate`` through the real console script."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from seaskin_host.kinematics import simulate as sim
from seaskin_host.kinematics import so3
from support import script


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([script("seaskin-host"), "kinematics", *args], capture_output=True,
                          text=True, timeout=120)


def _quats(r: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(r).as_quat()
    return np.column_stack([xyzw[:, 3], xyzw[:, :3]])


@pytest.fixture(scope="module")
def dataset() -> sim.Dataset:
    return sim.simulate(np.random.default_rng(11), n=800, noise_max_deg=2.0)


def _axes_error(out: dict[str, object], d: sim.Dataset) -> float:
    axes = np.array(out["axes"])
    return float(np.degrees(so3.angle_between_axes(axes, d.axes)).max())


def test_npz_json_is_one_object_with_the_axes(tmp_path: Path, dataset: sim.Dataset) -> None:
    path = tmp_path / "joint.npz"
    np.savez(path, F=dataset.rotations)
    angles = tmp_path / "angles.csv"
    p = _run("estimate", "--input", str(path), "--dof", "2", "--json", "--angles", str(angles))
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)  # exactly one JSON document, nothing else on stdout
    assert out["method"] == "fast"
    assert isinstance(out["seconds"], float)
    assert _axes_error(out, dataset) < 1.0
    table = np.loadtxt(angles, delimiter=",", skiprows=1)
    assert table.shape == (len(dataset.rotations), 2)


def test_gtmkc_method_and_human_output(tmp_path: Path, dataset: sim.Dataset) -> None:
    path = tmp_path / "joint.npz"
    np.savez(path, F=dataset.rotations)
    p = _run("estimate", "--input", str(path), "--dof", "2", "--method", "gtm-kc", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["method"] == "gtm-kc"
    assert _axes_error(out, dataset) < 6.0
    text = _run("estimate", "--input", str(path), "--dof", "2")
    assert text.returncode == 0
    assert "w1 = [" in text.stdout and "w2 = [" in text.stdout


def test_csv_relative_and_proximal_distal(tmp_path: Path, dataset: sim.Dataset) -> None:
    rel = tmp_path / "rel.csv"
    np.savetxt(rel, _quats(dataset.rotations), delimiter=",", header="qw,qx,qy,qz",
               comments="")
    p = _run("estimate", "--input", str(rel), "--dof", "2", "--json")
    assert p.returncode == 0, p.stderr
    assert _axes_error(json.loads(p.stdout), dataset) < 1.0
    # World-frame orientations: a moving proximal body, the distal one through the joint.
    rng = np.random.default_rng(12)
    prox = so3.exp(rng.normal(size=(len(dataset.rotations), 3)))
    dist = prox @ dataset.rotations
    both = tmp_path / "pd.csv"
    header = "p_qw,p_qx,p_qy,p_qz,d_qw,d_qx,d_qy,d_qz"
    np.savetxt(both, np.hstack([_quats(prox), _quats(dist)]), delimiter=",", header=header,
               comments="")
    p = _run("estimate", "--input", str(both), "--dof", "2", "--json", "--zero-pose", "none")
    assert p.returncode == 0, p.stderr
    assert _axes_error(json.loads(p.stdout), dataset) < 1.0


def _error_line(p: subprocess.CompletedProcess[str]) -> str:
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    return lines[0]


def test_not_a_rotation(tmp_path: Path, dataset: sim.Dataset) -> None:
    f = dataset.rotations.copy()
    f[17] *= 1.1
    path = tmp_path / "bad.npz"
    np.savez(path, F=f)
    line = _error_line(_run("estimate", "--input", str(path), "--dof", "2"))
    assert "sample 17 is not a rotation matrix" in line


def test_too_few_samples(tmp_path: Path, dataset: sim.Dataset) -> None:
    path = tmp_path / "few.npz"
    np.savez(path, F=dataset.rotations[:5])
    line = _error_line(_run("estimate", "--input", str(path), "--dof", "2"))
    assert "too few" in line and "5 samples" in line


@pytest.mark.parametrize(("method", "limits", "axis"),
                         [("fast", {"l1_deg": 0.5}, "axis 1"),
                          ("gtm-kc", {"l2_deg": 1.0}, "axis 2")])
def test_degenerate_motion_names_the_axis(tmp_path: Path, method: str,
                                          limits: dict[str, float], axis: str) -> None:
    d = sim.simulate(np.random.default_rng(13), n=600, **limits)
    path = tmp_path / "flat.npz"
    np.savez(path, F=d.rotations)
    line = _error_line(_run("estimate", "--input", str(path), "--dof", "2", "--method",
                            method, "--grid", "12"))
    assert "degenerate motion" in line and axis in line and "barely moved" in line


def _in_process_error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    """The same CLI path (argument parsing, run_cli's error printing) without a process."""
    from seaskin_host.cli import main

    code = main(["kinematics", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    return err[0]


def test_bad_files_and_columns(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def error(path: Path) -> str:
        return _in_process_error(capsys, "estimate", "--input", str(path), "--dof", "1")

    assert "no such file" in error(tmp_path / "nope.npz")
    npz = tmp_path / "other.npz"
    np.savez(npz, R=np.eye(3)[None].repeat(20, 0))
    assert "no array 'F'" in error(npz)
    cols = tmp_path / "cols.csv"
    cols.write_text("w,x,y,z\n1,0,0,0\n")
    assert "needs columns" in error(cols)
    text = tmp_path / "text.csv"
    text.write_text("qw,qx,qy,qz\n1,0,0,zero\n")
    line = error(text)
    assert "line 2" in line and "'zero' is not a number" in line
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    assert "not a readable .npz" in error(junk)
    unit = tmp_path / "scaled.csv"
    unit.write_text("qw,qx,qy,qz\n" + "2,0,0,0\n" * 12)
    assert "not a unit quaternion" in error(unit)
    other = tmp_path / "x.txt"
    other.write_text("1")
    assert "unknown format" in error(other)
