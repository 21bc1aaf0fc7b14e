"""The [tire] section: the slip law by name, its coefficients from a .tir file and inline, errors before JAX."""

from pathlib import Path

import pytest

from jaxwheel.config import schema
from jaxwheel.config.simulation import parse_config
from jaxwheel.config.vehicle import parse_vehicle_config
from jaxwheel.tire.magic_formula import MagicFormula

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
WHEEL = """
[joint]
elastic_contact = true
[tire]
law = "magic_formula"
tir = "tires/passenger_mf52.tir"
PDX1 = 1.1
FNOMIN = 12.0
"""


def test_wheel_config_reads_the_tir_file_and_inline_coefficients():
    cfg = parse_config(WHEEL, "wheel.toml", base_dir=CONFIGS)
    law = cfg.wheel.joint.law
    assert isinstance(law, MagicFormula)
    assert float(law.PDX1) == 1.1 and float(law.FNOMIN) == 12.0 and float(law.PKY1) == -15.324
    assert parse_config("[joint]\nmu_A = 0.9\n").wheel.joint.law is None  # the default: triple-S


def test_vehicle_config_takes_the_law_in_tire():
    text = (CONFIGS / "car_step_steer.toml").read_text()
    assert "[tire]" in text
    text = text.replace("[tire]", '[tire]\nlaw = "magic_formula"\ntir = "tires/passenger_mf52.tir"\nPKY1 = -14.0', 1)
    cfg = parse_vehicle_config(text, "car.toml", base_dir=CONFIGS)
    law = cfg.model.corners[0].joint.law
    assert isinstance(law, MagicFormula) and float(law.PKY1) == -14.0


@pytest.mark.parametrize(
    "tire, match",
    [
        ('tir = "tires/passenger_mf52.tir"', r"\[tire\] tir: the law is 'triple_s'"),
        ('law = "pacejka"', r"\[tire\] law = 'pacejka': must be one of 'triple_s', 'magic_formula'"),
        ('law = "magic_formula"\nPDXP1 = 3.0', r"unknown key 'PDXP1' in \[tire\]"),  # turn slip: not a coefficient
        ('law = "magic_formula"\nFNOMIN = -5.0', r"\[tire\] FNOMIN = -5.0 violates FNOMIN > 0"),
        ('law = "magic_formula"\ntir = "tires/none.tir"', r"none.tir: cannot read the .tir file"),
    ],
)
def test_bad_tire_sections_fail_before_jax(tmp_path, tire, match):
    p = tmp_path / "w.toml"
    (tmp_path / "tires").mkdir()
    p.write_text(f"[joint]\nelastic_contact = true\n[tire]\n{tire}\n")
    with pytest.raises(ValueError, match=match):
        schema.check(p, "simulate")


def test_a_load_sensitive_law_needs_elastic_contact():
    with pytest.raises(ValueError, match=r"MagicFormula\(...\) is load-sensitive and needs elastic_contact = true"):
        parse_config('[tire]\nlaw = "magic_formula"\n', base_dir=CONFIGS)


def test_the_law_keys_are_the_law_fields_and_need_no_jax(tmp_path):
    import subprocess
    import sys

    from jaxwheel.config.tire import COEFFICIENTS
    from jaxwheel.parameters import numeric_fields

    assert COEFFICIENTS["magic_formula"] == numeric_fields(MagicFormula)
    p = tmp_path / "w.toml"
    p.write_text(WHEEL.replace("tires/", f"{CONFIGS}/tires/"))
    code = f"import sys; from jaxwheel.config import schema; schema.check({str(p)!r}, 'simulate'); print('jax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_vehicle_config_takes_a_law_per_axle(tmp_path):
    text = (CONFIGS / "car_step_steer.toml").read_text()
    per_axle = '[tire]\nlaw = "magic_formula"\ntir = "tires/passenger_mf52.tir"\nPKY1 = -14.0\n'
    text = text.replace("[tire]", per_axle, 1) + "\n[tire.rear]\nPKY1 = -11.0\nPDY1 = 0.8\n"
    cfg = parse_vehicle_config(text, "car.toml", base_dir=CONFIGS)
    pky1 = [float(c.joint.law.PKY1) for c in cfg.model.corners]
    pdy1 = [float(c.joint.law.PDY1) for c in cfg.model.corners]
    assert pky1 == [-14.0, -14.0, -11.0, -11.0] and pdy1 == [0.8785, 0.8785, 0.8, 0.8]
    p = tmp_path / "car.toml"
    (tmp_path / "tires").symlink_to(CONFIGS / "tires")
    p.write_text(text.replace("[tire.rear]", '[tire.rear]\nlaw = "triple_s"'))
    with pytest.raises(ValueError, match=r"\[tire.front\] law = 'magic_formula' and \[tire.rear\] law = 'triple_s'"):
        schema.check(p, "simulate")
    p.write_text(text.replace("[tire.rear]", "[tire.rear]\nmu_A = 0.9"))
    with pytest.raises(
        ValueError,
        match=r"\[tire.rear\] mu_A: an axle's table takes the law keys \(law, tir, coefficients\) and relaxation only",
    ):
        schema.check(p, "simulate")


def test_the_file_sets_the_magic_formula_version_and_fittyp_can_be_given_inline(tmp_path):
    mf61 = WHEEL.replace("passenger_mf52.tir", "passenger_mf61.tir")
    law = parse_config(mf61, "wheel.toml", base_dir=CONFIGS).wheel.joint.law
    assert law.FITTYP == 61 and float(law.INFLPRES) == 230000.0 and float(law.PKY6) == -0.9
    law = parse_config(mf61 + "INFLPRES = 250000.0\n", "wheel.toml", base_dir=CONFIGS).wheel.joint.law
    assert law.FITTYP == 61 and float(law.INFLPRES) == 250000.0
    law = parse_config(WHEEL + "FITTYP = 61\n", "wheel.toml", base_dir=CONFIGS).wheel.joint.law
    assert law.FITTYP == 61  # a 5.2 file read as 6.1 (its coefficients are valid MF 6.1 ones)
    # the 6.1 file declared MF 5.2: its pressure terms would be left out, so that is an error naming one
    with pytest.raises(ValueError, match=r"MagicFormula.PPX1 = -0.35: an MF 6.1 coefficient, which FITTYP = 6"):
        parse_config(mf61 + "FITTYP = 6\n", "wheel.toml", base_dir=CONFIGS)
    assert parse_config(WHEEL, "wheel.toml", base_dir=CONFIGS).wheel.joint.law.FITTYP == 6
    p = tmp_path / "w.toml"
    p.write_text(mf61.replace("tires/", f"{CONFIGS}/tires/") + "FITTYP = 52\n")
    with pytest.raises(ValueError, match=r"\[tire\] FITTYP = 52: must be one of 6 \(MF 5.2\), 21"):
        schema.check(p, "simulate")
