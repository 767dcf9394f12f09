# Thesis section 3.6.1 solved with the implicit (Newton) solver on the same discrete equations:
# clamped at +-30 deg, L0 = 10.725 m, 10 elements. Newton needs a start in the right basin: the rod
# starts as the circular arc of length L0 through the supports (end tangents at 36.6 deg) and the
# end frames are turned to +-30 deg by the prescribed-motion stepping (a straight start with
# L0 > chord is a buckling problem whose straight state is itself an equilibrium).
title: "Elastica by Newton, clamped at +-30 deg, L0 = 10.725 m (thesis 3.6.1)"
rods:
  - name: rod
    n_elements: 10
    length: 10.725 m
    geometry:
      arc: {start: [0, 0, 0], end: [10 m, 0, 0], length: 10.725 m, turn: cw}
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
    frame: {tangent_angle: 30 deg}    # tangent at +30 deg to x in the x-y plane, a2 = z
  - at: rod.end
    frame: {tangent_angle: -30 deg}
solver:
  method: newton
  newton:
    load_steps: 1
    tol: 1.0e-10
    max_iterations: 60
theory:
  kind: elastica
