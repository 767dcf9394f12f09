# figures-only
# The ch. 6 problem as a true multi-objective one (pymoo NSGA-II): minimise weight, max SLS deflection /
# (L/1200) and the rod utilisation after activation, subject to R_ULS <= 1, the cable window (>= 10 %
# after activation, <= 70 % at SLS), deflections <= L/1200 and f/a = 6 %.
name: ch6_nsga2
seed: 1
base:                          # the verify spec of the ch. 6 arch (thesis 6.2), inline
  name: ch6_base
  rod:
    length: 4 m
    section: {shape: chs_slenderness, rod_slenderness: 1.891, Di_over_De: 0.695}   # replaced by the genes
    material: {E: 30 GPa, fu: 400 MPa, G: 3 GPa, density: 1900 kg/m^3}
  deviators:
    positions: [1 m, 2 m, 3 m]
    lengths: [0.31156 m, 0.447 m, 0.31156 m]                                     # replaced by the genes
  cables: {slenderness_ratio: 7.26, E: 110 GPa, fu: 1570 MPa}                    # replaced by the genes
  activation: {rise_to_span: 0.06, perpendicular: true}
  loads: {sls_patterns: [symmetric, half_span], uls_patterns: [symmetric]}     # 0.4 / 1.35 x 5 kN/m^2
  checks: {deflection_ratio: 1200, utilisation_at: midspan}
genes:                         # Table 26
  - {name: hm, bounds: [L/15, L/5]}
  - {name: hq_over_hm, bounds: [0.3, 1.0]}
  - {name: De, bounds: [s/20, s/8]}
  - {name: Di_over_De, bounds: [0.2, 0.8]}
  - {name: cable_to_rod_slenderness, bounds: [5, 15]}
algorithm: {kind: nsga2, population: 40, max_generations: 40}
