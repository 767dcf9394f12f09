# Thesis Table 19 / Fig. 35 (section 4.5, example 1): symmetric n = 4 with equal stiffness and equal
# section lengths.  The thesis searched theta^0_1 heuristically (0.5880); here it is an exact root.
# The result is scaled to a rod of critical length lc_0 = 4 m with EI_0 = 23.72 kN m^2.
kind: archgen
name: table19
description: example 1, equal section lengths and stiffness, n = 4 (Table 19, Fig. 35)
method: constrained
symmetric: true
n_sections: 4
T0: 1
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]
alpha: [105 deg]
theta_prev: [{guess: 30 deg, bracket: [20 deg, 39.9 deg]}]    # solved for
EI: [0.10132118364233778]          # EI_0; equal_stiffness gives EI_1
constraints: [equal_stiffness, equal_section_lengths]
scale: {critical_length: 4 m, EI: 23.72 kN m^2}
output:
  elevation_figure: fig35_elevation.png
