# ISO 4017 / DIN 933 hex bolt M8 x 40, zinc-plated steel (7.85 g/cm3).
# Mass from the geometry (threaded shank at 90 % of the nominal section, hexagon head).
name: M8x40
kind: bolt
description: M8 x 40 hex bolt, steel
shank_diameter_mm: 8.0
length_mm: 40.0
head_across_corners_mm: 14.38
head_height_mm: 5.3
mass_g: 20.3
hole_clearance_mm: 0.6
rib_mm: 3.0
