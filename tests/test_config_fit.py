"""The fit config (jaxwheel/config/fit.py) as a wheel fit reads it."""

import pytest


def test_fit_config_refuses_other_solver_methods():
    from pathlib import Path

    from jaxwheel.config.fit import parse_fit_config

    text = Path("configs/fit_example.toml").read_text()
    text = (
        text.replace("[solver]", '[solver]\nmethod = "kvaerno5"')
        if "[solver]" in text
        else text + '\n[solver]\nmethod = "kvaerno5"\n'
    )
    with pytest.raises(
        ValueError, match=r"\[solver\] method = 'kvaerno5': fits support only 'unrolled_tsit5' and 'tsit5'"
    ):
        parse_fit_config(text, "x.toml", Path("configs"))


def _example(extra_fit: str = "", after: str = ""):
    from pathlib import Path

    from jaxwheel.config.fit import parse_fit_config

    text = Path("configs/fit_example.toml").read_text().replace("[fit]\n", "[fit]\n" + extra_fit, 1) + after
    return parse_fit_config(text, "x.toml", Path("configs"))


def test_fit_config_continuation():
    assert _example().continuation == (0.25,) and _example().continuation_steps == 15
    cfg = _example("continuation = [0.2, 0.5]\ncontinuation_steps = 8\n")
    assert cfg.continuation == (0.2, 0.5) and cfg.continuation_steps == 8
    assert _example("continuation = []\n").continuation == ()


@pytest.mark.parametrize("value", ["[1.0]", "[0.5, 0.2]", "[0]", "0.25", '["a"]'])
def test_fit_config_bad_continuation(value):
    with pytest.raises(ValueError, match=r"x.toml: \[fit\] continuation = .*increasing fractions .* in \(0, 1\)"):
        _example(f"continuation = {value}\n")
