"""Pictures and curves of runs: stick figures, 3-D arms, TensorBoard events.

:mod:`~vanet.viz.planar_plots` (stick figures and curves in the paper's manner),
:mod:`~vanet.viz.spatial_plots` (3-D arms among obstacles) and :mod:`~vanet.viz.tb_events`
(TensorBoard events). Each is imported on its own: matplotlib and TensorBoard are slow to import.
"""
