# Thesis Table 20 / Fig. 36 (section 4.5, example 2): example 1 with perpendicular deviators; the
# thesis iterated on alpha_1 (-0.9839), here theta^0_1 (and so alpha_1, eq. 73) is an exact root.
kind: archgen
name: table20
description: example 2, equal section lengths, perpendicular deviators, n = 4 (Table 20, Fig. 36)
method: constrained
symmetric: true
n_sections: 4
T0: 1
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]
theta_prev: [unknown]
EI: [0.10132118364233778]
constraints: [perpendicular_deviators, equal_stiffness, equal_section_lengths]
output:
  elevation_figure: fig36_elevation.png
