# Thesis section 3.6.1, last paragraph: the same rod (L0 = 10.725 m, chord 10 m) with the end
# rotations free in the x-y plane (pinned ends). The equilibrium is the elastica of that length,
# whose end angle is 30 deg (thesis: 30.05 deg). The rotations about x and y stay held so that the
# rod cannot spin about its chord (a rigid-body motion) nor leave the plane. A straight start is an
# (unstable) equilibrium of the pinned strut, so the rod starts from the circular arc of the
# circle case (R = 10 m, 30 deg end tangents) and relaxes with the longer target length.
title: "Elastica with free end rotations, L0 = 10.725 m (thesis 3.6.1)"
rods:
  - name: rod
    n_elements: 10
    length: 10.725 m
    geometry:
      arc: {start: [0, 0, 0], end: [10 m, 0, 0], sweep: -60 deg, normal: [0, 0, 1]}
    a2_direction: [0, 0, 1]
    section:
      A: 1 cm^2
      AQ2: 0.8333 cm^2
      AQ3: 0.8333 cm^2
      J: 0.4621 cm^4
      I2: 0.0208 cm^4
      I3: 0.3333 cm^4
      E: 1.0e4 MPa
      E_over_G: 2.5
supports:
  - at: rod.start
    rotation: [wx, wy]               # free about z
  - at: rod.end
    rotation: [wx, wy]
solver:
  method: dr
  dr:
    damping: kinetic
    max_steps: 100000
    residual_tol: 1.0e-7
theory:
  kind: elastica
