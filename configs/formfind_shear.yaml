# Thesis section 3.6.4 (Table 6, Fig 24): shear deformability test. The elastica of 3.6.1
# (chord 10 m, ends clamped at +-30 deg, L0 = 10.725 m) with a section of the same area but a far
# lower ratio of shear to bending stiffness: alpha = 12 E I2 / (G AQ3 L0^2) is 163.5 times that of
# the elastica (eq. 49). fig24_shear_strains.png shows the transverse shear strains Gamma3.
title: "Shear deformability test (thesis 3.6.4)"
rods:
  - name: rod
    n_elements: 10
    length: 10.725 m
    geometry:
      straight: {start: [0, 0, 0], end: [10 m, 0, 0]}
    a2_direction: [0, 0, 1]
    initial_frames: interpolate
    section:                          # Table 6
      A: 1 cm^2
      AQ2: 0.5 cm^2
      AQ3: 0.5 cm^2
      J: 0.0137 cm^4
      I2: 2.0416 cm^4
      I3: 0.0416 cm^4
      E: 1.0e4 MPa
      E_over_G: 2.5
supports:
  - at: rod.start
    frame: {tangent_angle: 30 deg}
  - at: rod.end
    frame: {tangent_angle: -30 deg}
solver:
  method: dr
  dr:
    damping: kinetic
    mass: stiffness                 # coupled mass (the default); with mass: lumped use beta: 100
    max_steps: 100000
    residual_tol: 1.0e-7
theory:
  kind: elastica                      # the shear-rigid reference, for comparison
