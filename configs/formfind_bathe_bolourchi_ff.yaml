# Thesis section 3.6.2, form-finding version (Figs 21-22): the Bathe-Bolourchi bend found by
# dynamic relaxation from kinematic constraints only. The loaded implicit solution
# (configs/formfind_bathe_bolourchi.yaml, Newton, 8 elements) gives the tip position and frame;
# here the tip load is removed and instead the tip node is held at that position with that frame.
# The rod starts straight between the two ends (inner frames interpolated between the end frames)
# and its unstressed shape is the 45-degree arc of radius 100 in. DR must reproduce the Newton
# nodal coordinates (listed under 'reference', drawn in fig22_coordinates.png).
# Tip values: nodes.csv of the Newton run (a1, a2, a3 columns; x, y, z), 10 significant digits.
title: "Bathe-Bolourchi bend by form-finding with prescribed end frames (thesis 3.6.2, Fig 22)"
rods:
  - name: bend
    n_elements: 8
    geometry:
      straight: {start: [0, 0, 0], end: [15.773534 in, 47.245302 in, 53.388797 in]}
    initial_frames: interpolate
    rest_shape:                       # unstressed shape: the original bend
      arc: {start: [0, 0, 0], tangent: [0, 1, 0], radius: 100 in, sweep: -45 deg, normal: [0, 0, 1]}
    a2_direction: [0, 0, 1]
    section:                          # Table 3
      A: 1 in^2
      AQ2: 1 in^2
      AQ3: 1 in^2
      J: 0.1666667 in^4
      I2: 0.0833333 in^4
      I3: 0.0833333 in^4
      E: 1.0e7 psi
      E_over_G: 2
supports:
  - at: bend.start
    frame: {tangent: [0, 1, 0], a2: [0, 0, 1]}     # the clamped end of the original bend
  - at: bend.end
    frame:
      matrix:                         # directors a1, a2, a3 as columns (Newton solution)
        - [0.3931231983, -0.4165645676, 0.8197122129]
        - [0.2319567163, -0.8177276163, -0.5267994185]
        - [0.8897472858, 0.3972348255, -0.2248427466]
solver:
  method: dr
  dr:
    mass: lumped                    # the thesis's nodal masses (eq. 40): Fig 21's energy history
    damping: kinetic
    max_steps: 50000
    residual_tol: 1.0e-8
reference:
  label: "implicit method (Newton, 600 lb)"
  points:
      - [0.000000 in, 0.000000 in, 0.000000 in]
      - [0.437932 in, 9.688394 in, 1.500159 in]
      - [1.517295 in, 18.519065 in, 5.643172 in]
      - [3.014394 in, 26.092863 in, 11.701958 in]
      - [4.818858 in, 32.351211 in, 19.043014 in]
      - [6.915065 in, 37.411432 in, 27.186425 in]
      - [9.358887 in, 41.456976 in, 35.787407 in]
      - [12.260476 in, 44.678263 in, 44.591947 in]
      - [15.773534 in, 47.245302 in, 53.388797 in]
report_length_unit: in
