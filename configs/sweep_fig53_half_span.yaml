# figures-only (slow design diagram: run by `make figures`)
# Thesis Fig. 53 variant: the ULS utilisation of the rod taken over the symmetric AND the half-span
# pattern (1.35 x 5 kN/m^2 on 10 % of L over the first half of the rod), lambda_c/lambda = 15.
# The asymmetric pattern bends slender rods most: the admissible f/a stops growing with lambda
# (compare fig53_uls_region.png, symmetric load only, and the thesis's "largest f/a at lambda = 1.6").
name: fig53_half_span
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
    cable_E: 110 GPa
    cable_fu: 1570 MPa
    cable_to_rod_slenderness: 15
    uls_half_span: 1
parameters:
  - {name: rod_slenderness, start: 0.2, stop: 3.0, num: 15}
  - {name: rise_to_span, start: 0.01, stop: 0.3, num: 30}
record: [uls_utilisation, activation_stress_ratio]
limits:
  uls_utilisation: {max: 1.0, label: "ULS utilisation <= 1"}
figures:
  - file: fig53_uls_region_half_span.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    z: uls_utilisation
    levels: [0.5, 0.75, 1.0, 1.25]
    title: "Fig. 53 (symmetric + half-span ULS): rod utilisation, λ̄c/λ̄ = 15"
