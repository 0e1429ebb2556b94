"""Planning: costs, divergence metrics, the robustness graph, world combinations, state
uncertainty, topple/drop events and the sampling planner (STO, RobustSTO, CP).

The robust-planning core (:mod:`~ocl.planning.metrics`, :mod:`~ocl.planning.graph`,
:mod:`~ocl.planning.risk`) works on arrays alone and imports no engine.
"""
