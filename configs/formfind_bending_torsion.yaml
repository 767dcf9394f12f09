# Thesis section 3.6.3 (Tables 4-5, Fig 23): combined bending and torsion, by dynamic relaxation.
# A 10 m rod clamped at two supports 4.56 m apart. Stage 'bend': the end tangents are rotated by
# 90 deg (vertical, pointing up at the start and down at the end); stage 'twist': from the
# converged bent state, both end frames are turned 30 deg about their tangents (same sense about
# each end's own tangent a1, which makes the problem mirror-symmetric about the midspan plane; see
# the README for this reading of Fig 23). Point P = the midspan node; Table 5 reports dy_P/L and
# dz_P/L (implicit method, 8 elements: 0.3796, -0.0357).
# Start: the circular arc of length 10 m over the 4.56 m chord (end tangents at about 115 deg; the
# targets of stage 'bend' are imposed at step 0). A straight start compressed to 46 % of its
# length releases so much axial energy that DR may settle on another equilibrium branch.
title: "Bending and torsion: tangents rotated 90 deg, then twisted 30 deg (thesis 3.6.3)"
rods:
  - name: rod
    n_elements: 8
    length: 10 m
    geometry:
      arc: {start: [0, 0, 0], end: [4.56 m, 0, 0], length: 10 m, turn: cw}
    a2_direction: [0, 0, 1]          # in-plane bending about a2 = z (I2 = 32 cm^4, the weak axis)
    section:                          # Table 4
      A: 2400 cm^2
      AQ2: 2000 cm^2
      AQ3: 2000 cm^2
      J: 91.147 cm^4
      I2: 32 cm^4
      I3: 72 cm^4
      E: 1.0e4 MPa
      E_over_G: 2.5
supports:
  - at: rod.start
    frame: {tangent_angle: 90 deg}    # a1 = +y
  - at: rod.end
    frame: {tangent_angle: -90 deg}   # a1 = -y
stages:
  - name: bend
  - name: twist
    motions:
      - at: rod.start
        rotate: [{axis: tangent, angle: 30 deg}]
      - at: rod.end
        rotate: [{axis: tangent, angle: 30 deg}]
solver:
  method: dr
  dr:
    damping: kinetic
    mass: stiffness                 # coupled mass (the default): ~100 steps for both stages
    max_steps: 100000              # per stage
    residual_tol: 1.0e-8
