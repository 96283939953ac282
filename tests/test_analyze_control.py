"""`analyze` reports the control derivatives of each movable fin set alone, by name."""

from __future__ import annotations

import json
import math

import pytest

from hil.cli import main
from hil.config.configs_path import configs_dir

CANARD = str(configs_dir() / "canard-controlled.toml")


def _canard_by_hand(mach: float, x_cg: float) -> tuple[float, float]:
    """(CN_delta_e, Cm_delta_e) of the canard set of canard-controlled.toml, from the
    Barrowman fin formulas with the errata applied (no code of the package used).

    Canards: N = 4, c_r 0.060, c_t 0.035, s 0.045, sweep length 0.020, root LE at 0.42 m,
    all-moving (tau = 1), body d 0.080 so r_t 0.040, S = pi d^2/4.
      A_f = s (c_r + c_t)/2 (31); AR = 2 s^2 / A_f (33);
      mid-chord sweep tan G_c = (sweep + c_t/2 - c_r/2)/s;
      (C_N_alpha)_1 = 2 pi AR (A_f/S) / (2 + sqrt(4 + (beta AR / cos G_c)^2)) (errata 7a);
      K_T(B) = 1 + r_t/(s + r_t) (37);
      C_N_delta_e = tau K_T(B) (N/2) (C_N_alpha)_1 (81, with the interference of 38);
      X_C = X_LE + x_qc, x_qc from (44) with tan L_LE = sweep/s;
      C_m_delta_e = -C_N_delta_e (X_C - X_cg)/d (89): X_C < X_cg, so positive (nose up).
    """
    cr, ct, s, sweep, n, d, x_le = 0.060, 0.035, 0.045, 0.020, 4, 0.080, 0.42
    ref = math.pi * d * d / 4.0
    rt = d / 2.0
    area = s * (cr + ct) / 2.0
    ar = 2.0 * s * s / area
    tan_mid = (sweep + ct / 2.0 - cr / 2.0) / s
    cos_mid = 1.0 / math.sqrt(1.0 + tan_mid**2)
    beta = math.sqrt(1.0 - mach * mach)
    cna1 = 2.0 * math.pi * ar * (area / ref) / (2.0 + math.sqrt(4.0 + (beta * ar / cos_mid) ** 2))
    k_tb = 1.0 + rt / (s + rt)
    cn_de = k_tb * n / 2.0 * cna1
    m = (ct - cr) / s
    x_qc = (
        (sweep / s) * (cr * s * s / 2.0 + m * s**3 / 3.0)
        + 0.25 * (cr * cr * s + cr * m * s * s + m * m * s**3 / 3.0)
    ) / area
    return cn_de, -cn_de * (x_le + x_qc - x_cg) / d


@pytest.mark.parametrize("mach", [0.3, 0.6])
def test_control_derivatives_per_set_match_barrowman_by_hand(capsys, mach):
    assert main(["analyze", CANARD, "--mach", str(mach), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    sets = {c["set"]: c for c in r["control"]}
    assert list(sets) == ["canards", "tail"]
    can, tail = sets["canards"], sets["tail"]
    for c in r["control"]:
        assert set(c) >= {"set", "CN_delta_e", "Cm_delta_e", "CY_delta_r", "Cn_delta_r"}
    cn_de, cm_de = _canard_by_hand(mach, r["x_cg_m"])
    assert can["CN_delta_e"] == pytest.approx(cn_de, rel=1e-9)
    assert can["Cm_delta_e"] == pytest.approx(cm_de, rel=1e-9)
    # lever arms: canards ahead of the CG pitch the nose up, the tail pitches it down
    assert can["arm_cal"] < 0.0 and can["Cm_delta_e"] > 0.0
    assert tail["arm_cal"] > 0.0 and tail["Cm_delta_e"] < 0.0
    # each set's moment is its force times its own arm (eqs 82, 89)
    for c in (can, tail):
        assert c["Cm_delta_e"] == pytest.approx(-c["CN_delta_e"] * c["arm_cal"], rel=1e-9)
    # the flat keys are the first movable set's, not a sum over the sets
    for key in ("CN_delta_e", "Cm_delta_e", "CY_delta_r", "Cn_delta_r", "Cl_delta_a"):
        assert r["derivatives"][key] == can[key]


def test_control_derivatives_per_set_in_the_text_report(capsys):
    assert main(["analyze", CANARD]) == 0
    out = capsys.readouterr().out
    block = out[out.index("control derivatives of each movable set") :]
    assert "canards (all-moving" in block and "tail (flap" in block
    canard_part = block[block.index("canards") : block.index("tail (flap")]
    cm = float(canard_part.split("Cm_delta_e")[1].split()[0])
    assert cm > 0.0


def test_no_control_list_entries_without_movable_fins(capsys):
    assert main(["analyze", str(configs_dir() / "model-subsonic.toml"), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["control"] == [] and "CN_delta_e" not in r["derivatives"]
