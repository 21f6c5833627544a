"""The contract every swingloop process shares: parameters, wire messages, keys, link model.

This package imports nothing else of the project, so plant, controllers, recorder and
viewer can all depend on it without depending on each other.
"""
