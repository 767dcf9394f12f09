# figures-only (slow design diagram: run by `make figures`)
# Thesis Fig. 53 re-run with geometric imperfections (issue #15): the ULS rod utilisation over the symmetric
# and half-span patterns (as configs/sweep_fig53_half_span.yaml, lambda_c/lambda = 15) on the perfect arch
# and on the arch built with each ULS case's first buckling mode scaled to L/300 (EN 1993-1-1 5.3.2(11);
# a limit point below the ULS load fails the point). Reduced grid (8 x 12) for this shared 2-core machine:
# ~0.8-1 s per point (two linear-buckling + imperfect Newton re-runs), ~1.5 min on 2 workers.
name: fig53_imperfect
chunk_size: 4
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
    imperfection_over_length: 0.0033333333
parameters:
  - {name: rod_slenderness, start: 0.2, stop: 3.0, num: 8}
  - {name: rise_to_span, start: 0.01, stop: 0.3, num: 12}
record: [uls_utilisation, uls_utilisation_imperfect]
limits:
  uls_utilisation_imperfect: {max: 1.0, label: "ULS utilisation <= 1 (imperfect L/300)"}
figures:
  - file: fig53_uls_region_imperfect.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    z: uls_utilisation_imperfect
    levels: [0.5, 0.75, 1.0, 1.25]
    title: "Fig. 53, L/300 imperfections: ULS rod utilisation"
