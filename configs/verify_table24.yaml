# Thesis section 5.4 / Table 24 (row 3): 4 m GFRP rod, CHS with t = 0.1 R and EI = 23.72 kN m^2,
# three deviators 0.3 / 0.4 / 0.3 m at the quarter points, T0 given, T1 solved for perpendicular deviators.
name: table24_row3
rod:
  length: 4 m
  section: {shape: chs, EI: 23.72 kN m^2, t_over_R: 0.1}
  material: {E: 30 GPa, fu: 500 MPa, G: 3 GPa}   # G of pultruded GFRP (not given in the thesis)
deviators:
  positions: [1 m, 2 m, 3 m]
  lengths: [0.3 m, 0.4 m, 0.3 m]
  joint: pinned
cables:
  diameter: 10 mm
  E: 110 GPa
  fu: 1570 MPa
activation:
  T0: 11.678 kN
  perpendicular: true
loads:
  q_k: 5 kN/m^2
  loaded_width_fraction: 0.1
  sls_factor: 0.4
  uls_factor: 1.35
  sls_patterns: [symmetric, half_span]
  uls_patterns: [symmetric]
checks:
  deflection_ratio: 1200
mesh:
  elements_per_segment: 8
