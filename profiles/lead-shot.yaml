# Lead shot poured loose (lead 11.34 g/cm3 at about 60 % packing), sealed with a little resin.
name: lead-shot
kind: cast
description: poured lead shot, bulk density
density_g_cm3: 6.8
