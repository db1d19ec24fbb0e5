# A drawer on a prismatic joint (350 mm travel), bar handle at the centre of a 400 × 300 mm front.
# Every omitted field takes its default (tacman_drake/scenario.py; units there).
name: drawer
object:
  kind: drawer
