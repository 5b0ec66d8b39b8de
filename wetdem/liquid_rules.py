"""The rules of the liquid event pass, by name: how a new bridge takes liquid (formation rules), in which
order the formations of one step see the films (formation orders), where a ruptured bridge's liquid
goes (rupture rules), whether the ruptures of a step come before its formations (event orders), and what
the analytic walls do with liquid (wall liquids).
Each table maps a name to the id that the event pass of :mod:`wetdem.liquid` branches on; the dialects
(:mod:`wetdem.dialects`) and the scene's ``liquid.formation``, ``liquid.formation_order``,
``liquid.rupture_rule`` and ``liquid.walls`` choices are these names. The rules themselves are
described in :mod:`wetdem.liquid` and docs/liquid.md.
"""

#: formation rule name → id
FORMATION_RULES = {"equal-split": 0, "whole-film": 1, "film-fraction": 2, "cap-share": 3}
#: formation order name → id
FORMATION_ORDERS = {"batched": 0, "sequential": 1}
#: rupture rule name → id
RUPTURE_RULES = {"to-films": 0, "own-share": 1, "to-bridges": 2, "fill-deficits": 3, "proportional-exchange": 4}
#: event order name → id: the formations of a step first (then its ruptures), or its ruptures first
EVENT_ORDERS = {"form-first": 0, "rupture-first": 1}
#: wall liquid name → id: no particle-wall bridges; bridges fed by the particle alone; walls with a film store;
#: walls whose store never runs out
WALL_LIQUIDS = {"none": 0, "dry": 1, "film": 2, "reservoir": 3}
