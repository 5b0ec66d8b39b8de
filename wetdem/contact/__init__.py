"""Contact laws: the normal and tangential pair evaluators (pure scalar numba functions)."""
