# figures-only (slow design diagram: run by `make figures`)
# Thesis Figs. 51-53 (sections 5.4.3-5.4.5) on the same set of simulations: 4 m rod, s = 1 m,
# lambda 0.2..2.5 (20) x f/a 0.01..0.20 (40) x cable-to-rod slenderness 5 and 15.
#  Fig. 51: cable stress >= 10 % of fus after activation and <= 70 % under the frequent load;
#  Fig. 52: midspan deflection L/v under the frequent load (0.4 x 5 kN/m^2 on 10 % of L), L/200..L/1000;
#  Fig. 53: ULS (1.35 x 5 kN/m^2) rod utilisation |N|/(fu A) + |M|/(fu W) < 1 (non-converged = unstable).
# 1600 points x (activation + SLS + ULS): about 4-8 min on 2 workers (`bendact sweep ... -w 2`).
name: fig51_53
chunk_size: 8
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
parameters:
  - {name: cable_to_rod_slenderness, values: [5, 15]}
  - {name: rod_slenderness, start: 0.2, stop: 2.5, num: 20}
  - {name: rise_to_span, start: 0.01, stop: 0.2, num: 40}
record: [activation_stress_ratio, cable_stress_ratio_activation_min, cable_stress_ratio_sls_max,
         span_over_deflection, deflection_sls_midspan, uls_utilisation, rod_De, cable_diameter_used]
limits:
  cable_stress_ratio_activation_min: {min: 0.1, label: "cable >= 10 % fus after activation"}
  cable_stress_ratio_sls_max: {max: 0.7, label: "cable <= 70 % fus under SLS"}
  span_over_deflection: {min: 500, label: "v <= L/500"}
  uls_utilisation: {max: 1.0, label: "ULS utilisation <= 1"}
figures:
  - file: fig51_cable_stress_region.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    panels: cable_to_rod_slenderness
    shade:
      - {limits: [cable_stress_ratio_activation_min, cable_stress_ratio_sls_max], label: "10 % <= σc/fus <= 70 %"}
    title: "Fig. 51: cable stresses between 10 % (activation) and 70 % (SLS) of fus"
  - file: fig52_deflection_contours.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    z: span_over_deflection
    panels: cable_to_rod_slenderness
    levels: [200, 300, 400, 500, 600, 800, 1000]
    level_format: "L/{:.0f}"
    shade: []
    title: "Fig. 52: midspan deflection under the frequent load, L/v"
  - file: fig53_uls_region.png
    kind: contour
    x: rod_slenderness
    y: rise_to_span
    z: uls_utilisation
    panels: cable_to_rod_slenderness
    levels: [0.5, 0.75, 1.0]
    shade:
      - {limits: [uls_utilisation], label: "ULS utilisation <= 1"}
    title: "Fig. 53: ULS utilisation of the rod"
