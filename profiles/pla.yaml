# PLA filament, printed solid (100 % infill).
name: pla
kind: print
description: PLA filament, solid
density_g_cm3: 1.24
