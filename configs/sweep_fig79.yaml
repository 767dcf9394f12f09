# figures-only (slow design diagram: run by `make figures`)
# Thesis Fig. 79 (section 7.2.4): activation stress at midspan vs rod slenderness and f/a for
# hq/hm = 0.75 (4.90 m rod, hm = 0.5 m, E = 35 GPa, fu = 500 MPa), against 60 % of fud = fu/3,
# i.e. a stress ratio sigma/fu of 0.2.  Thesis: limit configurations lambda = 1.5 at f/a = 3 % and
# lambda = 3 at f/a = 6 %.
name: fig79
chunk_size: 8
base:
  kind: tied_arch
  fixed:
    rod_length: 4.9 m
    hm: 0.5 m
    hq_over_hm: 0.75
    rod_Di_over_De: 0.86
    rod_E: 35 GPa
    rod_fu: 500 MPa
    cable_E: 105 GPa
    cable_fu: 1570 MPa
    cable_activation_stress_ratio: 0.1
parameters:
  - {name: rod_slenderness, start: 1.0, stop: 3.5, num: 11}
  - {name: rise_to_span, start: 0.01, stop: 0.08, num: 15}
record: [activation_stress_ratio, cable_force_outer]
limits:
  activation_stress_ratio: {max: 0.2, label: "σ <= 60 % of fu/3"}
figures:
  - file: fig79_activation_stress.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    z: activation_stress_ratio
    levels: [0.1, 0.15, 0.2, 0.3, 0.4]
    title: "Fig. 79: activation stress σ/fu at midspan (0.2 = 60 % of fu/3)"
