"""The vector field's tangent programs, shared by benchmarks/forward_mode.py --profile and compare.py's row.

Each program runs the wheel's vector field `n` times in a `fori_loop` (the state nudged by each result, so
XLA cannot hoist it): the primal, one `jax.jvp` (primal and one tangent) and six tangents (`vmap` of `jvp`,
the primal shared), as functions of the six slip-law parameters. No runtime set-up here: the caller has
chosen it before importing JAX.
"""

import jax
import jax.numpy as jnp

import jaxwheel as jw

NAMES = ("mu_A", "mu_S", "sAdhesion", "sSlide", "vAdhesion_min", "vSlide_min")
P0 = (0.8, 0.6, 0.04, 0.12, 0.05, 0.15)
"""The parameter point [-, -, -, -, m/s, m/s] (the example wheel's law)."""


def wheel_of(pv) -> jw.SlippingWheel:
    return jw.SlippingWheel(jw.SlipWheelJoint(**dict(zip(NAMES, pv))), jw.WheelBody(m=2.0))


def field_programs(n: int = 2000) -> dict:
    """{label: jitted function of the parameter vector} for the three programs, at the 5 m/s sliding launch."""
    from jaxwheel.dynamics import pack, vector_field

    p0 = jnp.asarray(P0)
    y0 = pack(wheel_of(p0), jw.initial_state(wheel_of(p0), vx=5.0))
    f = lambda q, s: vector_field(0.0, s, wheel_of(q))

    def loop(step):
        return jax.jit(lambda pv: jax.lax.fori_loop(0, n, lambda i, c: c + 1e-6 * step(pv, c), y0))

    def six(pv, c):
        out, tan = jax.vmap(lambda e: jax.jvp(f, (pv, c), (e, c)), out_axes=(None, 0))(jnp.eye(6))
        return out + 1e-3 * tan.sum(0)

    return {
        "primal": loop(f),
        "one jvp (primal and tangent)": loop(lambda pv, c: sum(jax.jvp(f, (pv, c), (jnp.eye(6)[0], c)))),
        "six tangents, vmap of jvp (primal shared)": loop(six),
    }
