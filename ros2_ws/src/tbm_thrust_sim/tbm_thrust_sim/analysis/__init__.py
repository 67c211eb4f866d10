"""Analysis and plots: metrics and figures from bags.

Metrics per set-point segment and per attitude run from any bag with the contract's topics
(:mod:`.bag_analysis`; its series as arrays, split into runs, :mod:`.series`; the shield's
text :mod:`.shield_text`), the attitude and steering metrics (:mod:`.attitude_metrics`,
:mod:`.steering_metrics`), figures (:mod:`.plots`) and an in-memory trace for tuning
(:mod:`.trace`).

Imports: :mod:`tbm_thrust_sim.bags` and the controller package; never the plant's internals,
the runners, reports or the API (an analysis reads what a bag holds, ours or a ROS recording).
"""
