# Thesis section 3.6.1 (Table 2, Figs 16-18): the circular beam.
# A rod clamped at both ends 10 m apart, the end tangents at 30 deg to the x-axis, target length
# L0 = 10.47 m: the equilibrium is (close to) the circle of radius 10 m (kappa = 0.1 1/m; the exact
# arc over the chord 10 m with 30 deg end tangents has L = 10 pi/3 = 10.472 m). Starts straight with
# spherically interpolated frames and is form-found by dynamic relaxation.
title: "Circular beam, clamped at +-30 deg, L0 = 10.47 m: R = 10 m (thesis 3.6.1)"
rods:
  - name: rod
    n_elements: 10
    length: 10.47 m
    geometry:
      straight: {start: [0, 0, 0], end: [10 m, 0, 0]}
    a2_direction: [0, 0, 1]          # bending about a2 = z (the weak axis, I2) in the x-y plane
    initial_frames: interpolate
    section:                          # Table 2 (rectangle 2 cm x 0.5 cm, weak axis = bending axis)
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
    frame: {tangent_angle: 30 deg}    # a1 at +30 deg to x in the x-y plane, a2 = z
  - at: rod.end
    frame: {tangent_angle: -30 deg}
solver:
  method: dr
  dr:
    damping: kinetic
    mass: stiffness                 # coupled mass (the default); with mass: lumped use beta: 10
    max_steps: 100000
    residual_tol: 1.0e-7
theory:
  kind: circle
