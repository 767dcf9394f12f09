# Thesis Table 12 / Fig. 32: generic tied arch, n = 5 elastica sections, direct method (section 4.4).
# theta^2_3 is printed as -5 deg in Table 12, but the printed theta^3_3 = -0.1742 rad and k3, k4 are
# reproduced only with -2.5 deg (shared/reference/thesis_tables.yaml): -2.5 deg is used here.
kind: archgen
name: table12
description: generic case, n = 5, direct method (Table 12, Fig. 32)
method: direct
n_sections: 5
T0: 1
theta_inflexion0: 40 deg          # k0 = sin(20 deg)
phi: [-15 deg, -7.5 deg, -7.5 deg, -15 deg]
alpha: [-70 deg, -95 deg, 275 deg, -60 deg]
theta_prev: [30 deg, 10 deg, -2.5 deg, -15 deg]
EI: 0.10132118364233778           # 1/pi^2 for every section: lc_0 = 1
output:
  points_per_segment: 101
  elevation_figure: fig32_elevation.png
