"""From a backbone curve to joint angles (Sec. 2.3): the curvature-torsion method, the modified
method (Eq. 24) and the global head-pose search.
"""
