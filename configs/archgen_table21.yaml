# Thesis Table 21 / Fig. 37 (section 4.5, example 3): symmetric n = 5, perpendicular deviators and
# equal joint spacing projected on the chord (eq. 86); EI_1, EI_2 are exact roots (the thesis found
# 0.4466, 0.5029 with a heuristic search).
kind: archgen
name: table21
description: example 3, equal projected joint spacing, perpendicular deviators, n = 5 (Table 21, Fig. 37)
method: constrained
symmetric: true
n_sections: 5
T0: 1
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]
alpha: [-60 deg, -80 deg]          # with perpendicular_deviators eq. 73 gives theta^0_1, theta^1_2
EI: [0.10132118364233778, unknown, unknown]
constraints: [perpendicular_deviators, equal_projected_spacing]
output:
  elevation_figure: fig37_elevation.png
