"""Planning around fixed obstacles: the controller's manoeuvres as geometry, and via points.

Above the model (it uses shapely and numpy): :mod:`.legs` predicts the primitives
(pivots about a braked wheel, slides) the controller makes for a list of waypoints,
:mod:`.swept` their swept footprint and its clearance, :mod:`.planner` chooses the via
points.  docs/obstacles.md explains the choices.
"""
