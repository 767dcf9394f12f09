# figures-only
# Thesis ch. 6: genetic-algorithm design of the 4 m GFRP tied arch (E = 30 GPa, fu = 400 MPa), three
# equally spaced pinned deviators, steel cables (110 GPa, 1570 MPa), f/a = 6 % solved exactly for every
# individual, fitness of eqs. 100-101 (weights 0.4 / 0.1 / 0.25 / 0.25), population 25, mutation 40 %,
# elitism 1, stop after 100 generations without improvement or at 500.
name: ch6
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
activation: {rule: rise_to_span, rise_to_span: 0.06}
objective:
  weights: {R_ULS: 0.4, C_FF_SLS: 0.1, D_SLS: 0.25, W: 0.25}
  deflection_weights: {Dq_sym: 0.25, Dm_sym: 0.25, Dq_asym: 0.25, Dm_asym: 0.25}
  cable_min_activation: 0.10
  cable_max_sls: 0.70
algorithm: {kind: thesis_ga, population: 25, mutation_probability: 0.4, elitism: 1, max_generations: 500,
            stall_generations: 100}
figures: {generations: [1, 5, 150, 500]}
