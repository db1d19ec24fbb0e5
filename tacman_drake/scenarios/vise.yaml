# A vise crank (Fig. 9b): a bar 0.10 m from a screw axis along world x (0.10 m advance per
# turn); turning the crank moves the bar on a helix. The preliminary direction is a rough
# "turn it": the bar's initial sideways motion (+y world), ignoring the helix's advance.
# (Halfway between that and straight back, Tac-Man stalls: each cycle gains < 0.4 mm.)
name: vise
object:
  kind: vise
run:
  simulation_time: 90.0
controller:
  direction_G: [0.0, -1.0, 0.0]
