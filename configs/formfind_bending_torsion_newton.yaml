# Thesis section 3.6.3 (Tables 4-5) with the implicit (Newton) solver: the rod starts as the
# circular arc of length 10 m over the 4.56 m chord (end tangents at about 115 deg), stage 'bend'
# turns the end tangents to 90 deg, stage 'twist' turns both end frames 30 deg about their
# tangents. Thesis Table 5, implicit method: dy_P/L = 0.3796 / 0.3795 / 0.3795 and
# dz_P/L = -0.0357 / -0.0343 / -0.0341 for 8 / 16 / 20 elements.
title: "Bending and torsion by Newton (thesis 3.6.3)"
rods:
  - name: rod
    n_elements: 8
    length: 10 m
    geometry:
      arc: {start: [0, 0, 0], end: [4.56 m, 0, 0], length: 10 m, turn: cw}
    a2_direction: [0, 0, 1]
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
    frame: {tangent_angle: 90 deg}
  - at: rod.end
    frame: {tangent_angle: -90 deg}
stages:
  - name: bend
    load_steps: 2
  - name: twist
    load_steps: 3
    motions:
      - at: rod.start
        rotate: [{axis: tangent, angle: 30 deg}]
      - at: rod.end
        rotate: [{axis: tangent, angle: 30 deg}]
solver:
  method: newton
  newton:
    tol: 1.0e-10
    max_iterations: 60
