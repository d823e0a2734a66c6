"""Sense-and-avoid path planning over logged laser scans (the paper's section 3).

* :mod:`~mavpost.planning.scans` — scans to beams in the planning frame with the pose of a
  navigation solution (or a planar log's own poses);
* :mod:`~mavpost.planning.grid` — the evidence grid (ray casting) and its distance field;
* :mod:`~mavpost.planning.tracking` — moving obstacles, tracked apart from the static map;
* :mod:`~mavpost.planning.world` — the clearance interface, analytic worlds, the checker;
* :mod:`~mavpost.planning.truth` — the simulator's obstacle world, for checking only;
* :mod:`~mavpost.planning.apf`, :mod:`~mavpost.planning.rrt`, :mod:`~mavpost.planning.kino`
  — the planners (potential field; RRT, goal-biased RRT, RRT-Connect; kinodynamic RRT for
  a fixed wing), each behind :class:`~mavpost.planning.base.Planner`;
* :mod:`~mavpost.planning.replay` — the cycle-by-cycle replay and its metrics.
"""
