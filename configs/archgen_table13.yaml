# Thesis Table 13 / Fig. 33: the generic case with deviators perpendicular to the rod (eq. 73).
kind: archgen
name: table13
description: generic case with perpendicular deviators, n = 5 (Table 13, Fig. 33)
method: perpendicular             # alpha_i = theta^{i-1}_i - pi/2 (eq. 73)
n_sections: 5
T0: 1
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg, -7.5 deg, -15 deg]
theta_prev: [30 deg, 10 deg, -5 deg, -15 deg]
EI: 0.10132118364233778
output:
  elevation_figure: fig33_elevation.png
