# figures-only (slow design diagram: run by `make figures`)
# Thesis Fig. 48 (section 5.4.2): stress ratio |N|/A + |M|/W over fu at midspan after activation,
# over rod slenderness (0.2..2.5, 20 values, s = 1 m) x rise-to-span (0.01..0.20, 40 values).
# 4 m GFRP rod (E = 30 GPa, fu = 500 MPa), CHS with wall = 10 % of the radius, hm = 0.4 m,
# hq = 0.3 m, perpendicular deviators.  The activation does not depend on the cable size (force
# control); the cables are sized with lambda_c / lambda = 15 for the locked state.
name: fig48
chunk_size: 8
base:
  kind: tied_arch
  fixed:
    rod_length: 4 m
    hm: 0.4 m
    hq_over_hm: 0.75
    rod_Di_over_De: 0.9
    rod_E: 30 GPa
    rod_fu: 500 MPa
    cable_to_rod_slenderness: 15
parameters:
  - {name: rod_slenderness, start: 0.2, stop: 2.5, num: 20}
  - {name: rise_to_span, start: 0.01, stop: 0.2, num: 40}
record: [activation_stress_ratio, activation_stress_ratio_max, force_ratio, cable_force_outer, rod_De]
limits:
  activation_stress_ratio: {max: 0.3, label: "activation stress <= 30 % fu"}
figures:
  - file: fig48_activation_stress_ratio.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    z: activation_stress_ratio
    levels: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.5, 2.0]
    title: "Fig. 48: activation stress ratio σ/fu at midspan"
