"""The fit config (jaxwheel/config/fit.py) as a wheel fit reads it."""


import pytest



def test_fit_config_refuses_other_solver_methods():
    from pathlib import Path

    from jaxwheel.config.fit import parse_fit_config

    text = Path("configs/fit_example.toml").read_text()
    text = text.replace("[solver]", '[solver]\nmethod = "kvaerno5"') if "[solver]" in text else text + '\n[solver]\nmethod = "kvaerno5"\n'
    with pytest.raises(ValueError, match=r"\[solver\] method = 'kvaerno5': fits support only 'unrolled_tsit5' and 'tsit5'"):
        parse_fit_config(text, "x.toml", Path("configs"))
