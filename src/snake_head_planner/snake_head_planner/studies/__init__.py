"""The paper's Section 3 studies and the Section 4.2 scenario: workspace, threshold, spirals, batch
runners and their plots.
"""
