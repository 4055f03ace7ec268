"""simcore.variants: the same vehicle with a different pack size."""

from __future__ import annotations

import pytest

from simcore.variants import nominal_pack_energy_j, with_battery_energy
from simcore.vehicle import load_vehicle


@pytest.mark.parametrize("kwh", [4.4, 9.34, 16.0])
def test_with_battery_energy_scales_the_pack(kwh):
    base = load_vehicle()
    v = with_battery_energy(base, kwh)
    f = kwh / (nominal_pack_energy_j(base) / 3.6e6)
    assert nominal_pack_energy_j(v) / 3.6e6 == pytest.approx(kwh, rel=1e-9)
    assert v.capacity_c == pytest.approx(base.capacity_c * f, rel=1e-9)
    assert v.r_discharge_ohm == pytest.approx(base.r_discharge_ohm / f, rel=1e-9)
    assert v.batt_max_charge_a == pytest.approx(base.batt_max_charge_a * f, rel=1e-9)
    assert v.batt_max_discharge_w == pytest.approx(base.batt_max_discharge_w * f, rel=1e-9)
    assert v.mass_kg == base.mass_kg
    assert v.spec.battery.cells_in_series == base.spec.battery.cells_in_series
    assert v.id != base.id
    assert load_vehicle().capacity_c == base.capacity_c  # base untouched


def test_base_pack_is_the_thesis_9_34_kwh():
    assert nominal_pack_energy_j(load_vehicle()) / 3.6e6 == pytest.approx(9.34, abs=0.01)


def test_with_battery_energy_rejects_nonpositive():
    with pytest.raises(ValueError):
        with_battery_energy(load_vehicle(), 0.0)
