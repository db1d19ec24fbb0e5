"""The paper's object categories (Fig. 14's columns), Drake-free so that the evaluation and the
analysis scripts can name them without importing pydrake.

The library (:mod:`tacman_drake.library`) builds its objects from these; the suite
(:mod:`tacman_drake.batch.suite`) orders its tables by them.
"""

FAMILY_SIZE = 25
"""Objects per everyday family (``prismatic_0..24``, ``revolute_0..24``) and boards per order."""

PLAYBOARD_ORDERS = (2, 3, 4, 5)
"""The Bézier orders of the playboards (Appendix C)."""

CATEGORIES = ("prismatic", "revolute") + tuple(f"PB-{n}" for n in PLAYBOARD_ORDERS)
"""The six categories in the paper's order: prismatic, revolute, PB-2 … PB-5."""
