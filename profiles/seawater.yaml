# Typical ocean water.
name: seawater
kind: fluid
description: sea water
density_g_cm3: 1.025
