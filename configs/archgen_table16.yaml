# Thesis Table 16 / Fig. 34: symmetric tied arch with an even number of sections, n = 4 (eqs. 74-75).
# Only the independent values of Table 14 are given; the others follow from symmetry.
kind: archgen
name: table16
description: symmetric arch, n = 4 (Table 16, Fig. 34)
method: symmetric
n_sections: 4
T0: 1
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]          # phi_1, phi_2 (phi_3 = phi_1)
alpha: [105 deg]                  # alpha_1 (alpha_2 from eq. 74c, alpha_3 from eq. 74b)
theta_prev: [30 deg]              # theta^0_1 (theta^1_2 = -phi_2/2, eq. 75b)
EI: [0.10132118364233778, 0.10132118364233778]   # EI_0, EI_1 (EI_2 = EI_1, EI_3 = EI_0)
output:
  elevation_figure: fig34_elevation.png
