# Fresh water at about 20 C.
name: water
kind: fluid
description: fresh water
density_g_cm3: 1.0
