# PETG filament, printed solid (100 % infill).
name: petg
kind: print
description: PETG filament, solid
density_g_cm3: 1.27
