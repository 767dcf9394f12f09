# A sweep of a `verify` spec by dotted paths: Table 24 (section 5.4.1) through the verify engine --
# the outer cable force T0 of configs/verify_table24.yaml over the six printed values and two cable
# diameters, with the limit-state checks of that spec at every point.
name: verify_table24
base:
  kind: verify
  spec: verify_table24.yaml
  fixed: {loads.sls_patterns: [symmetric]}
parameters:
  - {name: cables.diameter, values: [6 mm, 10 mm]}
  - {name: activation.T0, values: [2.475 kN, 7.211 kN, 11.678 kN, 15.892 kN, 19.890 kN, 23.629 kN]}
record: [force_ratio, rise_to_span_achieved, span, rod_activation_utilisation, cable_activation_min,
         deflection_max, rod_uls_max, checks_passed, min_check_margin]
limits:
  rod_activation_utilisation: {max: 0.3}
figures:
  - file: fig47_force_ratio_vs_T0_verify.png
    kind: lines
    x: activation.T0
    y: force_ratio
    x_unit: kN
    family: cables.diameter
    title: "T1/T0 vs T0 through the verify engine (Table 24)"
