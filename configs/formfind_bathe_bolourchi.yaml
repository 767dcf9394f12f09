# Thesis section 3.6.2 (Table 3, Fig 20): the Bathe-Bolourchi 45-degree bend, a load analysis
# with the implicit (Newton) solver. Circular cantilever of radius 100 in over 45 deg in the
# plane z = 0, clamped at the origin with its tangent along +y, bending towards +x; tip force
# 600 lb along +z applied in three steps 300 / 450 / 600 lb, 8 elements.
# Reference (Simo & Vu-Quoc 1986, 8 elements): tip at (15.79, 47.23, 53.37) in.
# The original inch-pound units are kept in the spec (converted to SI internally).
title: "Bathe-Bolourchi 45 deg bend, tip load 600 lb, Newton (thesis 3.6.2)"
rods:
  - name: bend
    n_elements: 8
    geometry:
      arc: {start: [0, 0, 0], tangent: [0, 1, 0], radius: 100 in, sweep: -45 deg, normal: [0, 0, 1]}
    rest_shape: initial               # the initial bend is stress free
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
loads:
  - at: bend.end
    force: [0, 0, 600 lb]
solver:
  method: newton
  newton:
    load_steps: [0.5, 0.75, 1.0]      # 300, 450, 600 lb
    tol: 1.0e-10
report_length_unit: in
