"""The mission's py_trees behaviours, one module per concern.

None of them blocks in ``update()``: vehicle commands that wait for an acknowledgement and
planning run on the context's workers and are collected on later ticks.
"""
