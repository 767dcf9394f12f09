# A sweep of an `archgen` spec by dotted paths (thesis ch. 4, Table 16 / Fig. 34 arch): the inflexion
# angle of the outer elastica and the first deviator angle, recording the shape (f/a) and the cable
# force ratio of the closed-form (inextensible elastica) solution.
name: archgen_table16
base:
  kind: archgen
  spec: archgen_table16.yaml
  fixed: {output.elevation_figure: fig34_elevation.png}
parameters:
  - {name: "alpha[0]", values: [95 deg, 105 deg, 115 deg]}
  - {name: theta_inflexion0, start: 32 deg, stop: 80 deg, num: 13}   # > theta_prev[0] = 30 deg
record: [rise_to_span, force_ratio, T1, Q1, span, rod_length]
figures:
  - file: archgen_rise_to_span_vs_inflexion.png
    kind: lines
    x: theta_inflexion0
    x_unit: deg
    y: rise_to_span
    family: "alpha[0]"
    title: "Table 16 arch: f/a vs the inflexion angle of section 0"
  - file: archgen_force_ratio_vs_inflexion.png
    kind: lines
    x: theta_inflexion0
    x_unit: deg
    y: force_ratio
    family: "alpha[0]"
    title: "Table 16 arch: T1/T0"
