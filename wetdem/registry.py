"""The one place where contact sub-models are registered, by category and name (each category has a
``none``). Each model declares its parameters (scene key, unit), its per-contact history fields and its
interaction range beyond touching; the neighbour reach is the largest range of the active models plus
the skin, and the engine is specialised to the active models (a category at ``none`` costs nothing).
"""
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Param:
    key: str            # scene key (dotted)
    unit: str
    doc: str


@dataclass(frozen=True)
class History:
    name: str           # array in the neighbour list
    width: int          # values per contact
    antisymmetric: bool  # negated when the pair (i, j) is stored as (j, i)
    doc: str


@dataclass(frozen=True)
class Model:
    category: str
    name: str
    doc: str
    params: tuple = ()
    history: tuple = ()
    reference: str = ""
    interaction_range: object = field(default=None, compare=False)   # callable(scene) → m, or None: 0

    def range_for(self, scene):
        return 0.0 if self.interaction_range is None else float(self.interaction_range(scene))


REGISTRY = {}


def register(model):
    REGISTRY.setdefault(model.category, {})[model.name] = model
    return model


def get(category, name):
    """The registered model; a ValueError names the unknown one and lists the known ones."""
    try:
        return REGISTRY[category][name]
    except KeyError:
        known = ", ".join(sorted(REGISTRY.get(category, {})))
        raise ValueError(f"unknown {category} model {name!r}; known: {known}") from None


register(Model("normal", "none", "no normal force (particles pass through each other)"))
register(Model("normal", "linear", "linear spring-dashpot f_n = k_n δ − γ_n v_n",
               params=(Param("material.stiffness_normal", "N/m", "k_n"),
                       Param("material.damping_normal", "kg/s", "γ_n")),
               history=(History("touch", 1, False, "1 while the pair touches"),),
               reference="Cundall & Strack, Géotechnique 29 (1979) 47"))
register(Model("tangential", "none", "no tangential force, no tangential history, no rotation"))
register(Model("tangential", "coulomb", "linear tangential spring with Coulomb limit (Cundall–Strack)",
               params=(Param("material.stiffness_tangential", "N/m", "k_t"),
                       Param("material.damping_tangential", "kg/s", "γ_t"),
                       Param("material.friction", "1", "μ")),
               history=(History("xi", 3, True, "tangential spring ξ [m]"),),
               reference="Cundall & Strack, Géotechnique 29 (1979) 47"))
register(Model("capillary", "none", "no capillary force"))
register(Model("liquid", "none", "dry: no films, no bridges, no event pass"))


def active_models(scene, friction):
    """The model of each category that a scene uses."""
    return {
        "normal": get("normal", scene["contact"]["normal"]),
        "tangential": get("tangential", "coulomb" if friction else "none"),
        "capillary": get("capillary", "none"),
        "liquid": get("liquid", "none"),
    }


def interaction_range(models, scene):
    """Largest range beyond touching over the active models [m] (0 for a dry scene)."""
    return max(m.range_for(scene) for m in models.values())
