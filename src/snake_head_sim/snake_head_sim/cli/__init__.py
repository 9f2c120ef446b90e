"""The ``snake-head`` command: one dispatcher over every package's commands.
"""
