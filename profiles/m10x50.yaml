# ISO 4017 hex bolt M10 x 50, steel (7.85 g/cm3); 16 mm across flats.
# Mass from the geometry (threaded shank at 90 % of the nominal section, hexagon head).
name: M10x50
kind: bolt
description: M10 x 50 hex bolt, steel
shank_diameter_mm: 10.0
length_mm: 50.0
head_across_corners_mm: 17.77
head_height_mm: 6.4
mass_g: 38.9
hole_clearance_mm: 0.6
rib_mm: 3.0
