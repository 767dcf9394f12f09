# Thesis Fig. 47 / Table 24 (section 5.4.1): cable force ratio T1/T0 vs rise-to-span f/a for the
# three-deviator tied arch with perpendicular deviators (4 m rod, hm = 0.1 L = 0.4 m, hq/hm = 0.75).
# The force ratio depends on the shape only (scalability, section 4.2.3); the rod of the thesis,
# EI = 23.72 kN m^2 (CHS Di/De = 0.9, E = 30 GPa, fu = 500 MPa), has rod slenderness 1.476 on s = 1 m.
name: fig47
base:
  kind: tied_arch
  fixed:
    rod_length: 4 m
    hm: 0.4 m
    hq_over_hm: 0.75
    rod_slenderness: 1.476
    rod_Di_over_De: 0.9
    rod_E: 30 GPa
    rod_fu: 500 MPa
    cable_to_rod_slenderness: 15
parameters:
  - {name: rise_to_span, start: 0.01, stop: 0.2, num: 20}
record: [force_ratio, cable_force_outer, cable_force_inner, span, rise_to_span_achieved, rod_EI]
figures:
  - file: fig47_force_ratio_vs_rise.png
    kind: lines
    x: rise_to_span
    y: force_ratio
    title: "Fig. 47: T1/T0 vs f/a (3 perpendicular deviators, hm = 0.1 L, hq/hm = 0.75)"
  - file: fig47_outer_force_vs_rise.png
    kind: lines
    x: rise_to_span
    y: cable_force_outer
    y_unit: kN
    title: "Outer cable force T0 (EI = 23.72 kN m², L = 4 m; Table 24)"
