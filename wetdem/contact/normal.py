"""Normal contact law."""
from numba import njit


@njit(cache=True, inline="always")
def linear_spring_dashpot(overlap, normal_velocity, kn, gn, tension):
    """Linear spring-dashpot normal force magnitude (positive = repulsive) [N].

    f_n = k_n δ − γ_n v_n, with δ = r_i + r_j − |x_i − x_j| > 0 the overlap and v_n = (v_c · n̂) the
    normal relative velocity at the contact (negative while approaching, so dδ/dt = −v_n).
    Cundall & Strack, Géotechnique 29 (1979) 47; docs/model.md. With ``tension`` false the force is
    clipped at zero (YADE's convention), otherwise the dashpot may pull at the end of a collision.
    """
    f = kn * overlap - gn * normal_velocity
    return 0.0 if not tension and f < 0.0 else f
