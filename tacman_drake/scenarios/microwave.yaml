# A microwave oven door (Fig. 8): hinged on its left (+y) edge, a vertical bar near the free
# edge, 0.33 m from the hinge. The imperfect-prior experiment gives the pre-planned arc a +10 %
# radius error (diagrams/imperfect_priors.py).
name: microwave
object:
  kind: microwave
  handle: {orientation: vertical}
run:
  simulation_time: 120.0
