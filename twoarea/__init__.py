"""Kundur's two-area, four-machine system (Kundur 1994, Example 12.6) with an SSSC in one
7-8 tie circuit and an SMES at bus 8, the tie's midpoint: the second plant model behind
``plant_node.model`` (``[plant] model = "twoarea"``; docs/TWOAREA.md)."""
