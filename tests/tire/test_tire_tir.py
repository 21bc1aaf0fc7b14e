"""TYDEX .tir files: every Magic Formula coefficient read and written, unknown content kept, clear errors."""

import dataclasses
import warnings

import numpy as np
import pytest

from jaxwheel.parameters import numeric_fields
from jaxwheel.tire import tir
from jaxwheel.tire.magic_formula import MagicFormula, from_tir, to_tir

SAMPLE = """[MDI_HEADER]
FILE_TYPE                ='tir'
FILE_VERSION             =3.0
FILE_FORMAT              ='ASCII'
! a test tire, 205/60R15 magnitudes
$--------------------------------------------------------------------------units
[UNITS]
LENGTH                   ='meter'
FORCE                    ='newton'
ANGLE                    ='radians'
MASS                     ='kg'
TIME                     ='second'
[MODEL]
PROPERTY_FILE_FORMAT     ='PAC2002'
FITTYP                   = 6                  $Magic Formula 5.2
USE_MODE                 = 14                 $Tyre use switch
VXLOW                    = 1.5
[DIMENSION]
UNLOADED_RADIUS          = 0.3135             $Free tyre radius
WIDTH                    = 0.205
[SHAPE]
{radial width}
 1.0    0.0
 1.0    0.4
 0.9    0.9
[VERTICAL]
FNOMIN                   = 4000               $Nominal wheel load
VERTICAL_STIFFNESS       = 200000
[SCALING_COEFFICIENTS]
LFZO                     = 1
LMUX                     = 0.95
LMUY                     = 1.05
LGAY                     = 1
[LONGITUDINAL_COEFFICIENTS]
PCX1                     = 1.65               $Shape factor Cfx for longitudinal force
PDX1                     = 1                  $Longitudinal friction Mux at Fznom
PDX2                     = -0.1
PEX1                     = -0.5
PEX2                     = 0.3
PKX1                     = 21.69
PKX2                     = 13.774
PKX3                     = -0.4119
RBX1                     = 13.046
RBX2                     = -9.718
RCX1                     = 0.9995
[LATERAL_COEFFICIENTS]
PCY1                     = 1.338
PDY1                     = 0.8785
PDY2                     = -0.06452
PEY1                     = -0.8057
PEY2                     = -0.6046
PKY1                     = -15.324
PKY2                     = 1.715
PKY4                     = 2                  $MF 6.1 default: no warning
RBY1                     = 10.622
RBY2                     = 7.82
RCY1                     = 1.0587
[ALIGNING_COEFFICIENTS]
QBZ1                     = 10.904
QDZ1                     = 0.1
"""


@pytest.fixture
def sample(tmp_path):
    p = tmp_path / "sample.tir"
    p.write_text(SAMPLE)
    return p


def test_sections_list_every_coefficient_of_the_law():
    assert tuple(tir.SECTIONS) == numeric_fields(MagicFormula)


def test_read_every_coefficient(sample):
    c = tir.coefficients(tir.read_tir(sample))
    assert c["PKY1"] == -15.324 and c["LMUX"] == 0.95 and c["VXLOW"] == 1.5 and c["FNOMIN"] == 4000.0
    # absent optional coefficients take the value that switches their term off
    assert c["PHX1"] == 0.0 and c["LKX"] == 1.0 and c["PDX3"] == 0.0
    law = from_tir(sample, PDX1=1.1)
    assert float(law.PDX1) == 1.1 and float(law.PCY1) == 1.338


def test_round_trip_keeps_unknown_content_and_writes_every_coefficient(sample, tmp_path):
    law = dataclasses.replace(from_tir(sample), PDX1=np.float64(1.07), PHY1=np.float64(0.002))
    out = tmp_path / "out.tir"
    to_tir(law, out, template=tir.read_tir(sample))
    text = out.read_text()
    again = tir.coefficients(tir.read_tir(out))
    assert again == {k: float(getattr(law, k)) for k in tir.SECTIONS}
    # every line of the original that holds no coefficient is still there, in order
    kept = [
        line
        for line in SAMPLE.splitlines()
        if tir._LINE.match(line) is None or tir._LINE.match(line).group(1) not in tir.SECTIONS
    ]
    lines = text.splitlines()
    positions = [lines.index(line) for line in kept]
    assert positions == sorted(positions)
    assert "QBZ1                     = 10.904" in lines and " 0.9    0.9" in lines
    assert any(line.startswith("PCX1") and "$Shape factor Cfx" in line for line in lines)
    # without a template: a minimal MF 5.2 file, read back exactly
    bare = tmp_path / "bare.tir"
    to_tir(law, bare)
    assert tir.coefficients(tir.read_tir(bare)) == again


