# Thesis section 3.6.1 (Table 2, Figs 16-19): the elastica.
# A rod clamped at both ends 10 m apart, the end tangents at 30 deg to the x-axis, target length
# L0 = 10.725 m: the equilibrium is the inflexional elastica with inflexions at the ends
# (L/chord = K(k)/(2E(k)-K(k)), k = sin 15 deg). Starts straight (thesis: "non-fixed nodal frames
# are initially defined by spherical interpolation") and is form-found by dynamic relaxation.
# Caution: from the straight start the 7 % axial misfit is released violently and the branch DR
# settles on depends on the mesh: with 10 elements (beta = 10) it is the thesis's arch, with 20 it
# is the inverted W-shaped equilibrium (result.json then reports branch: mixed and a signed midspan
# height of -0.882 m, error -151 %).
# For other meshes start from the arc of length L0 (geometry: {arc: {start: [0, 0, 0],
# end: [10 m, 0, 0], length: 10.725 m, turn: cw}}, initial_frames: geometry): the right branch
# and fewer steps (13 000 at 10 elements, 19 000 at 20).
title: "Elastica, clamped at +-30 deg, L0 = 10.725 m (thesis 3.6.1)"
rods:
  - name: rod
    n_elements: 10
    length: 10.725 m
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
    mass: lumped                    # the thesis's nodal masses (eq. 40): Figs 17-19 histories;
                                    # mass: stiffness (the default) needs 15 steps, not 3e4
    damping: kinetic
    beta: 10                        # heavier rotational inertia: keeps the release of the initial
                                    # axial misfit from throwing the rod onto the inverted (W) branch
    max_steps: 100000
    residual_tol: 1.0e-7
theory:
  kind: elastica
