"""Sphere obstacle avoidance by degree elevation of the upper Bézier (Sec. 4.1, Algorithm 1).
"""
