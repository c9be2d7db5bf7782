"""Modular robot bodies: the module catalogue, body files, MJCF, one-trial simulation, fitness.

This package imports nothing else of nursery's: it is the physics layer every other part
stands on.
"""
