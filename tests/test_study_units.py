"""Units in a study are read the same whatever was parsed before in the process."""
import pytest

from mdo.study.quantities import QuantityError, known_units, parse_quantity


def test_a_doubly_prefixed_unit_stays_unknown_after_its_inner_unit_is_read():
    # OpenMDAO's own valid_units accepts 'kms' (kilo-milliseconds) once 'ms' has been parsed anywhere
    assert parse_quantity("3 ms").to("s") == pytest.approx(3e-3)
    assert not known_units("kms")
    with pytest.raises(QuantityError, match="unknown unit 'kms'"):
        parse_quantity("6378.137 kms")


@pytest.mark.parametrize("unit", ["km", "m**2", "kg/s", "deg", "MN", "t", "N*m", "m/s**2", "mm", "kN/m**2"])
def test_library_units_and_one_prefix_are_known(unit):
    assert known_units(unit)
