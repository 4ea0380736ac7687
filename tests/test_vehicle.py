"""Vehicle mass model: the paper's mass class, the public magnitudes behind the coefficients, partials."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from disciplines.vehicle import VehicleMass
from mdo.errors import InputError

RTOL_PARTIALS = 1e-6
G0 = 9.80665


def run_vehicle(values: dict | None = None, **options) -> om.Problem:
    prob = om.Problem(reports=False)
    prob.model.add_subsystem("vehicle", VehicleMass(**options), promotes=["*"])
    prob.setup(force_alloc_complex=True)
    for name, val in (values or {}).items():
        prob.set_val(name, val)
    prob.run_model()
    return prob


def test_defaults_give_the_paper_mass_class():
    """S_ref 300 m^2, F_vac 4 MN, 50 kg/s air-breather: dry mass ~50 t; the paper's final mass
    247 t - 189 t = 58 t (docs/physics.md) leaves a payload of several tonnes."""
    prob = run_vehicle({"m_final": 247e3 - 189e3})
    m_dry = prob.get_val("m_dry", units="t")[0]
    payload = prob.get_val("payload", units="t")[0]
    assert 45.0 <= m_dry <= 55.0
    assert 3.0 <= payload <= 13.0
    assert payload == pytest.approx(58.0 - m_dry, rel=1e-14)


def _sensitivity(name, base, delta):
    lo = run_vehicle({name: base}).get_val("m_dry")[0]
    hi = run_vehicle({name: base + delta}).get_val("m_dry")[0]
    return (hi - lo) / delta


def test_rocket_engine_mass_matches_public_thrust_to_weight():
    """RS-25: 2279 kN vacuum thrust for 3177 kg (T/W 73 bare); installed T/W 60 -> a 4 MN set weighs
    4e6 / (60 g0) = 6.8 t, more than the bare RS-25 scaling 4e6 * 3177 / 2.279e6 = 5.6 t."""
    dm_dF = _sensitivity("F_vac", 4e6, 1e5)
    assert dm_dF * 4e6 == pytest.approx(6.8e3, rel=0.01)
    assert dm_dF * 4e6 > 4e6 * 3177.0 / 2.279e6


def test_airbreather_mass_matches_sabre_magnitudes():
    """SABRE: T/W up to 14 in air-breathing mode at 1.96 MN and Isp ~3600 s, so a 50 kg/s engine
    weighs 50 * 3600 / 14 = 12.9 t."""
    dm_dflow = _sensitivity("mdot_ab_max", 50.0, 5.0)
    assert dm_dflow * 50.0 == pytest.approx(50.0 * 3600.0 / 14.0, rel=0.01)


def test_mass_grows_with_every_size_and_payload_falls():
    base = run_vehicle()
    for name, val in (("S_ref", 350.0), ("F_vac", 5e6), ("mdot_ab_max", 70.0)):
        bigger = run_vehicle({name: val})
        assert bigger.get_val("m_dry")[0] > base.get_val("m_dry")[0]
        assert bigger.get_val("payload")[0] < base.get_val("payload")[0]


def test_vehicle_partials():
    rng = np.random.default_rng(4)
    prob = run_vehicle({"S_ref": rng.uniform(200, 400), "F_vac": rng.uniform(3e6, 5e6),
                        "mdot_ab_max": rng.uniform(30, 70), "m_final": rng.uniform(5e4, 7e4)})
    data = prob.check_partials(method="cs", out_stream=None)
    for comp in data.values():
        for key, pair in comp.items():
            ref = np.asarray(pair["J_fd"])
            fwd = pair.get("J_fwd")
            if fwd is None:
                assert not np.any(ref), key
                continue
            assert np.max(np.abs(fwd - ref)) <= RTOL_PARTIALS * np.max(np.abs(ref)), key


def test_out_of_range_finite_and_bad_option():
    prob = run_vehicle({"S_ref": -10.0, "F_vac": 0.0, "mdot_ab_max": -1.0, "m_final": 0.0})
    assert np.isfinite(prob.get_val("m_dry")[0]) and np.isfinite(prob.get_val("payload")[0])
    bad = om.Problem(reports=False)
    bad.model.add_subsystem("vehicle", VehicleMass(tw_rocket=0.0))
    with pytest.raises(InputError, match="tw_rocket"):
        bad.setup()