def _error(tmp_path, text, match):
    p = tmp_path / "bad.tir"
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        tir.coefficients(tir.read_tir(p))


def test_bad_files_name_file_line_and_key(tmp_path):
    lines = SAMPLE.splitlines()
    n = lines.index("PDX1                     = 1                  $Longitudinal friction Mux at Fznom") + 1
    bad = SAMPLE.replace("PDX1                     = 1 ", "PDX1                     = one")
    _error(tmp_path, bad, rf"bad.tir:{n}: \[LONGITUDINAL_COEFFICIENTS\] PDX1 = one: not a number")
    start = SAMPLE.index("[LATERAL_COEFFICIENTS]")
    _error(
        tmp_path,
        SAMPLE[:start] + SAMPLE[SAMPLE.index("[ALIGNING") :],
        r"bad.tir: no \[LATERAL_COEFFICIENTS\] section \(the Magic Formula needs its PCY1, PDY1, PKY1, PKY2\)",
    )
    n = lines.index("FITTYP                   = 6                  $Magic Formula 5.2") + 1
    _error(
        tmp_path,
        SAMPLE.replace("= 6                  $Magic", "= 5                  $Magic"),
        rf"bad.tir:{n}: \[MODEL\] FITTYP = 5: the law 'magic_formula' reads Magic Formula files",
    )
    _error(
        tmp_path,
        SAMPLE.replace("ANGLE                    ='radians'", "ANGLE                    ='degrees'"),
        r"bad.tir:\d+: \[UNITS\] ANGLE = 'degrees': the coefficients must be in radian",
    )
    _error(
        tmp_path,
        SAMPLE.replace("PKY2                     = 1.715", "PKY2                     = 1.715\nPKY1 = 3"),
        r"bad.tir:\d+: \[LATERAL_COEFFICIENTS\] PKY1 is given twice \(first on line \d+\)",
    )
    n = lines.index("[LONGITUDINAL_COEFFICIENTS]") + 1
    _error(
        tmp_path,
        SAMPLE.replace("PKX1                     = 21.69\n", ""),
        rf"bad.tir:{n}: \[LONGITUDINAL_COEFFICIENTS\] has no PKX1",
    )
    with pytest.raises(ValueError, match=r"nowhere.tir: cannot read the .tir file"):
        tir.read_tir(tmp_path / "nowhere.tir")


def test_unsupported_keys_that_change_the_forces_are_named(tmp_path, sample):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tir.coefficients(tir.read_tir(sample))  # PKY4 = 2 and LGAY = 1 are neutral: silent
    p = tmp_path / "w.tir"
    p.write_text(
        SAMPLE.replace("PKY4                     = 2 ", "PKY4                     = 1.8")
        .replace("LGAY                     = 1", "LGAY                     = 0.8")
        .replace("RBY1                     = 10.622", "RBY1                     = 10.622\nPDYP1 = 0.4")
    )
    # PKY4 (the MF 6.1 curvature of the cornering stiffness) is evaluated now: only LGAY (a PAC2002 camber
    # scale) and the turn-slip PDYP1 are named
    with pytest.warns(
        tir.TirWarning,
        match=r"w.tir:\d+: \[SCALING_COEFFICIENTS\] LGAY = 0.8; .*w.tir:\d+: \[LATERAL_COEFFICIENTS\] PDYP1 = 0.4$",
    ) as record:
        c = tir.coefficients(tir.read_tir(p))
    assert len(record) == 1 and "PKY4" not in str(record[0].message)
    assert c["PKY4"] == 1.8
