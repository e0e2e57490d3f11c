# 1/8 in birch plywood, as measured in the paper (Sec. 9.2).
name: plywood-3mm
kind: sheet
description: 1/8 in (3.175 mm) birch plywood
thickness_mm: 3.175
density_g_cm3: 0.63
density_std_g_cm3: 0.0089
sheet:
  width_mm: 600
  height_mm: 400
  margin_mm: 5
# Laser settings per machine class (the `class` key of a machine profile).
laser:
  diode:
    cut: { speed_mm_min: 250, power_pct: 100, passes: 3 }
    score: { speed_mm_min: 1500, power_pct: 60, passes: 1 }
    engrave: { speed_mm_min: 3000, power_pct: 40, passes: 1 }
  co2:
    cut: { speed_mm_min: 600, power_pct: 65, passes: 1 }
    score: { speed_mm_min: 3000, power_pct: 20, passes: 1 }
    engrave: { speed_mm_min: 6000, power_pct: 15, passes: 1 }
