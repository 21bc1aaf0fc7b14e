"""Regenerate the figures in README.md:  python experiments/readme_figures.py"""

import jax

jax.config.update("jax_enable_x64", True)

from pathlib import Path  # noqa: E402

from jaxwheel.config import load_config  # noqa: E402
from jaxwheel.io import to_dataset  # noqa: E402
from jaxwheel.simulate import simulate  # noqa: E402
from jaxwheel.viz import plot_trajectory  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    cfg = load_config(ROOT / "configs/default.toml")
    traj = simulate(cfg.wheel, cfg.state0(), cfg.ts, rtol=cfg.rtol, atol=cfg.atol)
    out = plot_trajectory(to_dataset(traj, cfg.wheel), ROOT / "docs/default.png",
                          title="configs/default.toml: slip wheel in world (Multibody.jl scenario)")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
