"""Backbone curves: Bézier curves, the backbone of Sec. 2.2, arc length and the Frenet geometry and
energies of Eqs. 13-23 (single curves and batches).
"""
