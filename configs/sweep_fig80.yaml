# figures-only (slow design diagram: run by `make figures`)
# Thesis Fig. 80 (section 7.2.4): stiffness increase K / K_flat - 1 (K = F / v_max under the frequent
# load) vs f/a for lambda = 1.5 and 3 (4.90 m rod, hm = 0.5 m, hq/hm = 0.75).  Flat reference: the same
# members activated to f/a = 0.05 %.  Thesis: about 5 % at (1.5, 3 %), about 15 % at (3, 6 %).
name: fig80
chunk_size: 4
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
  - {name: rod_slenderness, values: [1.5, 3.0]}
  - {name: rise_to_span, start: 0.01, stop: 0.08, num: 8}
record: [stiffness_increase, stiffness_sls, activation_stress_ratio]
figures:
  - file: fig80_stiffness_increase.png
    kind: lines
    x: rise_to_span
    y: stiffness_increase
    y_unit: "%"
    family: rod_slenderness
    title: "Fig. 80: stiffness increase with respect to the flat configuration"
