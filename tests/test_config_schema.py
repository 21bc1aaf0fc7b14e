"""jaxwheel.config.schema: the key lists equal the modules' fields, every shipped config passes the
check of its own command, and the check imports no JAX."""

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from jaxwheel.config import schema

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.toml"))


def fields(cls):
    return tuple(f.name for f in dataclasses.fields(cls))


def test_key_lists_are_the_modules_fields():
    from jaxwheel import road, solver
    from jaxwheel.wheel import SlipWheelJoint, WheelBody

    # the law and its transient slip: the [tire] section's law keys and its relaxation (config/tire.py)
    assert schema.JOINT + ("law", "relaxation") == fields(SlipWheelJoint)
    from jaxwheel.config.tire import RELAXATION_KEYS
    from jaxwheel.tire.transient import SlipRelaxation

    assert RELAXATION_KEYS == fields(SlipRelaxation)
    assert schema.BODY == fields(WheelBody)
    bools = {f.name for f in dataclasses.fields(SlipWheelJoint) if isinstance(f.default, bool)}
    assert set(schema.JOINT_FLAGS) == bools
    for kind, cls in road.ROAD_TYPES.items():
        expected = fields(cls)
        if kind == "height_map":  # a file instead of the array, or the array as rows
            expected = ("file", "heights") + tuple(k for k in expected if k != "heights")
        assert schema.ROAD_KEYS[kind] == expected, kind
    assert set(schema.ROAD_KEYS) == set(road.ROAD_TYPES) and schema.ROAD_ALIASES == road.ROAD_ALIASES
    assert schema.SOLVERS == solver.SOLVER_NAMES


def test_sweep_and_fit_key_lists_are_their_readers():
    from jaxwheel.config import fit
    from jaxwheel.sweep import spec

    assert schema.SWEEP_KEYS == tuple(spec.SWEEP_KEYS) + ("parameters", "table")
    assert schema.SWEEP_DEFAULTS.items() <= spec.SWEEP_KEYS.items()
    assert schema.SWEEP_OUTPUT_KEYS == tuple(spec.OUTPUT_KEYS)
    assert schema.FIT_SECTIONS == fit.SECTIONS and schema.FIT_OUTPUT_KEYS == tuple(fit.OUTPUT_KEYS)
    assert schema.FIT_KEYS == tuple(fit.FIT_KEYS)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_passes_its_commands_check(path):
    kind = schema.kind_of(tomllib.loads(path.read_text()))
    assert schema.check(path, schema.KIND_COMMAND[kind]).kind == kind
    others = {"simulate", "sweep", "fit"} - {schema.KIND_COMMAND[kind]}
    for command in others:  # and is refused by the others, naming the command to use
        with pytest.raises(
            ValueError,
            match=rf"is a {kind} config, not a .* config .*; use jaxwheel "
            rf"{schema.KIND_COMMAND[kind]}$",
        ):
            schema.check(path, command)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[joint]\nmu_A = -1.0", "[joint] mu_A = -1.0 violates mu_A >= 0"),
        (
            "[joint]\nsAdhesion = 0.2\nsSlide = 0.1",
            "[joint] sAdhesion = 0.2, sSlide = 0.1 violates 0 <= sAdhesion < sSlide",
        ),
        ("[body]\nm = nan", "[body] m = nan: must be finite"),
        ("[world]\nn = [0, 0, 0]", "[world] n = [0.0, 0.0, 0.0] violates n != 0 (gravity direction)"),
        ("[time]\nt0 = 1.0\nt1 = 0.5", "[time] t1 = 0.5 must be > t0 = 1.0"),
        ("[tau]\nvalue = 1.0\ntimes = [0.0]", "[tau] takes either 'value' (a constant torque, N*m) or both 'times'"),
        ("[tau]\ntimes = [0.0, 1.0]\nvalues = [1.0]", "[tau] times and values must have the same length, got 2 and 1"),
        ("[road]\ntype = 'bumpy'", "[road] type = 'bumpy': must be one of 'flat', 'incline'"),
        ("[road]\ntype = 'split_mu'\n[road.base]\ntype = 'incline'\nslope = 1", "unknown key 'slope' in [road.base]"),
        ("[solver]\nmethod = 'rk4'", "[solver] method = 'rk4': must be one of 'tsit5'"),
    ],
)
def test_a_wheel_config_error_names_the_key_and_the_bound(tmp_path, text, message):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        schema.check(path, "simulate")
    assert str(e.value).startswith(f"{path}: ") and message in str(e.value)


def test_overrides_are_checked_with_the_config(tmp_path):
    with pytest.raises(ValueError, match=r"\[tire\] mu_A = 'x': must be a number"):
        schema.check(ROOT / "configs/car_step_steer.toml", "simulate", {"tire.mu_A": "x"})
    with pytest.raises(ValueError, match=r"override 'mu_A': must be section.key, e.g. joint.mu_A"):
        schema.check(ROOT / "configs/default.toml", "simulate", {"mu_A": 1.0})


def test_a_missing_config_suggests_the_nearest_name():
    with pytest.raises(ValueError) as e:
        schema.check(ROOT / "configs" / "defualt.toml", "simulate")
    assert str(e.value) == (
        f"{ROOT}/configs/defualt.toml: cannot read config: No such file or directory "
        f"(did you mean {ROOT}/configs/default.toml?)"
    )


def test_checking_a_config_imports_no_jax():
    code = (
        "import sys\nfrom jaxwheel.config import schema\n"
        "for p, c in [('configs/default.toml', 'simulate'), ('configs/car_step_steer.toml', 'simulate'), "
        "('configs/sweep_braking.toml', 'sweep'), ('configs/fit_example.toml', 'fit')]:\n"
        "    schema.check(p, c)\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'jax', 'jaxlib', 'equinox', 'diffrax'}))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stderr
