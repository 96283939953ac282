"""Exports: the linear model as .mat and JSON, loaded back in scipy (and python-control),
with the accelerometer's outputs at the IMU lever arm."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from scipy import signal
from scipy.io import loadmat

from hil.cli import main
from hil.reports.linear_export import load_lti
from tests.linear_cases import CONFIGS

CANARD = CONFIGS / "canard-controlled.toml"
LEVER = (0.3, 0.0, -0.02)  # m from the CG, body axes: ahead of it and a little above


def _rocket_with_imu(tmp_path):
    text = CANARD.read_text().replace(
        '"motors/rh-k600.eng"', f'"{(CONFIGS / "motors" / "rh-k600.eng").as_posix()}"'
    )
    text += f"\n[sensors.imu]\nlever_arm_m = [{LEVER[0]}, {LEVER[1]}, {LEVER[2]}]\n"
    path = tmp_path / "imu.toml"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export")
    config = _rocket_with_imu(tmp)
    mat = tmp / "model.mat"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["linearize", config, "--t", "8", "--export", str(mat), "--json"]) == 0
    return mat, json.loads(buf.getvalue())


def test_mat_loads_in_scipy_and_reproduces_the_json_poles(exported):
    mat, rep = exported
    m = loadmat(mat, squeeze_me=True)  # scipy alone, not the project's loader
    assert np.array_equal(m["A"], np.array(rep["A"]))
    eig = np.linalg.eigvals(m["A"])
    for mode in rep["modes"]:  # every reported mode is an eigenvalue of the loaded A
        lam = complex(*mode["eigenvalue"])
        assert np.min(np.abs(eig - lam)) <= 1e-9 * max(abs(lam), 1e-6), mode["name"]
    # and every channel's poles are eigenvalues of its block of the loaded A
    lat = [1, 3, 5, 6, 8]
    sub = np.linalg.eigvals(m["A"][np.ix_(lat, lat)])
    for re_, im in rep["transfer_functions"]["psi/dr"]["poles"]:
        assert np.min(np.abs(sub - complex(re_, im))) < 1e-8 * np.max(np.abs(sub))
    # the exported eigenvectors are eigenvectors: A v = lambda v
    v, lam = m["eigenvectors"], m["eigenvalues"]
    assert np.allclose(m["A"] @ v, v * lam, atol=1e-9 * np.abs(m["A"]).max())
    # the reference state with its rates (q0 enters A through the kinematic terms)
    assert list(m["reference_state_names"][10:]) == ["p", "q", "r"]
    assert np.allclose(m["reference_rates"], rep["reference"]["rates_rad_s"])
    assert rep["reference"]["state"] == pytest.approx(list(m["reference_state"]))


def test_discrete_model_is_scipys_zoh_and_loads_as_a_discrete_system(exported):
    mat, rep = exported
    m = loadmat(mat, squeeze_me=True)
    dt = float(m["dt"])
    assert dt == pytest.approx(1.0 / 50.0) and rep["discrete"]["dt_s"] == dt
    ad, bd, *_ = signal.cont2discrete((m["A"], m["B"], m["C"], m["D"]), dt, method="zoh")
    assert np.allclose(m["Ad"], ad, rtol=1e-9, atol=1e-12)
    assert np.allclose(m["Bd"], bd, rtol=1e-9, atol=1e-9)
    sys_d = load_lti(str(mat), discrete=True)
    assert sys_d.dt == dt
    # poles of the sampled model: e^(lambda dt) for the continuous ones
    zd = np.sort_complex(np.linalg.eigvals(sys_d.A))
    want = np.sort_complex(np.exp(np.linalg.eigvals(m["A"]) * dt))
    assert np.allclose(zd, want, atol=1e-9)


def test_accelerometer_outputs_at_the_lever_arm(exported):
    # a = F/m + w' x r + w x (w x r): for a fin input only F/m and w' move at once, so
    # D[a_z, de] = Z_de - r_x M_de + r_y L_de... = B[w] + (w' x r)_z with
    # (w' x r)_z = p' r_y - q' r_x, and D[a_y, dr] = B[v] + r' r_x - p' r_z;
    # n_z = -a_z / g0
    mat, rep = exported
    m = loadmat(mat, squeeze_me=True)
    names = list(m["output_names"])
    b = np.array(rep["B"])
    de, dr = rep["input_names"].index("de"), rep["input_names"].index("dr")
    rx, ry, rz = LEVER
    d = m["D"]
    az = b[2, de] + (b[3, de] * ry - b[4, de] * rx)
    assert d[names.index("a_z"), de] == pytest.approx(az, rel=2e-3)
    ay = b[1, dr] + (b[5, dr] * rx - b[3, dr] * rz)
    assert d[names.index("a_y"), dr] == pytest.approx(ay, rel=2e-3)
    assert d[names.index("n_z"), de] == pytest.approx(-az / 9.80665, rel=2e-3)
    # the same for the state: a heave perturbation dw reads Z_w dw - r_x M_w dw
    a = np.array(rep["A"])
    c = m["C"]
    assert c[names.index("a_z"), 2] == pytest.approx(a[2, 2] - rx * a[4, 2], rel=2e-3)
    # and the channel outputs are the rows the transfer functions use (q: the dq state)
    assert list(c[names.index("q")]) == [0.0] * 4 + [1.0] + [0.0] * 7
    assert rep["output_names"] == names and np.allclose(rep["C"], c)


def test_python_control_loads_the_same_poles(exported):
    control = pytest.importorskip("control")
    mat, _ = exported
    sys_c = load_lti(str(mat), library="control")
    assert isinstance(sys_c, control.StateSpace)
    poles = np.sort_complex(sys_c.poles())
    m = loadmat(mat, squeeze_me=True)
    assert np.allclose(poles, np.sort_complex(np.linalg.eigvals(m["A"])), atol=1e-9)


def test_schedule_exports_every_breakpoints_a_and_b(tmp_path, capsys):
    out = tmp_path / "s"
    mat = tmp_path / "sched.mat"
    assert (
        main(["schedule", str(CANARD), "--out", str(out), "--every", "8", "--export", str(mat)])
        == 0
    )
    m = loadmat(mat, squeeze_me=True)
    doc = json.loads((out / "schedule.json").read_text())
    n = len(doc["points"])
    assert m["A"].shape == (n, 12, 12) and m["Bd"].shape == (n, 12, 3)
    for i, p in enumerate(doc["points"]):
        assert np.array_equal(np.array(p["A"]), m["A"][i])
        assert p["discrete"]["dt_s"] == pytest.approx(0.02)
    assert main(["schedule", str(CANARD), "--out", str(out), "--export", "x.csv"]) == 2


def test_fin_mixing_is_reported_and_exported(exported):
    # the canards sit at roll 0, 90, 180, 270 deg: delta_k = da - de cos(phi_k) -
    # dr sin(phi_k) gives, by hand, rows (de, da, dr) of
    mat, rep = exported
    want = [[-1.0, 1.0, 0.0], [0.0, 1.0, -1.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]]
    mix = rep["fin_mixing"]
    assert mix["fin_set"] == "canards" and mix["fin_roll_deg"] == [0.0, 90.0, 180.0, 270.0]
    assert mix["matrix"] == want
    assert np.array_equal(loadmat(mat, squeeze_me=True)["mixing"], np.array(want))
