"""The design model's transfer functions are computed from Table 2 and land near the paper's
printed Eqs. 29-32 (SPEC §3)."""

import dataclasses

import pytest

from plant.design_model import design_model
from plant.params import default_params

# Paper, 1st gear: y/Tf = (0.2825 s + 20.15)/(s^2 + 3.766 s + 268.6),
# y/Tt = -(0.006927 s^2 + 0.02177 s + 1.553)/(same); DC gains 0.075018 and 0.0057819.
PAPER_NUM_ENGINE = [0.2825, 20.15]
PAPER_NUM_LOAD = [-0.006927, -0.02177, -1.553]
PAPER_DEN = [1.0, 3.766, 268.6]
PAPER_DC_ENGINE = 0.075018
PAPER_DC_LOAD = -0.0057819

#: With Eq. 16's Ic = 2*Iw + m*rw^2 our coefficients sit 0.1-0.8 % from the printed digits.
TOLERANCE_EQ16 = 0.008
#: The paper's digits are reproduced to 0.05 % with Ic = Iw + m*rw^2 (one wheel): that is
#: evidently what it computed with.
TOLERANCE_ONE_WHEEL = 0.0005


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def test_first_gear_coefficients_match_paper_within_tolerance():
    dm = design_model(default_params(), 1)
    num_e, den_e = dm.tf_engine
    num_l, den_l = dm.tf_load
    for ours, paper in zip(num_e + den_e + num_l, PAPER_NUM_ENGINE + PAPER_DEN + PAPER_NUM_LOAD,
                           strict=True):
        assert _rel(ours, paper) < TOLERANCE_EQ16
    assert den_l == pytest.approx(den_e)
    assert _rel(dm.dc_gain_engine, PAPER_DC_ENGINE) < TOLERANCE_EQ16
    assert _rel(dm.dc_gain_load, PAPER_DC_LOAD) < TOLERANCE_EQ16


def test_paper_used_one_wheel_inertia_in_ic():
    p = default_params()
    one_wheel = dataclasses.replace(p, wheel_inertia_kg_m2=p.wheel_inertia_kg_m2 / 2)
    dm = design_model(one_wheel, 1)
    ours = list(dm.tf_engine[0]) + list(dm.tf_engine[1]) + list(dm.tf_load[0])
    for o, paper in zip(ours, PAPER_NUM_ENGINE + PAPER_DEN + PAPER_NUM_LOAD, strict=True):
        assert _rel(o, paper) < TOLERANCE_ONE_WHEEL


def test_dc_gain_engine_is_rigid_body_gain():
    p = default_params()
    for gear in (1, 2, 3):
        dm = design_model(p, gear)
        n = p.ratio(gear)
        rigid = n / (p.flywheel_inertia_kg_m2 * n * n + p.vehicle_inertia_kg_m2)
        assert dm.dc_gain_engine == pytest.approx(rigid, rel=1e-9)
        assert dm.dc_gain_load < 0.0


def test_higher_gear_has_higher_shuffle_frequency():
    freqs = [design_model(default_params(), g).natural_frequency_hz for g in (1, 2, 3)]
    assert freqs[0] < freqs[1] < freqs[2]
    assert freqs[0] == pytest.approx(2.607, abs=0.01)  # sqrt(268.3)/(2 pi)


def test_unknown_gear_is_rejected_with_the_known_gears():
    with pytest.raises(ValueError, match="gear 7.*1, 2, 3"):
        design_model(default_params(), 7)
