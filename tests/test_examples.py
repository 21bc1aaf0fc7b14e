"""examples/typed_api.py (the script the type checker checks) runs and prints the physics it claims."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_typed_example_rolls_at_the_speed_angular_momentum_allows():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "typed_api.py")], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    t_roll, v = map(float, re.search(r"rolls from t = ([\d.]+) s at v_0_x = ([\d.]+) m/s", out.stdout).groups())
    # angular momentum about the contact point is conserved while it slips: m r v0 = (m r^2 + I) w at rolling,
    # so v = v0 m r^2 / (m r^2 + I_axis) with m = 2, r = 0.3, I_axis = 0.06 (the defaults but m)
    assert abs(v - 5.0 * 2 * 0.09 / (2 * 0.09 + 0.06)) < 2e-3
    # it slides at about mu_S = 0.6 until v has fallen to 3.75 m/s: t = (5 - 3.75) / (0.6 g) = 0.212 s
    assert 0.2 < t_roll < 0.25
